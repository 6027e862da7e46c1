"""Where the identity effect of rendered drivers comes from (issue 26, item 5): the faces' geometry,
or how the vision path reads rendered faces?

For every eligible driver of a materialized warehouse of rendered drives, the paper's features are
computed twice on the same frames: from the renderer's true landmarks and pupils
(``truth.parquet``), and as the pipeline detected them (the ``features`` table). Printed:

- the identity share of each feature: the variance of the drivers' medians over road-glance frames
  against the variance over all frames (the median over the 136 head and 4 eye features). A share
  near 1 means a driver's face and seat move a feature more than where the driver looks;
- the same share of the vision path's own error (detected minus true), which is what render
  artifacts (a cut-out head, painted eyes) could add;
- leave-one-driver-out accuracy (quick forests) on the true features and the detected ones, with
  the paper's normalisation and with ``driver_median``.

If the true features collapse across drivers as the detected ones do, the identity effect is the
faces' geometry (and the camera's place), not the renderer's artifacts.

    python benchmarks/identity_sources.py --warehouse W/warehouse [--repeats 1]
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from _common import driver_summary, loso_means, warehouse_eligible, warehouse_features

from gaze_pipeline.features import EYE_FEATURES, HEAD_FEATURES, extract_features
from gaze_pipeline.learning import PRESETS
from gaze_pipeline.markup import N_LANDMARKS

COLUMNS = [*HEAD_FEATURES, *EYE_FEATURES]


def true_features(drive: Path, frames: np.ndarray) -> pd.DataFrame:
    """The paper's features of ``frames`` from the renderer's true landmarks and pupils."""
    truth = pd.read_parquet(drive / "truth.parquet").set_index("frame").loc[frames]
    xy = np.stack([truth[[f"{a}{i}" for i in range(N_LANDMARKS)]].to_numpy(float) for a in "xy"], axis=2)
    pupil = {eye: truth[[f"{eye}_pupil_x", f"{eye}_pupil_y"]].to_numpy(float) for eye in ("right", "left")}
    return pd.DataFrame(extract_features(xy, pupil["right"], pupil["left"]), index=frames)[COLUMNS]


def identity_share(values: pd.DataFrame, drivers: np.ndarray, road: np.ndarray) -> pd.Series:
    """Per column: variance of the drivers' road-frame medians over the variance of all rows."""
    medians = values[road].groupby(drivers[road]).median()
    return medians.var() / values.var()


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--warehouse", type=Path, required=True, help="a materialized warehouse of rendered drives"
    )
    parser.add_argument("--repeats", type=int, default=1, help="repeats per fold (default 1)")
    args = parser.parse_args()
    drives = args.warehouse.parent / "drives"
    eligible = warehouse_eligible(args.warehouse)
    detected = warehouse_features(args.warehouse)
    frames_total = detected.groupby("driver").frame.max() + 1
    detected = detected[detected.driver.isin(eligible) & detected.region.notna()].reset_index(drop=True)
    parts = [true_features(drives / d, g.frame.to_numpy()) for d, g in detected.groupby("driver", sort=False)]
    true = detected.copy()
    true[COLUMNS] = pd.concat(parts).to_numpy()
    drivers = detected.driver.to_numpy()
    road = (detected.region == "road").to_numpy()
    error = detected[COLUMNS] - true[COLUMNS]

    shares = pd.DataFrame({
        "true features": identity_share(true[COLUMNS], drivers, road),
        "detected features": identity_share(detected[COLUMNS], drivers, road),
        "vision error (detected - true)": identity_share(error, drivers, road),
    })  # fmt: skip
    head, eye = shares.loc[list(HEAD_FEATURES)], shares.loc[list(EYE_FEATURES)]
    print(f"{len(eligible)} drivers, {len(detected)} labelled frames with features\n")
    print("identity share (variance of drivers' road-frame medians / variance over all frames), median:")
    print(pd.DataFrame({"head (136)": head.median(), "eye (4)": eye.median()}).T.to_markdown(floatfmt=".3f"))
    # How big the vision path's per-driver bias is beside the true features' driver-to-driver spread.
    bias = error[road].groupby(drivers[road]).median().std()
    spread = true[COLUMNS][road].groupby(drivers[road]).median().std()
    print(f"\nper-driver bias of the vision path / drivers' spread of true road medians, median over head "
          f"features: {(bias / spread)[list(HEAD_FEATURES)].median():.3f}, eye: "
          f"{(bias / spread)[list(EYE_FEATURES)].median():.3f}\n")  # fmt: skip

    parts = []
    for source, table in (("true", true), ("detected", detected)):
        for normalisation in ("paper", "driver_median"):
            start = time.perf_counter()
            preset = replace(PRESETS["quick"], repeats=args.repeats, normalisation=normalisation)
            means = loso_means(table, eligible, preset, frames_total)
            parts.append(means.assign(source=source, normalisation=normalisation))
            print(f"{source}, {normalisation}: {len(eligible)} folds in {time.perf_counter() - start:.0f} s")
    summary = driver_summary(pd.concat(parts), ["source", "normalisation", "features"])
    print(f"\nleave-one-driver-out, quick forests, {args.repeats} repeat(s), means over drivers\n")
    print(summary.to_markdown(floatfmt=".3f"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
