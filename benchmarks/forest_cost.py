"""Wall time and peak memory of one leave-one-driver-out fold at the quick preset and of one
forest at the paper preset (2000 trees, depth 25), on a materialized warehouse's features.

    python benchmarks/forest_cost.py [--warehouse data/warehouse] [--skip-paper]

Each measurement runs in its own process so its peak resident memory is its own.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

CHILD = r"""
import json, pickle, resource, sys, time
from pathlib import Path
import numpy as np, pandas as pd
from gaze_pipeline.warehouse.partitions import read_partitions
from gaze_pipeline.learning import PRESETS, FEATURE_SETS, balance_by_subsampling, loso_fold, train_forest
warehouse, what = sys.argv[1], sys.argv[2]
feats = read_partitions(warehouse, "features")
roster = pd.read_parquet(Path(warehouse, "driver_roster.parquet"))
eligible = sorted(roster.driver[roster.eligible].astype(str))
held = eligible[0]
start = time.perf_counter()
if what == "quick_fold":
    frames = len(pd.read_parquet(Path(warehouse, "pruning_flags", f"driver={held}", "data.parquet")))
    loso_fold(feats, held, eligible, PRESETS["quick"], frames)
    extra = {"forests": 2 * PRESETS["quick"].repeats}
else:
    train = feats[feats.driver.isin(eligible[1:]) & feats.region.notna()]
    idx = balance_by_subsampling(train.region.to_numpy(), np.random.default_rng(0))
    X, y = train[FEATURE_SETS["head_eye"]].to_numpy()[idx], train.region.to_numpy()[idx]
    forest = train_forest(X, y, PRESETS["paper"], 0, n_jobs=int(sys.argv[3]))
    extra = {"training_frames": len(idx), "pickled_mb": len(pickle.dumps(forest)) / 1e6}
wall = time.perf_counter() - start
print(json.dumps({"wall_s": wall, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "eligible": len(eligible)} | extra))
"""


def measure(warehouse: Path, what: str, jobs: int = 1) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(warehouse), what, str(jobs)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--warehouse", type=Path, default=Path("data/warehouse"))
    parser.add_argument("--jobs", type=int, default=2, help="cores for the paper forest (default 2)")
    parser.add_argument("--skip-paper", action="store_true", help="only the quick fold")
    args = parser.parse_args(argv)
    q = measure(args.warehouse, "quick_fold")
    print(
        f"one fold, quick preset ({q['forests']} forests, {q['eligible']} eligible drivers): "
        f"{q['wall_s']:.1f} s wall, {q['peak_mb']:.0f} MB peak"
    )
    if not args.skip_paper:
        p = measure(args.warehouse, "paper_forest", args.jobs)
        print(
            f"one forest, paper preset (2000 trees, depth 25, {p['training_frames']} training frames, "
            f"{args.jobs} cores): {p['wall_s']:.1f} s wall, {p['peak_mb']:.0f} MB peak, "
            f"{p['pickled_mb']:.0f} MB pickled"
        )
        print(
            f"paper protocol estimate: {p['eligible']} folds x 100 repeats x 2 feature sets = "
            f"{p['eligible'] * 200} forests ~ {p['eligible'] * 200 * p['wall_s'] / 3600:.0f} h "
            f"on {args.jobs} cores"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
