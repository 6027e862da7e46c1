"""Two cores, two ways to spend them on the paper-size folds: one forest on both cores at a time
(``--jobs 1 --forest-jobs 2`` of ``benchmarks/identities.py``), or two forests at once on one core
each (``--jobs 2 --forest-jobs 1``, two folds side by side).

    python benchmarks/forest_threads.py --warehouse DIR [--driver d012] [--trees 200] [--engine onedal_hist]

On one fold's first repeat (its balanced draws and forest seed, head + eye features, the paper_stop
preset's normalisation), each in a fresh process:

- ``one on 2 threads``: one forest of ``--trees`` trees with ``n_jobs=2``;
- ``two on 1 thread``: two processes started together, each the same forest with ``n_jobs=1``.

Prints each one's seconds and the throughput (forests per hour) of each way, and whether the forest
grown on 1 thread votes exactly as the one grown on 2 (if not, the thread count is a setting of the
results, not of the speed). The forest's time is proportional to its trees, so a few hundred trees
measure the paper's 2000.
"""

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from _common import run_child, run_children, warehouse_eligible, warehouse_features


def grow(spec: dict) -> dict:
    """One forest as ``loso_fold`` grows it for repeat 0; its seconds and a digest of its votes."""
    from gaze_pipeline.learning import FEATURE_SETS, PRESETS, forest_votes, normalise
    from gaze_pipeline.learning.loso import fold_data, repeat_draws

    warehouse = Path(spec["warehouse"])
    preset = replace(PRESETS["paper_stop"], n_estimators=spec["trees"], engine=spec["engine"])
    features = normalise(warehouse_features(warehouse), preset.normalisation)
    train, test = fold_data(features, spec["driver"], warehouse_eligible(warehouse))
    train_idx, _, seed = repeat_draws(preset, spec["driver"], 0, train, test)
    columns = FEATURE_SETS["head_eye"]
    X, y = train[columns].to_numpy()[train_idx], train.region.to_numpy()[train_idx]
    start = time.time()
    _, proba = forest_votes(X, y, test[columns].to_numpy(), preset, seed, spec["n_jobs"])
    end = time.time()
    return {"start": start, "end": end, "frames": len(train_idx), "votes": proba.tolist()}


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--warehouse", type=Path, default=Path("data/warehouse"))
    parser.add_argument("--driver", help="the held-out driver (default: the first eligible)")
    parser.add_argument("--trees", type=int, default=200, help="trees per forest (default 200)")
    parser.add_argument("--engine", default="onedal_hist", help="forest engine (default onedal_hist)")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(grow(json.loads(args.child))))
        return 0
    if not (args.warehouse / "driver_roster.parquet").is_file():
        print(
            f"{args.warehouse}: no driver_roster.parquet; materialize the vision assets first",
            file=sys.stderr,
        )
        return 2
    driver = args.driver or warehouse_eligible(args.warehouse)[0]
    spec = {"warehouse": str(args.warehouse), "driver": driver, "trees": args.trees, "engine": args.engine}
    two_threads = run_child(__file__, spec | {"n_jobs": 2})
    pair = run_children(__file__, [spec | {"n_jobs": 1}] * 2)
    one = two_threads["end"] - two_threads["start"]
    both = max(c["end"] for c in pair) - min(c["start"] for c in pair)
    each = [c["end"] - c["start"] for c in pair]
    votes = [np.asarray(c["votes"]) for c in (two_threads, *pair)]
    print(f"fold {driver}, {two_threads['frames']} training frames, {args.trees} trees, {args.engine}")
    print(f"one on 2 threads: {one:.1f} s, {3600 / one:.1f} forests / h")
    print(f"two on 1 thread: {both:.1f} s for both ({each[0]:.1f}, {each[1]:.1f} s each), "
          f"{7200 / both:.1f} forests / h")  # fmt: skip
    print(f"two at once / one on 2 threads, throughput: {one * 2 / both:.2f}")
    print(f"votes, largest difference: 1 thread against 2 {np.abs(votes[1] - votes[0]).max():.3g}, "
          f"the two 1-thread forests {np.abs(votes[1] - votes[2]).max():.3g}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
