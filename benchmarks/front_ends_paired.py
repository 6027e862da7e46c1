"""dlib against the mesh on the same rendered drivers, driver by driver (issue 45 item 6).

``benchmarks/identities.py --keep K --vision dlib`` and ``--vision mesh`` leave two warehouses of
one population: ``K/data/warehouse`` and ``K/data-mesh/warehouse``. Each front end's table
(``identities.py`` prints it) averages over its own eligible drivers, and the two sets differ where
one front end gives a driver too few usable frames of a region. This script compares them where
both evaluated the same driver: per driver, the every-decision and kept accuracy of head and
head + eye for each front end, and the mesh's difference, with the mean difference's 95% interval
from a bootstrap over drivers (the spread the default is chosen against).

    python benchmarks/front_ends_paired.py K [K2 ...]   # one or more populations, pooled

With several folders the drivers of every population are pooled (a driver is its population's
folder and id).
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from gaze_pipeline import evaluation as ev

#: Per-driver columns compared, as ``evaluation.per_driver_accuracy`` names them.
FIGURES = {
    "every decision, head": "accuracy_all_head",
    "every decision, head + eye": "accuracy_all_head_eye",
    "kept accuracy, head": "accuracy_head",
    "kept accuracy, head + eye": "accuracy_head_eye",
    "increase, every decision": "increase_all",
}
FRONT_ENDS = {"dlib": "data", "mesh": "data-mesh"}


def per_driver(keep: Path) -> pd.DataFrame:
    """Each front end's per-driver accuracies in one population, side by side (a row per driver
    either evaluated; NaN where one did not)."""
    sides = []
    for front_end, folder in FRONT_ENDS.items():
        results = keep / folder / "warehouse" / "loso_results.parquet"
        if not results.is_file():
            raise FileNotFoundError(
                f"{results}: no evaluation; run benchmarks/identities.py --keep {keep} --vision {front_end}"
            )
        acc = ev.per_driver_accuracy(pd.read_parquet(results)).set_index("driver")
        sides.append(acc[list(FIGURES.values())].add_prefix(f"{front_end}:"))
    out = pd.concat(sides, axis=1)
    out.index = [f"{keep.name}/{d}" for d in out.index]
    return out


def bootstrap_interval(values: np.ndarray, draws: int = 10000, seed: int = 45) -> tuple[float, float]:
    """95% interval of the mean of ``values`` over ``draws`` resamples (percentile bootstrap)."""
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(draws, len(values)), replace=True).mean(axis=1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def paired_table(drivers: pd.DataFrame) -> pd.DataFrame:
    """Per figure: each front end's mean over its own drivers, the mean over the drivers both
    evaluated, the mesh's mean difference there with its bootstrap 95% interval, and how many of
    those drivers the mesh does better or worse on."""
    rows = {}
    for name, column in FIGURES.items():
        a, b = drivers[f"dlib:{column}"], drivers[f"mesh:{column}"]
        both = a.notna() & b.notna()
        diff = (b - a)[both].to_numpy(float)
        lo, hi = bootstrap_interval(diff)
        rows[name] = {
            "dlib, own drivers": a.mean(),
            "mesh, own drivers": b.mean(),
            "drivers in both": int(both.sum()),
            "dlib, both": a[both].mean(),
            "mesh, both": b[both].mean(),
            "mesh - dlib": diff.mean(),
            "95% interval": f"{lo:+.3f} .. {hi:+.3f}",
            "sd of differences": diff.std(ddof=1),
            "mesh better / worse": f"{int((diff > 1e-9).sum())} / {int((diff < -1e-9).sum())}",
        }
    return pd.DataFrame(rows).T


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("keep", type=Path, nargs="+", help="identities.py --keep folders, one per population")
    args = parser.parse_args()
    try:
        drivers = pd.concat([per_driver(k) for k in args.keep])
    except FileNotFoundError as err:
        print(err, file=sys.stderr)
        return 2
    only = {fe: sorted(drivers.index[drivers[f"{fe}:accuracy_all_head"].notna()
                                     & drivers[f"{o}:accuracy_all_head"].isna()])
            for fe, o in (("dlib", "mesh"), ("mesh", "dlib"))}  # fmt: skip
    print(f"{len(drivers)} drivers evaluated by either front end; only by dlib: {only['dlib'] or 'none'}; "
          f"only by the mesh: {only['mesh'] or 'none'}\n")  # fmt: skip
    print("per driver, every decision (head | head + eye)\n")
    every = ("accuracy_all_head", "accuracy_all_head_eye")
    shown = drivers[[f"{fe}:{c}" for c in every for fe in FRONT_ENDS]]
    print(shown.to_markdown(floatfmt=".3f"))
    print(f"\n{paired_table(drivers).to_markdown(floatfmt='.3f')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
