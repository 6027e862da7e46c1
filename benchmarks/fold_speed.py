"""One leave-one-driver-out fold at the paper's forest size, through Dagster, against scikit-learn's
``RandomForestClassifier(n_jobs=...)`` looping over the same forests.

    python benchmarks/fold_speed.py --warehouse DIR [--driver d008] [--repeats 2] [--trees 2000]
        [--jobs 2] [--engines sklearn,ydf,onedal,onedal_hist]

Paths, each in its own process (so its peak resident memory is its own), on the same fold, the same
balanced draws and the same forest seeds:

- ``loop``: for each repeat and feature set, ``RandomForestClassifier(n_estimators, max_depth=25,
  random_state=seed, n_jobs=jobs).fit(X, y).predict_proba(X_test)``: the whole forest held, then
  scored;
- ``dagster``: ``dagster.materialize`` of the ``loso_folds`` asset for that driver with
  ``EvaluationSettings(preset="paper", repeats=..., n_jobs=jobs)``, written into a scratch warehouse
  whose inputs link to ``--warehouse`` (nothing is written there);
- ``dagster, ydf``, ``dagster, onedal`` and ``dagster, onedal_hist``: the same asset with that
  ``engine`` (other forests: their agreement with the exact protocol is
  ``benchmarks/protocol_cost.py --agreement``'s).

Each path prints its wall time, peak memory, and the accuracy over every decision and the kept share
per feature set, averaged over the repeats, so a speed-up that changed the decisions shows.
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from _common import peak_mb, run_child, warehouse_eligible, warehouse_features

SCORED = ("accuracy", "kept_share", "accuracy_all")


def loop(spec: dict) -> dict:
    from sklearn.ensemble import RandomForestClassifier

    from gaze_pipeline.learning import (
        PRESETS,
        Decisions,
        compared_features,
        decide_proba,
        fold_data,
        repeat_draws,
        score_repeat,
    )

    warehouse = Path(spec["warehouse"])
    eligible = warehouse_eligible(warehouse)
    preset = PRESETS["paper"]
    train, test = fold_data(warehouse_features(warehouse), spec["driver"], eligible)
    rows = []
    start = time.perf_counter()
    for repeat in range(spec["repeats"]):
        train_idx, test_idx, seed = repeat_draws(preset, spec["driver"], repeat, train, test)
        for name, columns in compared_features().items():
            forest = RandomForestClassifier(
                n_estimators=spec["trees"], max_depth=preset.max_depth, random_state=seed, n_jobs=spec["jobs"]
            ).fit(train[columns].to_numpy()[train_idx], train.region.to_numpy()[train_idx])
            natural = decide_proba(forest.classes_, forest.predict_proba(test[columns].to_numpy()), 10.0)
            del forest
            balanced = Decisions(
                natural.region[test_idx], natural.confidence[test_idx], natural.kept[test_idx]
            )
            truth = test.region.to_numpy()[test_idx]
            rows.append(score_repeat(spec["driver"], repeat, name, truth, balanced, natural.kept, 1, 30.0))
    wall = time.perf_counter() - start
    return {"wall_s": wall, "rows": [{"features": r["features"]} | {k: r[k] for k in SCORED} for r in rows]}


def dagster_fold(spec: dict) -> dict:
    import dagster as dg

    from assets.evaluation import EvaluationSettings, loso_folds
    from assets.resources import Warehouse, warehouse_resources

    source = Path(spec["warehouse"]).resolve()
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("driver_roster.parquet", "features", "pruning_flags"):
            Path(tmp, name).symlink_to(source / name)
        settings = {"preset": "paper", "repeats": spec["repeats"], "n_estimators": spec["trees"],
                    "n_jobs": spec["jobs"]}  # fmt: skip
        if spec["engine"] != "sklearn":
            settings["engine"] = spec["engine"]
        instance = dg.DagsterInstance.ephemeral()
        instance.add_dynamic_partitions("drivers", [spec["driver"]])
        start = time.perf_counter()
        result = dg.materialize(
            [loso_folds],
            instance=instance,
            partition_key=spec["driver"],
            resources=warehouse_resources(Warehouse(base_dir=tmp))
            | {"evaluation": EvaluationSettings(**settings)},
        )
        wall = time.perf_counter() - start
        if not result.success:
            raise RuntimeError("the loso_folds run failed")
        folds = pd.read_parquet(Path(tmp, "loso_folds", f"driver={spec['driver']}", "data.parquet"))
    return {"wall_s": wall, "rows": folds[["features", *SCORED]].to_dict("records")}


def child(spec: dict) -> dict:
    out = loop(spec) if spec["path"] == "loop" else dagster_fold(spec)
    return out | {"peak_mb": peak_mb()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--warehouse", type=Path, default=Path("data/warehouse"))
    parser.add_argument("--driver", help="held-out driver (default: the first eligible)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--trees", type=int, default=2000)
    parser.add_argument("--jobs", type=int, default=2, help="cores per forest (default 2)")
    from gaze_pipeline.learning import ENGINES

    parser.add_argument(
        "--engines", default="sklearn", help=f"dagster paths, comma-separated: {', '.join(ENGINES)}"
    )
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(json.loads(args.child))))
        return 0
    driver = args.driver or warehouse_eligible(args.warehouse)[0]
    base = {"warehouse": str(args.warehouse), "driver": driver, "repeats": args.repeats, "trees": args.trees,
            "jobs": args.jobs}  # fmt: skip
    paths = [("loop", "sklearn")] + [("dagster", e) for e in args.engines.split(",")]
    drivers = len(warehouse_eligible(args.warehouse))
    print(f"fold {driver} of {drivers} eligible, {args.repeats} repeats x 2 feature sets, "
          f"{args.trees} trees, depth 25, {args.jobs} cores")  # fmt: skip
    measured = {}
    for path, engine in paths:
        name = "loop (RandomForestClassifier)" if path == "loop" else f"dagster loso_folds, {engine}"
        out = run_child(__file__, base | {"path": path, "engine": engine})
        measured[name] = out
        means = pd.DataFrame(out["rows"]).groupby("features")[list(SCORED)].mean()
        figures = "; ".join(
            f"{f}: accuracy {m.accuracy:.3f}, kept {m.kept_share:.4f}, every decision {m.accuracy_all:.3f}"
            for f, m in means.iterrows()
        )
        print(f"{name:34s} {out['wall_s']:7.1f} s  {out['peak_mb']:6.0f} MB peak  {figures}", flush=True)
    reference = measured["loop (RandomForestClassifier)"]
    for name, out in measured.items():
        if name.startswith("dagster"):
            same = pd.DataFrame(out["rows"])[list(SCORED)].sub(pd.DataFrame(reference["rows"])[list(SCORED)])
            print(f"{name}: {reference['wall_s'] / out['wall_s']:.2f}x the loop's speed; largest score "
                  f"difference {np.nanmax(np.abs(same.to_numpy())):.4f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
