"""Glances and the analysts' metrics on a materialized warehouse, and geometric head pose next to the
normalised landmarks (issue 15), leave-one-driver-out, without touching the warehouse.

    python benchmarks/glance_metrics.py --data F      # both parts, quick preset
    python benchmarks/glance_metrics.py --data F --part glances --figure timeline.png
    python benchmarks/glance_metrics.py --data F --part pose --repeats 1
    python benchmarks/glance_metrics.py --data F --part glances --features head_geometric_eye

``--data`` is a data root (``F`` above: docs/protocol.md's many-identity population, made with
``gaze-pipeline synth --faces ...`` and ``GAZE_DATA_DIR=F gaze-pipeline demo``) with
``warehouse/`` (the vision tables; ``driver_roster.parquet`` if the demo got that far) and
``drives/`` (``drive.json`` or the video, for the frame size).

Part ``glances``: for every eligible driver, a head + eye forest of the preset's size trained on
the other eligible drivers (as the ``gaze_decisions`` asset does) gives class probabilities on all
its usable frames (``--features`` picks another set, e.g. ``head_geometric_eye``, whose angles
it computes from the landmarks); the HMM's prior comes from the other drivers' annotations. Each
temporal model of ``gaze_pipeline.glances.METHODS`` makes glances, scored against the
annotated glances: glance recall and precision (>= 0.5 s), per region, and the eyes-off-road
share per drive. The HMM's emission weight is chosen per held-out driver by the best mean glance
F1 over the *other* drivers (a grid), and the choice printed. Prints per-driver spreads, not only
means.

Part ``pose``: yaw, pitch and roll by ``solvePnP`` from the landmarks (``features.head_pose``), the
accuracy of the leave-one-driver-out protocol with feature sets ``head`` (the paper's landmarks),
``head_eye``, ``head_geometric`` (the three angles) and ``head_geometric_eye`` (angles and both
pupils), and on rendered drives the angles' agreement with the renderer's truth.

Targets (issue 15, quick preset, a rendered 40-driver population): glance recall >= 80% for road
and rearview-mirror glances of >= 0.5 s; eyes-off-road share within 5 points of the annotation's
for >= 80% of drivers.
"""

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from pathlib import Path

import cv2
import joblib
import numpy as np
import pandas as pd

from gaze_pipeline import glances as gm
from gaze_pipeline.annotations import region_of
from gaze_pipeline.features import HEAD_POSE_FEATURES
from gaze_pipeline.learning import PRESETS, compared_features, frame_rate, loso_fold, votes_on_drivers
from gaze_pipeline.report.figures import glance_timeline_figure
from gaze_pipeline.vision.head_pose import head_pose_table
from gaze_pipeline.warehouse.drives import driver_roster
from gaze_pipeline.warehouse.partitions import read_partitions

WEIGHTS = (0.05, 0.1, 0.2, 0.3, 0.5, 1.0)
TARGET_REGIONS = ("road", "rearview_mirror")


def _progress(items, total: int, what: str):
    """Yield ``items``, counting them on stderr."""
    for i, item in enumerate(items, start=1):
        print(f"\r  {what}: {i}/{total}", end="\n" if i == total else "", file=sys.stderr, flush=True)
        yield item


def frame_size(drives: Path, driver: str) -> tuple[int, int]:
    """The video's width and height, from drive.json or the video itself."""
    meta = drives / driver / "drive.json"
    if meta.is_file():
        m = json.loads(meta.read_text())
        if "width" in m and "height" in m:
            return int(m["width"]), int(m["height"])
    for video in sorted((drives / driver).glob("video.*")):
        cap = cv2.VideoCapture(str(video))
        size = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        cap.release()
        if min(size) > 0:
            return size
    raise FileNotFoundError(f"{drives / driver}: no drive.json with width/height and no readable video")


def _probabilities(driver, features, eligible, preset, feature_set):
    mine = features[features.driver == driver]
    others = [d for d in eligible if d != driver]
    columns = compared_features(preset.eyelids, geometric=True)[feature_set]
    classes, proba = votes_on_drivers(
        features, others, mine[columns].to_numpy(), preset, salt=2, feature_set=feature_set
    )
    return driver, mine.frame.to_numpy(), classes, proba


def glance_part(args, warehouse, eligible, features, flags) -> None:
    preset = PRESETS[args.preset]
    if args.trees:
        preset = type(preset)(**(preset.as_dict() | {"n_estimators": args.trees}))
    print(
        f"forests: {preset.n_estimators} trees, depth {preset.max_depth}, {args.features} features, "
        "one per driver"
    )
    if args.votes and args.votes.is_file():
        votes = joblib.load(args.votes)
        print(f"forest votes read from {args.votes}")
    else:
        run = partial(
            _probabilities, features=features, eligible=eligible, preset=preset, feature_set=args.features
        )
        with ProcessPoolExecutor(args.jobs) as pool:
            votes = {
                d: (f, c, p) for d, f, c, p in _progress(pool.map(run, eligible), len(eligible), "forests")
            }
        if args.votes:
            joblib.dump(votes, args.votes)
    drives, reference = {}, {}
    for d in eligible:
        fl = flags[flags.driver == d].sort_values("frame")
        fps = frame_rate(fl.frame, fl.timestamp_s)
        frame, classes, proba = votes[d]
        obs = gm.FrameObservations.from_forest(len(fl), fps, frame, classes, proba)
        prior = gm.estimate_prior(flags[flags.driver.isin([o for o in eligible if o != d])])
        ref_codes = gm.region_codes(region_of(fl.label.to_numpy(dtype=object, na_value=None)))
        drives[d] = (obs, prior, gm.segment(ref_codes, fps))
        reference[d] = ref_codes

    def scores(d, method, weight):
        obs, prior, ref = drives[d]
        hmm = {"viterbi": gm.viterbi_codes, "posterior": gm.posterior_codes}
        codes = (
            hmm[method](obs, prior, weight)
            if method in hmm
            else gm.method_codes(obs, prior, preset.confidence_threshold)[method]
        )
        pred = gm.segment(codes, obs.fps)
        s = gm.glance_scores(pred, ref).set_index("region")
        side = gm.metrics_side_by_side(pred, ref).set_index("metric")
        return s, side, pred, codes

    # The HMM's emission weight: per held-out driver, the grid value with the best mean glance F1
    # over the other drivers.
    f1 = {}
    for w in WEIGHTS:
        for d in eligible:
            s = scores(d, "viterbi", w)[0].loc["all"]
            f1[w, d] = 2 * s.precise / max(s.predicted_glances + s.true_glances, 1)  # counts, >= 0.5 s
    chosen = {
        d: max(WEIGHTS, key=lambda w, d=d: np.mean([f1[w, o] for o in eligible if o != d])) for d in eligible
    }
    print("HMM emission weight chosen on the other drivers:", pd.Series(chosen).value_counts().to_dict())
    print(
        "mean glance F1 (>= 0.5 s) by emission weight:",
        {w: round(float(np.mean([f1[w, d] for d in eligible])), 3) for w in WEIGHTS},
    )

    rows, figure = [], {}
    for method in gm.METHODS:
        for d in eligible:
            s, side, pred, codes = scores(d, method, chosen[d])
            obs, _, _ = drives[d]
            ref = reference[d][obs.frame]
            top = np.argmax(obs.proba, axis=1)
            # The per-frame classifier's share right, every decision, over annotated frames with features.
            row = {"driver": d, "method": method, "frame_accuracy": (top == ref)[ref >= 0].mean()}
            for r in (*TARGET_REGIONS, "all"):
                row[f"recall_{r}"] = s.loc[r, "recall"]
                row[f"recalled_{r}"] = s.loc[r, "recalled"]
                row[f"true_{r}"] = s.loc[r, "true_glances"]
            row["precision_all"] = s.loc["all", "precision"]
            row["onset_abs_median_s"] = s.loc["all", "onset_error_abs_median_s"]
            row["duration_abs_median_s"] = s.loc["all", "duration_error_abs_median_s"]
            for m in ("eyes_off_road_share", "long_off_road_glances", "longest_off_road_s"):
                row[f"{m}_annotated"] = side.loc[m, "annotated"]
                row[f"{m}_predicted"] = side.loc[m, "predicted"]
            rows.append(row)
            if d in eligible[: args.figure_drivers]:
                figure.setdefault(d, {"annotated": drives[d][2]})[method] = pred
    table = pd.DataFrame(rows)
    table["share_error_points"] = 100 * (
        table.eyes_off_road_share_predicted - table.eyes_off_road_share_annotated
    )

    def spread(x: pd.Series, fmt: str = "{:.0%}") -> str:
        return " / ".join(fmt.format(v) for v in x.dropna().quantile([0, 0.1, 0.5, 0.9, 1]))

    acc = table[table.method == "all"].frame_accuracy
    print(f"\nper-frame accuracy of every decision (annotated frames with features): {spread(acc)}")

    print(f"\n{len(eligible)} drivers; per-driver spread as min / 10th / median / 90th / max")
    for method, sub in table.groupby("method", sort=False):
        print(f"\n[{method}]")
        for r in (*TARGET_REGIONS, "all"):
            pooled = sub[f"recalled_{r}"].sum() / max(sub[f"true_{r}"].sum(), 1)
            per_driver = spread(sub[f"recall_{r}"])
            print(f"  glance recall {r:>15} (>= 0.5 s): pooled {pooled:.1%}; per driver {per_driver}")
        print(f"  glance precision (>= 0.5 s): per driver {spread(sub.precision_all)}")
        print(f"  |onset error|, median per driver, s: {spread(sub.onset_abs_median_s, '{:.2f}')}")
        print(f"  |duration error|, median per driver, s: {spread(sub.duration_abs_median_s, '{:.2f}')}")
        err = sub.share_error_points
        within = (err.abs() <= 5).mean()
        print(
            f"  eyes-off-road share, predicted - annotated, points: {spread(err, '{:+.0f}')}; "
            f"within 5 points for {within:.0%} of drivers (target >= 80%)"
        )
        annotated, predicted = sub.long_off_road_glances_annotated, sub.long_off_road_glances_predicted
        print(
            "  off-road glances > 2 s per drive, annotated vs predicted (mean): "
            f"{annotated.mean():.2f} vs {predicted.mean():.2f}"
        )
        good = sub[sub.frame_accuracy >= sub.frame_accuracy.quantile(2 / 3)]
        recall = good.recalled_all.sum() / max(good.true_all.sum(), 1)
        within = (good.share_error_points.abs() <= 5).mean()
        r = sub.frame_accuracy.corr(sub.recall_all)
        print(
            f"  the third of drivers with the best per-frame accuracy ({good.frame_accuracy.min():.0%}+): "
            f"glance recall {recall:.1%} (all, pooled), eyes-off-road share within 5 points: {within:.0%}; "
            f"Pearson r of per-frame accuracy and glance recall {r:+.2f}"
        )
    # The two decodings of one HMM, driver by driver.
    by = table.set_index(["method", "driver"])
    gain = by.loc["posterior", "recall_all"] - by.loc["viterbi", "recall_all"]
    closer = by.loc["posterior", "share_error_points"].abs() < by.loc["viterbi", "share_error_points"].abs()
    print(
        f"\nposterior - viterbi, glance recall (all) per driver: {spread(gain, '{:+.0%}')}; posterior "
        f"better for {(gain > 0).mean():.0%}, worse for {(gain < 0).mean():.0%}; eyes-off-road share "
        f"closer to the annotation's for {closer.mean():.0%}"
    )
    if args.save:
        table.to_csv(args.save, index=False)
        print(f"\nper-driver table: {args.save}")
    if args.figure:
        fig = glance_timeline_figure(figure)
        fig.savefig(args.figure, dpi=110)
        print(f"timeline figure: {args.figure}")


def _pose_fold(driver, features, eligible, preset, frames, sets):
    return loso_fold(features, driver, eligible, preset, frames[driver], feature_sets=sets)


def head_poses(warehouse: Path, drives: Path, eligible: list[str]) -> pd.DataFrame:
    """``driver``, ``frame``, ``timestamp_s`` and the solvePnP angles of every frame of every driver."""
    landmarks = read_partitions(warehouse, "landmarks", eligible)
    landmarks["driver"] = landmarks.driver.astype(str)
    return pd.concat(
        [head_pose_table(landmarks[landmarks.driver == d], frame_size(drives, d)) for d in eligible],
        ignore_index=True,
    )


def with_head_pose(features: pd.DataFrame, pose: pd.DataFrame) -> pd.DataFrame:
    """The features table with the angles of its frames."""
    features = features.merge(pose.drop(columns="timestamp_s"), on=["driver", "frame"], how="left")
    missing = features[list(HEAD_POSE_FEATURES)].isna().any(axis=1)
    if missing.any():
        raise ValueError(f"{int(missing.sum())} usable frames without a pose (solvePnP failed)")
    return features


def pose_part(args, warehouse, eligible, features, data: Path) -> None:
    drives = data / "drives"
    pose = head_poses(warehouse, drives, eligible)
    truth_columns = {
        "face_yaw_to_camera": "true_yaw",
        "face_pitch_to_camera": "true_pitch",
        "head_roll": "true_roll",
    }
    truth_rows = []
    for d in eligible:
        truth = drives / d / "truth.parquet"
        if truth.is_file():
            t = pd.read_parquet(truth, columns=["frame", *truth_columns]).rename(columns=truth_columns)
            truth_rows.append(t.merge(pose[pose.driver == d], on="frame"))
    if truth_rows:
        t = pd.concat(truth_rows).dropna(subset=list(HEAD_POSE_FEATURES))
        print("geometric pose against the renderer's truth (frames with a face), per driver:")
        for est, true in zip(HEAD_POSE_FEATURES, truth_columns.values()):
            by = t.groupby("driver")[[est, true]]
            r = by.corr().xs(est, level=1)[true]
            slope = by.apply(lambda g, e=est, k=true: np.polyfit(g[k], g[e], 1)[0])
            print(
                f"  {est} vs {true}: Pearson r median {r.median():.3f} (min {r.min():.3f}); slope median "
                f"{slope.median():.2f} (10th-90th {slope.quantile(0.1):.2f}-{slope.quantile(0.9):.2f})"
            )
    features = with_head_pose(features, pose)
    sets = compared_features("head", geometric=True)
    preset = PRESETS[args.preset]
    overrides = {k: v for k, v in (("n_estimators", args.trees), ("repeats", args.repeats)) if v}
    preset = type(preset)(**(preset.as_dict() | overrides))
    frames = read_partitions(warehouse, "pruning_flags", eligible, columns=["frame"]).groupby("driver").size()
    frames.index = frames.index.astype(str)
    fold = partial(_pose_fold, features=features, eligible=eligible, preset=preset, frames=frames, sets=sets)
    with ProcessPoolExecutor(args.jobs) as pool:
        results = pd.concat(
            list(_progress(pool.map(fold, eligible), len(eligible), "folds")), ignore_index=True
        )
    if args.save_pose:
        results.to_csv(args.save_pose, index=False)
    print(
        f"\nleave-one-driver-out, {len(eligible)} drivers, {preset.n_estimators} trees, "
        f"{'up to ' if preset.stop_se is not None else ''}{preset.repeats} repeats; per-driver mean "
        "accuracy, spread min / 10th / median / 90th / max"
    )
    per = results.groupby(["features", "driver"])[["accuracy", "accuracy_all", "kept_share"]].mean()

    def q(p: pd.DataFrame, column: str) -> str:
        return " / ".join(f"{v:.0%}" for v in p[column].dropna().quantile([0, 0.1, 0.5, 0.9, 1]))

    for name in sets:
        p = per.loc[name]
        print(
            f"  {name:>18}: kept decisions {p.accuracy.mean():.1%} ({q(p, 'accuracy')}; "
            f"{p.accuracy.isna().sum()} drivers none kept), every decision {p.accuracy_all.mean():.1%} "
            f"({q(p, 'accuracy_all')}), kept share {p.kept_share.mean():.1%}"
        )
    wide = per.accuracy_all.unstack("features")
    better = (wide["head_geometric"] > wide["head"]).mean()
    print(f"  every decision: head_geometric beats head for {better:.0%} of drivers")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--data", type=Path, default=Path("data"), help="data root (warehouse/ and drives/)")
    parser.add_argument("--part", choices=("glances", "pose", "both"), default="both")
    parser.add_argument("--preset", choices=sorted(PRESETS), default="quick")
    parser.add_argument("--trees", type=int, help="override the preset's trees")
    parser.add_argument("--repeats", type=int, help="override the preset's repeats (pose part)")
    parser.add_argument("--drivers", type=int, help="keep the first N eligible drivers")
    parser.add_argument(
        "--min-frames",
        type=int,
        help="eligibility: usable frames per region (default: the roster's, else 120)",
    )
    parser.add_argument(
        "--features",
        choices=sorted(compared_features(geometric=True)),
        default="head_eye",
        help="the glance part's feature set (default head_eye, as gaze_decisions)",
    )
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--figure", type=Path, help="write a timeline PNG of the first drivers here")
    parser.add_argument("--figure-drivers", type=int, default=3)
    parser.add_argument("--save", type=Path, help="per-driver glance table (CSV)")
    parser.add_argument(
        "--votes", type=Path, help="keep the forests' votes in this file and reuse them if it exists"
    )
    parser.add_argument("--save-pose", type=Path, help="per-fold pose results (CSV)")
    args = parser.parse_args(argv)

    warehouse = args.data / "warehouse"
    features = read_partitions(warehouse, "features")
    features["driver"] = features.driver.astype(str)
    roster_file = warehouse / "driver_roster.parquet"
    if args.min_frames is None and roster_file.is_file():
        roster = pd.read_parquet(roster_file)
    else:
        roster = driver_roster(features, args.min_frames or 120)
    eligible = sorted(roster.driver[roster.eligible].astype(str))[: args.drivers]
    if len(eligible) < 3:
        raise SystemExit(f"{len(eligible)} eligible drivers in {warehouse}; lower --min-frames or add drives")
    features = features[features.driver.isin(eligible)].reset_index(drop=True)
    print(f"{warehouse}: {len(eligible)} eligible drivers, preset {args.preset}")
    if args.part in ("glances", "both"):
        flags = read_partitions(
            warehouse, "pruning_flags", eligible, columns=["frame", "timestamp_s", "usable", "label"]
        )
        flags["driver"] = flags.driver.astype(str)
        with_pose = (
            with_head_pose(features, head_poses(warehouse, args.data / "drives", eligible))
            if args.features.startswith("head_geometric")
            else features
        )
        glance_part(args, warehouse, eligible, with_pose, flags)
    if args.part in ("pose", "both"):
        pose_part(args, warehouse, eligible, features, args.data)
    return 0


if __name__ == "__main__":
    sys.exit(main())
