import numpy as np
import pandas as pd
import pytest

from gaze_pipeline import glances as gm
from gaze_pipeline.annotations import REGIONS, Glances
from gaze_pipeline.glances.hmm import _expanded_chain
from gaze_pipeline.report.figures import glance_timeline_figure

ROAD, CS, IC, MIRROR, LEFT, RIGHT = range(6)
FPS = 10.0


def spans(table: pd.DataFrame) -> list[tuple[str, int, int]]:
    return list(zip(table.region, table.start_frame, table.end_frame))


def glances(*rows: tuple[str, int, int]) -> pd.DataFrame:
    """A glance table from (region, start_frame, end_frame) rows at FPS."""
    codes = np.full(max(e for _, _, e in rows), -1)
    for r, s, e in rows:
        codes[s:e] = REGIONS.index(r)
    return gm.segment(codes, FPS)


def test_segment_breaks_at_gaps_changes_and_missing_frames_and_keeps_the_drive_edges():
    codes = np.array([ROAD, ROAD, -1, -1, LEFT, LEFT, ROAD, LEFT, LEFT, LEFT])
    out = gm.segment(codes, FPS)
    assert spans(out) == [("road", 0, 2), ("left", 4, 6), ("road", 6, 7), ("left", 7, 10)]
    np.testing.assert_allclose(out.duration_s, [0.2, 0.2, 0.1, 0.3])
    np.testing.assert_allclose(out.end_s - out.start_s, out.duration_s)
    # Frames 3 and 4 absent from the video: the run of road breaks there.
    out = gm.segment(np.array([ROAD, ROAD, ROAD, ROAD]), FPS, frame=np.array([0, 1, 2, 5]))
    assert spans(out) == [("road", 0, 3), ("road", 5, 6)]
    assert list(gm.segment(np.array([-1, -1]), FPS).columns) == list(gm.GLANCE_COLUMNS)
    with pytest.raises(ValueError, match="strictly increasing"):
        gm.segment(np.array([ROAD, ROAD]), FPS, frame=np.array([3, 3]))


def obs(frames_total, frame, top, confidence=100.0):
    """Observations whose top class is ``top`` with ``p1 / p2 = confidence`` on ``frame``."""
    proba = np.full((len(frame), 6), 1.0)
    proba[np.arange(len(frame)), top] = confidence
    proba /= proba.sum(axis=1, keepdims=True)
    return gm.FrameObservations.from_forest(frames_total, FPS, np.array(frame), np.array(REGIONS), proba)


def test_kept_decisions_alone_make_glances_of_single_frames_and_hold_fills_the_gaps():
    o = obs(12, [2, 3, 6, 7, 9], [LEFT, LEFT, LEFT, ROAD, ROAD], [100, 3, 100, 100, 100])
    kept = gm.confident_codes(o, 10.0)
    assert spans(gm.segment(kept, FPS)) == [("left", 2, 3), ("left", 6, 7), ("road", 7, 8), ("road", 9, 10)]
    every = gm.every_decision_codes(o)
    assert spans(gm.segment(every, FPS)) == [("left", 2, 4), ("left", 6, 7), ("road", 7, 8), ("road", 9, 10)]
    hold = gm.hold_codes(o, 10.0)
    # Nothing before the first confident decision; the last one holds to the drive's end.
    assert spans(gm.segment(hold, FPS)) == [("left", 2, 7), ("road", 7, 12)]


def flat_prior(stay=0.95, missing=0.2, min_frames=1):
    t = np.full((6, 6), (1 - stay) / 5)
    np.fill_diagonal(t, stay)
    return gm.TemporalPrior(np.full(6, 1 / 6), t, np.full(6, missing), np.full(6, min_frames), FPS)


def test_viterbi_removes_a_flicker_and_fills_frames_without_features():
    frame = [0, 1, 2, 3, 4, 5, 9, 10, 11, 12, 13, 14]  # frames 6-8 have no features
    top = [ROAD] * 4 + [LEFT] + [ROAD] + [ROAD] * 6  # a one-frame flicker to left at frame 4
    o = obs(15, frame, top, confidence=4.0)
    path = gm.viterbi_codes(o, flat_prior(), emission_weight=0.3)
    assert len(path) == 15 and (path == ROAD).all()
    # Without the sticky chain the flicker stays.
    assert gm.every_decision_codes(o)[4] == LEFT


def test_viterbi_keeps_glances_at_least_the_shortest_length():
    # Three confident frames of left inside road: a glance with a minimum of 1 frame, none with 5.
    top = [ROAD] * 10 + [LEFT] * 3 + [ROAD] * 10
    o = obs(23, list(range(23)), top, confidence=50.0)
    short = gm.viterbi_codes(o, flat_prior(stay=0.9), emission_weight=1.0)
    assert spans(gm.segment(short, FPS)) == [("road", 0, 10), ("left", 10, 13), ("road", 13, 23)]
    long = gm.viterbi_codes(o, flat_prior(stay=0.9, min_frames=5), emission_weight=1.0)
    assert (long == ROAD).all()
    # A drive may start and end inside a glance shorter than the minimum.
    top = [LEFT] * 2 + [ROAD] * 19 + [LEFT] * 2
    edges = gm.viterbi_codes(obs(23, list(range(23)), top, 50.0), flat_prior(0.9, min_frames=5), 1.0)
    assert spans(gm.segment(edges, FPS)) == [("left", 0, 2), ("road", 2, 21), ("left", 21, 23)]


def test_viterbi_turns_no_features_into_the_region_the_face_turns_away_for():
    # Training drivers lose the face on most right-glance frames and rarely otherwise.
    prior = flat_prior(stay=0.97)
    missing = np.array([0.02, 0.05, 0.05, 0.05, 0.05, 0.9])
    prior = gm.TemporalPrior(prior.initial, prior.transition, missing, prior.min_frames, FPS)
    o = obs(30, list(range(10)) + list(range(20, 30)), [ROAD] * 20, confidence=4.0)
    path = gm.viterbi_codes(o, prior, emission_weight=0.5)
    assert (path[:10] == ROAD).all() and (path[20:] == ROAD).all()
    assert (path[12:18] == RIGHT).all()


def brute_force_posteriors(o, prior, floor=0.01):
    """Region marginals by summing every state path of the expanded chain (tiny drives only)."""
    import itertools

    region, log_init, log_a = _expanded_chain(prior)
    n, k = o.frames_total, len(REGIONS)
    log_emit = np.tile(np.log(prior.missing), (n, 1))
    log_emit[o.frame] = np.log((1 - floor) * o.proba + floor / k) + np.log1p(-prior.missing)
    out = np.zeros((n, k))
    for path in itertools.product(range(len(region)), repeat=n):
        lp = log_init[path[0]] + sum(log_a[a, b] for a, b in zip(path, path[1:]))
        lp += sum(log_emit[t, region[s]] for t, s in enumerate(path))
        for t, s in enumerate(path):
            out[t, region[s]] += np.exp(lp)
    return out / out.sum(axis=1, keepdims=True)


def test_region_posteriors_equal_the_sum_over_every_path():
    # Four frames, one without features; uneven transitions and a 2-frame minimum for road.
    rng = np.random.default_rng(5)
    t = rng.dirichlet(np.ones(6) * 0.5, size=6) + np.eye(6) * 3
    t /= t.sum(axis=1, keepdims=True)
    min_frames = np.array([2, 1, 1, 1, 1, 1])
    prior = gm.TemporalPrior(rng.dirichlet(np.ones(6)), t, rng.uniform(0.05, 0.6, 6), min_frames, FPS)
    proba = rng.dirichlet(np.ones(6), size=3)
    o = gm.FrameObservations.from_forest(4, FPS, np.array([0, 1, 3]), np.array(REGIONS), proba)
    got = gm.region_posteriors(o, prior)
    np.testing.assert_allclose(got.sum(axis=1), 1.0)
    np.testing.assert_allclose(got, brute_force_posteriors(o, prior), rtol=1e-9, atol=1e-12)
    assert (gm.posterior_codes(o, prior) == got.argmax(axis=1)).all()


def test_posterior_decoding_finds_a_glance_fills_gaps_and_refuses_another_frame_rate():
    # A left glance of 3 confident frames inside road, and 3 road frames without features.
    top = [ROAD] * 10 + [LEFT] * 3 + [ROAD] * 7
    frame = list(range(16)) + list(range(19, 23))
    o = obs(23, frame, top, confidence=50.0)
    prior = flat_prior(stay=0.9)
    codes = gm.posterior_codes(o, prior)
    assert spans(gm.segment(codes, FPS)) == [("road", 0, 10), ("left", 10, 13), ("road", 13, 23)]
    # With a 5-frame minimum no left glance fits, as for Viterbi.
    assert (gm.posterior_codes(o, flat_prior(stay=0.9, min_frames=5)) == ROAD).all()
    assert gm.region_posteriors(obs(0, [], []), prior).shape == (0, 6)
    other_rate = gm.TemporalPrior(prior.initial, prior.transition, prior.missing, prior.min_frames, 25.0)
    with pytest.raises(ValueError, match="frames/s"):
        gm.region_posteriors(o, other_rate)


def test_a_predicted_glance_never_spans_frames_the_video_lacks():
    with pytest.raises(ValueError, match="frame 12 has a decision but the video has frames 0..9"):
        obs(10, [3, 12], [ROAD, ROAD])
    o = obs(10, [7, 8, 9], [LEFT, LEFT, LEFT])
    for codes in gm.method_codes(o, flat_prior()).values():
        assert len(codes) == 10
        assert gm.segment(codes, FPS).end_frame.max() <= 10
    # An annotation running past the video's end is cut at its last frame.
    ann = Glances(np.array([0.0, 0.5]), np.array([0.5, 3.0]), ("road", "left_blindspot"))
    assert spans(gm.reference_glances(ann, 10, FPS)) == [("road", 0, 5), ("left", 5, 10)]


def test_timeline_lays_every_method_on_every_frame():
    o = obs(8, [1, 2, 5], [MIRROR, MIRROR, ROAD], [100, 2, 100])
    t = gm.timeline(o, flat_prior(), threshold=10.0)
    assert len(t) == 8 and list(t.frame) == list(range(8))
    assert t.has_features.tolist() == [False, True, True, False, False, True, False, False]
    assert t.region_kept.fillna("-").tolist() == ["-", "rearview_mirror", "-", "-", "-", "road", "-", "-"]
    assert t.region_hold.fillna("-").tolist() == ["-"] + ["rearview_mirror"] * 4 + ["road"] * 3
    assert t.region_viterbi.notna().all()
    assert spans(gm.predicted_glances(t, "hold", FPS)) == [("rearview_mirror", 1, 5), ("road", 5, 8)]


def test_prior_counts_transitions_within_each_drivers_consecutive_annotated_frames():
    labels = ["road", "road", "road", "left", "left", None, "left", "road"] + ["road", "right", "right"]
    pf = pd.DataFrame(
        {
            "driver": ["a"] * 8 + ["b"] * 3,
            "frame": list(range(8)) + [0, 1, 2],
            "timestamp_s": np.r_[np.arange(8), np.arange(3)] / FPS,
            "usable": [True, True, True, False, False, True, True, True, True, False, True],
            "label": labels,
        }
    )
    with np.errstate(invalid="ignore"):  # no pseudo-counts: regions never seen have no row
        p = gm.estimate_prior(pf, pseudo_count=0.0)
    # From road: 2 to road, 1 to left (driver a), 1 to right (driver b); not across the unlabelled
    # frame, nor from one driver's last frame to the next driver's first.
    np.testing.assert_allclose(p.transition[ROAD], [2 / 4, 0, 0, 0, 1 / 4, 1 / 4])
    assert p.transition[LEFT, ROAD] == pytest.approx(1 / 2) and p.transition[RIGHT, RIGHT] == 1.0
    np.testing.assert_allclose(p.missing[[ROAD, LEFT, RIGHT]], [0 / 5, 2 / 3, 1 / 2])
    # Glances not cut by a drive's edges: road 0-2 starts a drive, left 3-4 (2 frames), left 6
    # (1 frame), road 7 ends one; so only left has inner glances, whose 5% quantile is 1.
    assert p.min_frames.tolist() == [1, 1, 1, 1, 1, 1]
    pf.loc[pf.index[5], "label"] = "left"  # left 3-6: one inner glance of 4 frames
    assert gm.estimate_prior(pf).min_frames[LEFT] == 4
    assert p.fps == pytest.approx(FPS)


# A drive at 10 frames/s with known glances.
TRUE = glances(
    ("road", 0, 30), ("rearview_mirror", 30, 45), ("road", 45, 90), ("left", 90, 150), ("road", 150, 155)
)
PREDICTED = glances(
    ("road", 0, 33),  # onset of the mirror glance 0.3 s late
    ("rearview_mirror", 33, 45),
    ("road", 45, 60),
    ("center_stack", 60, 62),  # a flicker inside the road glance
    ("road", 62, 90),  # 28 of the true road glance's 45 frames: still more than half
    ("left", 95, 155),  # 0.5 s late, runs over the last road glance
)


def test_glances_match_by_region_and_half_of_each():
    pairs = gm.match_glances(PREDICTED, TRUE)
    assert list(zip(pairs.predicted, pairs.true)) == [(0, 0), (1, 1), (4, 2), (5, 3)]
    np.testing.assert_allclose(pairs.onset_error_s, [0.0, 0.3, 1.7, 0.5])
    np.testing.assert_allclose(pairs.duration_error_s, [0.3, -0.3, -1.7, 0.0])
    np.testing.assert_allclose(pairs.overlap_s, [3.0, 1.2, 2.8, 5.5])
    # Half of the shorter glance is not enough: 15 common frames of a 45-frame glance.
    assert gm.match_glances(glances(("road", 45, 60)), glances(("road", 45, 90))).empty


def test_glance_scores_on_a_known_drive():
    s = gm.glance_scores(PREDICTED, TRUE, min_duration_s=0.5).set_index("region")
    # True glances >= 0.5 s: road 3.0, mirror 1.5, road 4.5, left 6.0, road 0.5 (5; the last unmatched).
    assert s.loc["all", "true_glances"] == 5 and s.loc["all", "recalled"] == 4
    assert s.loc["road", "recall"] == pytest.approx(2 / 3)
    assert s.loc["rearview_mirror", "recall"] == 1.0 and s.loc["left", "recall"] == 1.0
    # Predicted glances >= 0.5 s: all but the 0.2-s flicker (5), of which the 1.5-s road one misses.
    assert s.loc["all", "predicted_glances"] == 5 and s.loc["all", "precision"] == pytest.approx(4 / 5)
    assert np.isnan(s.loc["center_stack", "precision"])  # the flicker is too short to count
    assert s.loc["all", "onset_error_median_s"] == pytest.approx(0.4)
    assert s.loc["rearview_mirror", "duration_error_median_s"] == pytest.approx(-0.3)


def test_glance_confusion_counts_each_true_glance_once_by_its_majority():
    codes = np.full(155, -1)
    for r, s, e in spans(PREDICTED):
        codes[s:e] = REGIONS.index(r)
    codes[:30] = -1  # nothing predicted over the first road glance
    c = gm.glance_confusion(TRUE, codes)
    assert c.loc["road", "none"] == 1 and c.loc["road", "road"] == 1 and c.loc["road", "left"] == 1
    assert c.loc["rearview_mirror", "rearview_mirror"] == 1 and c.loc["left", "left"] == 1
    assert c.to_numpy().sum() == len(TRUE)


def test_drive_metrics_on_a_known_annotation():
    g = glances(
        ("road", 0, 20), ("center_stack", 20, 45), ("road", 45, 50), ("left", 50, 60),
        ("rearview_mirror", 60, 65), ("road", 70, 80), ("center_stack", 80, 95),
    )  # fmt: skip
    m = gm.drive_metrics(g, max_gap_s=0.5)
    assert m["coded_s"] == pytest.approx(9.0)
    assert m["eyes_off_road_s"] == pytest.approx(5.5)  # 2.5 + 1.0 + 0.5 + 1.5
    assert m["eyes_off_road_share"] == pytest.approx(5.5 / 9.0)
    assert m["long_off_road_glances"] == 1 and m["longest_off_road_s"] == pytest.approx(2.5)
    assert m["glances_center_stack"] == 2 and m["mean_duration_center_stack_s"] == pytest.approx(2.0)
    assert m["p85_duration_center_stack_s"] == pytest.approx(1.5 + 0.85 * 1.0)
    assert np.isnan(m["mean_duration_right_s"]) and m["glances_right"] == 0
    assert m["transitions_road__center_stack"] == 2 and m["transitions_left__rearview_mirror"] == 1
    assert m["transitions_rearview_mirror__road"] == 1  # across a 0.5-s gap
    assert gm.drive_metrics(g, max_gap_s=0.4)["transitions_rearview_mirror__road"] == 0
    side = gm.metrics_side_by_side(glances(("road", 0, 90)), g).set_index("metric")
    assert side.loc["eyes_off_road_share", "predicted"] == 0.0
    assert side.loc["eyes_off_road_share", "difference"] == pytest.approx(-5.5 / 9.0)


def test_timeline_figure_has_a_panel_per_drive():
    fig = glance_timeline_figure({"d1": {"annotated": TRUE, "viterbi": PREDICTED}, "d2": {"annotated": TRUE}})
    assert len(fig.axes) == 2
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["annotated", "viterbi"]


def test_drive_glances_and_their_tables_cover_every_method():
    reference = np.r_[np.full(10, ROAD), np.full(10, LEFT), np.full(5, -1)]
    o = obs(25, list(range(0, 20, 2)), [ROAD] * 5 + [LEFT] * 5)
    g = gm.drive_glances(o, flat_prior(), reference)
    assert list(g.columns) == ["source", *gm.GLANCE_COLUMNS]
    assert set(g.source) == {"annotated", *gm.METHODS}
    assert spans(g[g.source == "annotated"]) == [("road", 0, 10), ("left", 10, 20)]
    assert g.end_frame.max() <= 25
    scores, metrics = gm.drive_glance_tables(g)
    assert list(scores.method.unique()) == list(gm.METHODS)
    hold = scores[(scores.method == "hold") & (scores.region == "all")].iloc[0]
    # Hold carries the left glance over the 5 unannotated frames to the drive's end: still matched.
    assert hold.true_glances == 2 and hold.recalled == 2
    assert hold.duration_error_median_s == pytest.approx((0.0 + 0.5) / 2)
    # The model as a coder: its per-frame kappa against the annotation, as scikit-learn computes it.
    from sklearn.metrics import cohen_kappa_score

    from gaze_pipeline.agreement import paired_frames

    def frames(table):
        out = np.full(25, None, dtype=object)
        for region, s, e in zip(table.region, table.start_frame, table.end_frame):
            out[s:e] = region
        return out

    # Scored on the 20 annotated frames: hold's 5 frames past the annotation are not held against it.
    fa, fb = paired_frames(frames(g[g.source == "hold"]), frames(g[g.source == "annotated"]), frames="b")
    assert len(fb) == 20 and "(uncoded)" not in set(fb)
    assert hold.kappa == pytest.approx(cohen_kappa_score(fa, fb))
    either = paired_frames(frames(g[g.source == "hold"]), frames(g[g.source == "annotated"]))
    assert len(either[0]) == 25 and cohen_kappa_score(*either) < hold.kappa
    assert scores[scores.region != "all"].kappa.isna().all()
    share = metrics[(metrics.method == "viterbi") & (metrics.metric == "eyes_off_road_share")].iloc[0]
    assert share.annotated == pytest.approx(0.5)
    with pytest.raises(ValueError, match="24 annotated frames for a video of 25"):
        gm.drive_glances(o, flat_prior(), reference[:24])


def test_decisions_of_a_held_out_driver_carry_the_probabilities_the_hmm_reads():
    from gaze_pipeline.features import EYE_FEATURES, HEAD_FEATURES
    from gaze_pipeline.learning import Preset, decisions_for_driver

    rng = np.random.default_rng(0)
    rows = []
    for d in range(3):
        region = np.repeat(np.array(REGIONS, dtype=object), 20)
        row = {f: rng.normal(0, 1, len(region)) for f in (*HEAD_FEATURES, *EYE_FEATURES)}
        row["right_pupil_x"] = np.repeat(np.arange(6.0), 20) + rng.normal(0, 0.2, len(region))
        rows.append(
            pd.DataFrame(row | {"driver": f"d{d}", "region": region, "frame": np.arange(len(region))})
        )
    features = pd.concat(rows, ignore_index=True)
    features["timestamp_s"] = features.frame / 30.0
    dec = decisions_for_driver(features, "d0", ["d0", "d1", "d2"], Preset(n_estimators=5, repeats=1))
    proba = dec[[f"proba_{r}" for r in REGIONS]].to_numpy()
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    # The decision is a top class (ties may go to either).
    chosen = proba[np.arange(len(dec)), [REGIONS.index(r) for r in dec.region]]
    np.testing.assert_array_equal(chosen, proba.max(axis=1))
    o = gm.observations_from_decisions(dec, 130, 30.0)
    assert o.frames_total == 130 and (o.frame == dec.frame).all()
    np.testing.assert_array_equal(o.proba, proba)
    with pytest.raises(ValueError, match="lack proba_road.*rematerialize gaze_decisions"):
        gm.observations_from_decisions(dec.drop(columns="proba_road"), 130, 30.0)


def test_population_summary_pools_glances_over_drives_and_counts_shares_within_five_points():
    # Drive a: both true road glances found; eyes-off-road share 20/40 annotated, 21/40 predicted
    # (within 5 points). Drive b: no road glance found (25-28 covers under half of 20-30), its second
    # left glance missed; predicted share 25 of 28 coded frames (39 points off).
    true_a = glances(("road", 0, 10), ("left", 10, 20), ("road", 20, 30), ("left", 30, 40))
    true_b = true_a.copy()
    pred_a = glances(("road", 0, 9), ("left", 9, 20), ("road", 20, 30), ("left", 30, 40))
    pred_b = glances(("right", 0, 10), ("left", 10, 20), ("right", 20, 25), ("road", 25, 28))
    rows_s, rows_m = [], []
    for driver, true, pred in (("a", true_a, pred_a), ("b", true_b, pred_b)):
        table = pd.concat(
            [true.assign(source="annotated")] + [pred.assign(source=m) for m in gm.METHODS],
            ignore_index=True,
        )
        scores, metrics = gm.drive_glance_tables(table)
        rows_s.append(scores.assign(driver=driver))
        rows_m.append(metrics.assign(driver=driver))
    out = gm.population_summary(pd.concat(rows_s), pd.concat(rows_m)).set_index("method")
    assert list(out.index) == list(gm.METHODS) and (out.drivers == 2).all()
    assert out.loc["viterbi", "recall_road"] == pytest.approx(2 / 4)
    assert out.loc["viterbi", "recall_left"] == pytest.approx(3 / 4)  # b's second left glance is gone
    assert out.loc["viterbi", "share_within"] == pytest.approx(0.5)
    assert out.loc["viterbi", "share_error_points_median"] == pytest.approx((2.5 + (25 / 28 - 0.5) * 100) / 2)
    assert np.isnan(out.loc["viterbi", "recall_center_stack"])  # no true glance to find
    # The model as a coder: the median over the two drives of their per-frame kappa.
    kappas = pd.concat(rows_s).query("method == 'viterbi' and region == 'all'").kappa
    assert kappas.iloc[0] > 0.9 > kappas.iloc[1]
    assert out.loc["viterbi", "kappa_median"] == pytest.approx(kappas.median())


def test_a_drive_without_a_frame_with_features_gets_no_glance_and_no_metric():
    o = obs(30, [], [])
    g = gm.drive_glances(o, flat_prior(), np.full(30, -1))
    assert g.empty  # not the prior's guess of a 3-s glance
    scores, metrics = gm.drive_glance_tables(g, annotated=False)
    share = metrics[(metrics.method == gm.DEFAULT_METHOD) & (metrics.metric == "eyes_off_road_share")]
    assert share.predicted.isna().all() and share.annotated.isna().all()
    assert scores.recall.isna().all() and (scores.predicted_glances == 0).all()
