import numpy as np
import pandas as pd
import pytest

from gaze_pipeline.annotations import REGIONS
from gaze_pipeline.evaluation import (
    confidence_tradeoff,
    correlation_screen,
    owl_lizard_groups,
    owlness_increase_correlation,
    owlness_table,
    per_driver_accuracy,
)
from gaze_pipeline.features import HEAD_FEATURES, owlness
from gaze_pipeline.learning import (
    CONFIDENCE_SWEEP,
    Decisions,
    Preset,
    balance_by_subsampling,
    balance_by_supersampling,
    compared_features,
    confidence_ratio,
    decide,
    empty_results,
    loso_fold,
    normalise,
)
from gaze_pipeline.warehouse.atomic import write_parquet_atomic


def test_subsampling_equalises_training_classes():
    y = np.array(["road"] * 500 + ["left"] * 40 + ["right"] * 130)
    idx = balance_by_subsampling(y, np.random.default_rng(0))
    _, counts = np.unique(y[idx], return_counts=True)
    assert set(counts) == {40} and len(set(idx)) == len(idx)


def test_supersampling_equalises_test_classes_and_keeps_every_frame():
    y = np.array(["road"] * 500 + ["left"] * 40 + ["right"] * 130)
    idx = balance_by_supersampling(y, np.random.default_rng(0))
    _, counts = np.unique(y[idx], return_counts=True)
    assert set(counts) == {500}
    assert set(idx) == set(range(len(y)))


class _Fixed:
    """A stand-in forest whose probabilities are given."""

    def __init__(self, proba):
        self.proba = np.asarray(proba, float)
        self.classes_ = np.array(["a", "b", "c"])

    def predict_proba(self, X):
        return self.proba


def test_confidence_of_exactly_ten_is_dropped():
    # 0.625 / 0.0625 is exactly 10 in binary floating point (the rest of the mass is elsewhere).
    forest = _Fixed([[0.625, 0.0625, 0.0625], [0.0, 0.9, 0.0], [0.7, 0.0699, 0.0]])
    assert confidence_ratio(forest.proba)[0] == 10.0
    d = decide(forest, np.zeros((3, 1)), threshold=10.0)
    assert isinstance(d, Decisions)
    assert list(d.region) == ["a", "b", "a"]
    assert list(d.kept) == [False, True, True]  # 10 is not > 10; p2 = 0 gives an infinite ratio
    assert np.isinf(d.confidence[1])


def test_owlness_pure_head_is_one_pure_pupil_is_zero():
    rng = np.random.default_rng(0)
    moving = rng.normal(0.5, 0.1, (200, 2))
    still = np.full((200, 2), 0.5)
    assert owlness(moving, still) == pytest.approx(1.0)
    assert owlness(still, moving) == pytest.approx(0.0)
    both = owlness(moving, moving)
    assert both == pytest.approx(0.5)


def _population(n_drivers=4, per_region=40, seed=0):
    """Features where head pose separates the regions only partly and the pupil separates them well."""
    rng = np.random.default_rng(seed)
    rows = []
    for d in range(n_drivers):
        for k, region in enumerate(REGIONS):
            n = per_region * (3 if region == "road" else 1)
            row = {f: rng.normal(0, 1, n) for f in HEAD_FEATURES}
            row["x30"] = rng.normal(0.2 * k, 1.0, n)
            for eye in ("right", "left"):
                row[f"{eye}_pupil_x"] = rng.normal(0.5 * k, 0.2, n)
                row[f"{eye}_pupil_y"] = rng.normal(0, 0.2, n)
            row |= {"driver": f"d{d}", "region": region, "frame": np.arange(n)}
            rows.append(pd.DataFrame(row))
    return pd.concat(rows, ignore_index=True)


def test_loso_fold_is_seeded_and_eye_pose_helps_when_it_carries_the_signal():
    features = _population()
    drivers = sorted(features.driver.unique())
    preset = Preset(n_estimators=20, max_depth=8, repeats=2, confidence_threshold=1.5)
    a = loso_fold(features, "d0", drivers, preset, frames_total=1000)
    b = loso_fold(features, "d0", drivers, preset, frames_total=1000)
    pd.testing.assert_frame_equal(a, b)
    assert len(a) == 4 and set(a.features) == {"head", "head_eye"}
    acc = a.groupby("features").accuracy.mean()
    assert acc["head_eye"] > acc["head"] + 0.2
    c = loso_fold(features, "d0", drivers, Preset(**(preset.as_dict() | {"seed": 1})), frames_total=1000)
    assert not c.accuracy.equals(a.accuracy)
    confusion = a[[c for c in a.columns if c.startswith("confusion_")]].sum(axis=1)
    assert (confusion == a.kept_decisions).all()
    # The sweep: a higher threshold keeps fewer decisions; threshold 1.5 is the preset's own.
    shares = a[[f"kept_share_above_{t:g}" for t in CONFIDENCE_SWEEP]].to_numpy()
    assert (np.diff(shares, axis=1) <= 0).all() and (shares[:, 0] <= a.kept_share).all()
    tradeoff = confidence_tradeoff(a).set_index(["features", "threshold"])
    assert tradeoff.loc[("head", 1.0), "kept_share"] == 1.0
    assert tradeoff.loc[("head", 1.0), "accuracy"] == pytest.approx(
        a[a.features == "head"].accuracy_all.mean()
    )
    # With nothing dropped, accuracy over kept decisions is accuracy over every decision.
    every = loso_fold(
        features, "d0", drivers, Preset(**(preset.as_dict() | {"confidence_threshold": 0})), 1000
    )
    assert (every.kept_share == 1).all() and np.allclose(every.accuracy, every.accuracy_all)
    assert np.allclose(every.accuracy_all, a.accuracy_all)
    # Other feature sets: the pupil alone carries the signal here.
    pupil = loso_fold(
        features, "d0", drivers, preset, frames_total=1000, feature_sets={"pupil": ["right_pupil_x"]}
    )
    assert set(pupil.features) == {"pupil"} and pupil.accuracy.mean() > acc["head"] + 0.2


def test_eyelids_counted_as_eye_pose_leave_head_pose_without_them():
    # Only the upper lid (landmark 37) and the pupil say where the eyes point.
    features = _population()
    features["y37"] = features.region.map(
        {r: 0.5 * k for k, r in enumerate(REGIONS)}
    ) + np.random.default_rng(1).normal(0, 0.2, len(features))
    drivers = sorted(features.driver.unique())
    paper = Preset(n_estimators=20, max_depth=8, repeats=1, confidence_threshold=1.5)
    lids_as_eye = Preset(**(paper.as_dict() | {"eyelids": "eye"}))
    sets = compared_features("eye")
    assert len(sets["head"]) == 2 * 56 and "y37" not in sets["head"] and "y30" in sets["head"]
    assert sets["head_eye"] == compared_features("head")["head_eye"]
    head_paper = loso_fold(features, "d0", drivers, paper, 1000).set_index("features").accuracy["head"]
    head_rigid = loso_fold(features, "d0", drivers, lids_as_eye, 1000).set_index("features").accuracy["head"]
    assert head_rigid < head_paper - 0.2, (head_paper, head_rigid)
    with pytest.raises(ValueError, match="eyelids"):
        Preset(n_estimators=2, eyelids="nose")


def test_owlness_correlation_leaves_out_drivers_without_a_confident_decision():
    # Driver e's head-pose forest kept no decision: its accuracy and increase are undefined.
    results = pd.DataFrame(
        {"driver": list("aabbccddee"), "features": ["head", "head_eye"] * 5,
         "accuracy": [0.6, 0.9, 0.8, 0.9, 0.9, 0.92, 0.7, 0.95, np.nan, 0.99],
         "accuracy_all": [0.4, 0.8, 0.6, 0.7, 0.7, 0.72, 0.5, 0.8, 0.3, 0.9],
         "kept_decisions": [5, 40, 20, 30, 50, 55, 10, 45, 0, 60]}
    )  # fmt: skip
    owl = pd.DataFrame({"driver": list("abcde"), "owlness": [0.1, 0.5, 0.9, 0.2, 0.05]})
    per_driver, summary = owl_lizard_groups(owl, per_driver_accuracy(results))
    r, left_out = owlness_increase_correlation(per_driver)
    defined = per_driver[per_driver.driver != "e"]
    assert left_out == ["e"] and r == pytest.approx(np.corrcoef(defined.owlness, defined.increase)[0, 1])
    assert r < -0.9
    # Over every decision no driver is undefined: e's head pose decided, just never confidently.
    r_all, left_out_all = owlness_increase_correlation(per_driver, "increase_all")
    assert left_out_all == [] and r_all == pytest.approx(
        np.corrcoef(owl.owlness, [0.4, 0.1, 0.02, 0.3, 0.6])[0, 1]
    )
    assert per_driver.set_index("driver").kept_decisions_head["e"] == 0
    assert summary.set_index("group").increase_all.notna().all()


def test_ineligible_held_out_driver_is_refused():
    features = _population(n_drivers=3)
    with pytest.raises(ValueError, match="not eligible"):
        loso_fold(features, "d2", ["d0", "d1"], Preset(n_estimators=2, repeats=1), frames_total=100)


def test_groups_and_screen():
    owl = pd.DataFrame({"driver": ["a", "b", "c", "d"], "owlness": [0.1, 0.5, 0.9, 0.2]})
    results = pd.DataFrame(
        {"driver": list("aabbccdd"), "features": ["head", "head_eye"] * 4,
         "accuracy": [0.6, 0.9, 0.8, 0.85, 0.9, 0.88, 0.7, 0.95],
         "accuracy_all": [0.5, 0.8, 0.7, 0.75, 0.8, 0.78, 0.6, 0.85], "kept_decisions": 10}
    )  # fmt: skip
    acc = per_driver_accuracy(results)
    per_driver, summary = owl_lizard_groups(owl, acc, 0.3, 0.7)
    assert dict(zip(per_driver.driver, per_driver.group)) == {
        "a": "lizard",
        "b": "mixed",
        "c": "owl",
        "d": "lizard",
    }
    assert list(summary.group) == ["lizard", "mixed", "owl"]
    assert summary.set_index("group").loc["lizard", "increase"] == pytest.approx((0.3 + 0.25) / 2)
    screen = correlation_screen(acc.merge(owl, on="driver")[["driver", "owlness", "increase"]])
    assert screen.variable.tolist() == ["owlness"] and screen.r.iloc[0] < -0.9


def test_owlness_table_per_driver():
    rng = np.random.default_rng(1)
    f = pd.DataFrame(
        {"driver": ["owl"] * 100 + ["lizard"] * 100,
         "nose_tip_x": np.r_[rng.normal(0.5, 0.1, 100), np.full(100, 0.5)],
         "nose_tip_y": np.full(200, 0.5),
         "right_pupil_x": np.r_[np.full(100, 0.5), rng.normal(0.5, 0.1, 100)],
         "right_pupil_y": np.full(200, 0.5)}
    )  # fmt: skip
    t = owlness_table(f).set_index("driver")
    assert t.loc["owl", "owlness"] == pytest.approx(1.0) and t.loc["lizard", "owlness"] == pytest.approx(0.0)


def test_default_groups_are_owlness_thirds():
    owl = pd.DataFrame({"driver": list("abcdef"), "owlness": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]})
    acc = pd.DataFrame(
        {
            "driver": list("abcdef"),
            "accuracy_head": 0.8,
            "accuracy_head_eye": 0.9,
            "increase": 0.1,
            "increase_all": 0.2,
        }  # fmt: skip
    )
    per_driver, summary = owl_lizard_groups(owl, acc)
    assert summary.drivers.tolist() == [2, 2, 2]
    assert per_driver.lizard_below.iloc[0] == pytest.approx(0.2 + 0.1 * 2 / 3)


def test_an_ineligible_drivers_empty_fold_reads_with_the_others_in_hive_layout(tmp_path):
    features = _population(n_drivers=3, per_region=20)
    preset = Preset(n_estimators=5, max_depth=4, repeats=1, confidence_threshold=1.5)
    fold = loso_fold(features, "d1", ["d0", "d1", "d2"], preset, frames_total=500)
    empty = empty_results()
    assert list(empty.columns) == list(fold.columns) and empty.empty
    # "d0" first, as an ineligible driver sorting first would be: its columns set the types read.
    for driver, table in (("d0", empty), ("d1", fold)):
        write_parquet_atomic(table.drop(columns="driver"), tmp_path / f"driver={driver}" / "data.parquet")
    both = pd.read_parquet(tmp_path)
    assert len(both) == len(fold) and set(both.driver.astype(str)) == {"d1"}


def test_centre_on_median_zeroes_each_drivers_median_and_keeps_nan():
    from gaze_pipeline.features import centre_on_median

    values = np.array([[1.0, 10.0], [3.0, np.nan], [5.0, 30.0], [100.0, 0.0], [102.0, 4.0]])
    groups = np.array(["a", "a", "a", "b", "b"])
    out = centre_on_median(values, groups)
    np.testing.assert_array_equal(out[:3, 0], [-2.0, 0.0, 2.0])
    np.testing.assert_array_equal(out[[0, 2], 1], [-10.0, 10.0])  # median of 10 and 30, the NaN left out
    assert np.isnan(out[1, 1])
    np.testing.assert_array_equal(out[3:], [[-1.0, -2.0], [1.0, 2.0]])


def _offset_drivers(offsets: dict[str, float], seed: int = 0) -> pd.DataFrame:
    """Drivers whose one feature says the region, each shifted by its own offset (its face, its
    camera), with unlabelled frames among the labelled ones."""
    rng = np.random.default_rng(seed)
    rows = [
        {"driver": d, "region": r if j % 4 else None, "x0": k + off + rng.normal(0, 0.1)}
        for d, off in offsets.items()
        for k, r in enumerate(REGIONS)
        for j in range(24)
    ]
    return pd.DataFrame(rows)


def test_driver_median_removes_a_drivers_own_offset_the_paper_normalisation_keeps():
    features = _offset_drivers({"a": 2.5, "b": 0.0, "c": 0.1})
    sets = {"pose": ["x0"]}
    scores = {}
    for normalisation in ("paper", "driver_median"):
        preset = Preset(n_estimators=10, repeats=1, confidence_threshold=1.0, normalisation=normalisation)
        fold = loso_fold(features, "a", ["a", "b", "c"], preset, frames_total=144, feature_sets=sets)
        scores[normalisation] = float(fold.accuracy_all.iloc[0])
    assert scores["paper"] < 0.5 and scores["driver_median"] > 0.95, scores
    # The centring uses every row of the drive, the unlabelled ones too, and no label.
    centred = normalise(features, "driver_median")
    assert normalise(features, "paper") is features
    for _, g in centred.groupby("driver"):
        assert abs(np.median(g.x0)) < 1e-12
    assert centred.region.equals(features.region)


def test_unknown_normalisation_is_refused():
    with pytest.raises(ValueError, match="normalisation must be one of"):
        Preset(n_estimators=10, normalisation="zscore")


@pytest.mark.parametrize("normalisation", ["paper", "driver_median"])
def test_a_driver_outside_the_eligible_set_gets_the_deployable_forests_probabilities(normalisation):
    from gaze_pipeline.learning import DEPLOYED_SALT, FEATURE_SETS, decisions_for_driver, train_on_drivers

    rng = np.random.default_rng(1)
    columns = FEATURE_SETS["head_eye"]
    rows = []
    for d, offset in (("a", 0.0), ("b", 0.3), ("u", -0.2)):
        for k, r in enumerate(REGIONS):
            x = rng.normal(0, 0.2, size=(15, len(columns))) + k + offset
            part = pd.DataFrame(x, columns=columns).assign(driver=d, region=None if d == "u" else r)
            rows.append(part.assign(frame=np.arange(len(part)) + 15 * k, timestamp_s=0.0))
    features = pd.concat(rows, ignore_index=True)
    preset = Preset(n_estimators=8, repeats=1, normalisation=normalisation)
    decisions = decisions_for_driver(features, "u", ["a", "b"], preset)
    forest, _ = train_on_drivers(features, ["a", "b"], preset, salt=DEPLOYED_SALT)
    mine = normalise(features, normalisation)
    proba = forest.predict_proba(mine[mine.driver == "u"][columns].to_numpy())
    expected = pd.DataFrame(proba, columns=[f"proba_{c}" for c in forest.classes_])
    pd.testing.assert_frame_equal(decisions[expected.columns].reset_index(drop=True), expected)
    assert decisions.true_region.isna().all()


def test_centring_on_a_window_takes_the_median_there_and_centres_every_frame():
    from gaze_pipeline.features import centre_on_median

    values = np.array([[1.0], [3.0], [10.0], [20.0]])
    out = centre_on_median(values, np.array(["a"] * 4), reference=np.array([True, True, False, False]))
    np.testing.assert_array_equal(out[:, 0], [-1.0, 1.0, 8.0, 18.0])
    features = pd.DataFrame({"driver": ["a"] * 4, "timestamp_s": [0.0, 1.0, 2.0, 3.0], "x0": values[:, 0]})
    np.testing.assert_array_equal(
        normalise(features, "driver_median", first_s=2.0).x0, [-1.0, 1.0, 8.0, 18.0]
    )
    with pytest.raises(ValueError, match="driver a: no frame to take the median over"):
        normalise(features.assign(timestamp_s=features.timestamp_s + 60), "driver_median", first_s=2.0)
