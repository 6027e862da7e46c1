"""Normalisations beyond ``driver_median`` (issue 26, item 1's others), leave-one-driver-out on
materialized warehouses of distinct faces: does anything add to centring on the driver's median?

Variants, each label-free and without a calibration step, all centred on the driver's median last:

- ``driver_median``: the evaluation's default (each feature minus the driver's median);
- ``procrustes``: each driver's landmarks first mapped by the similarity transform (rotation and
  uniform scale) that best aligns the driver's median shape with the population's mean shape (the
  mean of every driver's median shape), so displacements of differently shaped or tilted faces are
  measured in one frame; the pupils as ``driver_median``;
- ``pose``: ``driver_median`` and the solvePnP head pose (yaw, pitch, roll) relative to the
  driver's median pose added to both feature sets.

Per variant and warehouse: every-decision accuracy, kept accuracy and kept share for head and head +
eye (means over drivers), and the spread over drivers (sd, min of every-decision head + eye).

    python benchmarks/normalisation_variants.py --warehouse W1/warehouse,W2/warehouse [--repeats 3]
"""

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from _common import driver_summary, loso_means, warehouse_eligible, warehouse_features

from gaze_pipeline.features import HEAD_FEATURES, HEAD_POSE_FEATURES
from gaze_pipeline.learning import FEATURE_SETS, PRESETS, normalise
from gaze_pipeline.markup import N_LANDMARKS
from gaze_pipeline.vision.head_pose import head_pose_table

VARIANTS = ("driver_median", "procrustes", "pose")


def similarity_to(source: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray]:
    """Scale and rotation (2, 2) best mapping the centred ``source`` shape (68, 2) onto the centred
    ``target`` (least squares, no reflection): ``scale * (source - mean) @ rotation``."""
    a, b = source - source.mean(0), target - target.mean(0)
    u, s, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(u @ vt))
    rotation = u @ np.diag([1.0, d]) @ vt
    return float((s * [1.0, d]).sum() / (a**2).sum()), rotation


def procrustes(features: pd.DataFrame) -> pd.DataFrame:
    """Each driver's landmark columns mapped by its median shape's similarity to the mean shape."""
    xy = features[list(HEAD_FEATURES)].to_numpy(float).reshape(-1, N_LANDMARKS, 2)
    drivers = features.driver.astype(str).to_numpy()
    medians = {d: np.nanmedian(xy[drivers == d], axis=0) for d in np.unique(drivers)}
    mean_shape = np.mean(list(medians.values()), axis=0)
    out = xy.copy()
    for d, median in medians.items():
        scale, rotation = similarity_to(median, mean_shape)
        rows = drivers == d
        out[rows] = scale * (xy[rows] - median.mean(0)) @ rotation
    result = features.copy()
    result[list(HEAD_FEATURES)] = out.reshape(len(features), -1)
    return result


def with_pose(features: pd.DataFrame, warehouse: Path) -> pd.DataFrame:
    """``features`` with the head-pose angles of its frames (from the warehouse's landmarks)."""
    parts = []
    for driver in features.driver.astype(str).unique():
        drive = json.loads((warehouse.parent / "drives" / driver / "drive.json").read_text())
        landmarks = pd.read_parquet(warehouse / "landmarks" / f"driver={driver}")
        pose = head_pose_table(landmarks, (drive["width"], drive["height"]))
        parts.append(pose[["frame", *HEAD_POSE_FEATURES]].assign(driver=driver))
    return features.merge(pd.concat(parts), on=["driver", "frame"], how="left", validate="1:1")


def variant_data(name: str, features: pd.DataFrame, warehouse: Path) -> tuple[pd.DataFrame, dict]:
    if name == "driver_median":
        return normalise(features, "driver_median"), dict(FEATURE_SETS)
    if name == "procrustes":
        return normalise(procrustes(features), "driver_median"), dict(FEATURE_SETS)
    sets = {k: [*v, *HEAD_POSE_FEATURES] for k, v in FEATURE_SETS.items()}
    return normalise(with_pose(features, warehouse), "driver_median"), sets


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--warehouse", required=True, help="comma-separated materialized warehouses")
    parser.add_argument("--repeats", type=int, default=3, help="repeats per fold (default 3, quick's)")
    parser.add_argument("--variants", default=",".join(VARIANTS), help=f"default {','.join(VARIANTS)}")
    args = parser.parse_args()
    # The variants centre here, so the protocol runs with the paper's normalisation (none more).
    preset = replace(PRESETS["quick"], repeats=args.repeats, normalisation="paper")
    parts = []
    for warehouse in map(Path, args.warehouse.split(",")):
        features = warehouse_features(warehouse)
        eligible = warehouse_eligible(warehouse)
        frames = features.groupby("driver").frame.max() + 1
        for name in args.variants.split(","):
            start = time.perf_counter()
            data, sets = variant_data(name, features, warehouse)
            means = loso_means(data, eligible, preset, frames, feature_sets=sets)
            parts.append(means.assign(warehouse=str(warehouse), variant=name))
            print(
                f"{warehouse}: {name}, {len(eligible)} folds in {time.perf_counter() - start:.0f} s",
                flush=True,
            )
    summary = driver_summary(pd.concat(parts), ["warehouse", "variant", "features"])
    print(f"\nquick forests, {args.repeats} repeat(s); means over drivers\n")
    print(summary.to_markdown(floatfmt=".3f"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
