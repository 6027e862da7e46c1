"""The owl / lizard contrast of a materialized warehouse, re-run with a lighter preset or other
feature sets, without touching the warehouse.

    python benchmarks/owl_lizard_contrast.py --warehouse data/warehouse [--trees 40 --repeats 1]
    python benchmarks/owl_lizard_contrast.py --warehouse data/warehouse --eyelids eye
    python benchmarks/owl_lizard_contrast.py --warehouse data/warehouse --drivers 12

``--eyelids eye`` counts the eye-contour landmarks 36-47 with the eye pose instead of the head pose
(the paper's head features are all 68 landmarks; see ``gaze_pipeline.learning.compared_features``),
to measure how much of the eyes' direction the lids carry into the head features. ``--drivers N``
keeps the first N eligible drivers, to see how the contrast depends on the population's size.

Prints overall accuracy per feature set (over kept decisions, the paper's, and over every
decision), the owl / mixed / lizard groups (owlness terciles) with their mean accuracy increase,
and Pearson r between owlness and the increase, both ways.
"""

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from pathlib import Path

import pandas as pd

from gaze_pipeline.evaluation import (
    owl_lizard_groups,
    owlness_increase_correlation,
    owlness_table,
    per_driver_accuracy,
)
from gaze_pipeline.features import EYELIDS
from gaze_pipeline.learning import Preset, loso_fold
from gaze_pipeline.warehouse.partitions import read_partitions


def _fold(driver, features, eligible, preset, frames):
    return loso_fold(features, driver, eligible, preset, frames[driver])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--warehouse", type=Path, default=Path("data/warehouse"))
    parser.add_argument("--trees", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--drivers", type=int, help="keep the first N eligible drivers")
    parser.add_argument(
        "--eyelids",
        choices=EYELIDS,
        default="head",
        help="the pose landmarks 36-47 count toward (default head)",
    )
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)

    roster = pd.read_parquet(args.warehouse / "driver_roster.parquet")
    eligible = sorted(roster.driver[roster.eligible].astype(str))[: args.drivers]
    features = read_partitions(args.warehouse, "features", eligible)
    frames = read_partitions(args.warehouse, "pruning_flags", eligible).groupby("driver").size().to_dict()
    preset = Preset(n_estimators=args.trees, repeats=args.repeats, eyelids=args.eyelids)
    fold = partial(_fold, features=features, eligible=eligible, preset=preset, frames=frames)
    with ProcessPoolExecutor(args.jobs) as pool:
        results = pd.concat(list(pool.map(fold, eligible)))
    people, groups = owl_lizard_groups(owlness_table(features), per_driver_accuracy(results))
    head_pose = "all 68 landmarks" if args.eyelids == "head" else "56 landmarks, eyelids with the eyes"
    print(f"{len(eligible)} drivers, {args.trees} trees, {args.repeats} repeats, head pose: {head_pose}")
    means = results.groupby("features")[["accuracy", "accuracy_all"]].mean()
    for name, row in means.iterrows():
        print(f"accuracy, {name}: {row.accuracy:.1%} of kept decisions, {row.accuracy_all:.1%} of all")
    print(groups.round(3).to_string(index=False))
    gap = groups.set_index("group")
    for column, what in (("increase", "kept decisions"), ("increase_all", "every decision")):
        difference = 100 * (gap.loc["lizard", column] - gap.loc["owl", column])
        print(f"lizard minus owl increase, {what}: {difference:+.1f} points")
        r, left_out = owlness_increase_correlation(people, column)
        print(
            f"Pearson r, owlness vs increase, {what}: {r:+.2f} over {len(people) - len(left_out)} drivers",
            end="",
        )
        print(f" (left out, accuracy undefined: {', '.join(left_out)})" if left_out else "")
    return 0


if __name__ == "__main__":
    sys.exit(main())
