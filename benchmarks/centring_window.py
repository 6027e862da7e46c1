"""How much of a drive ``driver_median`` needs (issue 26): the held-out driver centred on its first
N seconds only, the training drivers on their whole drives, as a system that decides while the
drive goes on (``classify`` on a stream) would be.

For each eligible driver of a materialized warehouse and each window, one leave-one-driver-out repeat
with head + eye features: the held-out driver's features minus its median over ``timestamp_s < N``,
scored on every frame of the drive. The whole drive is the last column.

    python benchmarks/centring_window.py --warehouse W/warehouse --seconds 5,10,20,30
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd
from _common import warehouse_eligible, warehouse_features

from gaze_pipeline.learning import FEATURE_SETS, PRESETS, loso_fold, normalise


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--warehouse", type=Path, required=True, help="a materialized warehouse")
    parser.add_argument("--seconds", default="5,10,20,30", help="windows, seconds (default 5,10,20,30)")
    parser.add_argument("--repeats", type=int, default=1, help="repeats per fold (default 1)")
    args = parser.parse_args()
    windows = [float(s) for s in args.seconds.split(",")]
    features = warehouse_features(args.warehouse)
    eligible = warehouse_eligible(args.warehouse)
    # Centring happens here, so the protocol itself runs with the paper's normalisation (none more).
    preset = replace(PRESETS["quick"], repeats=args.repeats, normalisation="paper")
    trained = normalise(features, "driver_median")
    sets = {"head_eye": FEATURE_SETS["head_eye"]}
    rows, start = [], time.perf_counter()
    for driver in eligible:
        mine = features.driver.astype(str) == driver
        for window in [*windows, None]:
            held_out = normalise(features[mine], "driver_median", first_s=window)
            data = pd.concat([trained[~mine], held_out]).sort_index()
            frames = int(mine.sum())
            r = loso_fold(data, driver, eligible, preset, frames_total=frames, feature_sets=sets)
            name = "whole drive" if window is None else f"first {window:g} s"
            rows.append(
                {"driver": driver, "window": name}
                | r[["accuracy_all", "accuracy", "kept_share"]].mean().to_dict()
            )
    table = pd.DataFrame(rows)
    order = [f"first {w:g} s" for w in windows] + ["whole drive"]
    summary = table.groupby("window").agg(
        every_decision=("accuracy_all", "mean"), every_decision_min=("accuracy_all", "min"),
        kept_accuracy=("accuracy", "mean"), kept_share=("kept_share", "mean"),
    ).reindex(order)  # fmt: skip
    print(f"{len(eligible)} drivers, head + eye, quick forests, {args.repeats} repeat(s), "
          f"{time.perf_counter() - start:.0f} s\n")  # fmt: skip
    print(summary.to_markdown(floatfmt=".3f"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
