"""How many forests the table will take, projected from its first repeats (issue 48).

From each fold's first ``--repeats`` repeats (a two-pass record's first pass, or the first
repeats of a record grown further), project where each rule stops each feature set: its standard
errors falling as 1 / sqrt n (``learning.projected_repeats``) to the rule's bound, ``table_stop``'s
from the spread of the folds' means (``learning.fold_bounds``, each fold against the others) and
``paper_stop``'s half a point on kept accuracy (a set with no standard error of kept accuracy, as
a driver that keeps no decision, runs to the cap under ``paper_stop``). On a record grown further,
the forests it grew are printed beside them, so the projection is checked against what the rule
did:

    python benchmarks/projection.py --record docs/results/paper-size          # 26 folds, grown
    python benchmarks/projection.py --record docs/results/table-stop-seed1/first-pass
"""

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from gaze_pipeline.learning import PRESETS, driver_means, fold_bounds, projected_repeats, standard_errors

SETS = ("head", "head_eye")


def projected_forests(rows: pd.DataFrame, rule: str) -> pd.DataFrame:
    """Per fold and feature set, the repeats ``rule`` is projected to stop at from ``rows``."""
    preset = PRESETS[rule]
    means = driver_means(rows)
    out = []
    for driver, fold in rows.groupby(rows.driver.astype(str)):
        fold = fold.to_dict("records")
        if preset.stop_spread is not None:
            others = means.drop(index=driver)
            bounds = fold_bounds(fold, others, preset.stop_spread, preset.min_folds, preset.stop_se)
        errors = standard_errors(fold)
        for fs in SETS:
            if preset.stop_spread is not None:
                n = projected_repeats(fold, fs, bounds, preset.repeats)
            elif not np.isfinite(errors[fs]):  # paper_stop never stops a set with no standard error
                n = preset.repeats
            else:  # paper_stop: kept accuracy's standard error under stop_se
                k = sum(r["features"] == fs for r in fold)
                n = min(preset.repeats, max(k, math.ceil(k * (errors[fs] / preset.stop_se) ** 2)))
            out.append({"driver": driver, "features": fs, rule: n})
    return pd.DataFrame(out).set_index(["driver", "features"])


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--record", type=Path, required=True, help="a folder of benchmarks/identities.py --record"
    )
    parser.add_argument(
        "--repeats", type=int, default=5, help="project from each set's first REPEATS (default 5)"
    )
    args = parser.parse_args()
    path = args.record / "identities_folds_driver_median.parquet"
    if not path.is_file():
        print(f"{path}: not found; give a folder of benchmarks/identities.py --record", file=sys.stderr)
        return 2
    rows = pd.read_parquet(path)
    grown = rows.groupby([rows.driver.astype(str), "features"]).repeat.nunique().rename("grown")
    first = rows[rows.repeat < args.repeats]
    table = pd.concat(
        [projected_forests(first, "table_stop"), projected_forests(first, "paper_stop"), grown], axis=1
    )
    print(f"{rows.driver.nunique()} folds, projected from each set's first {args.repeats} repeats\n")
    print(table[(table != args.repeats).any(axis=1)].to_markdown())
    print(f"\nforests: table_stop {table.table_stop.sum()}, paper_stop {table.paper_stop.sum()}, "
          f"the record {table.grown.sum()}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
