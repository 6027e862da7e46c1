"""Drivers the model never saw, from many faces (issue 26): the paper's table per normalisation.

Renders ``--drivers`` drives from the photos in ``--faces`` (one identity per photo, in turn), runs
the vision pass, features and the roster through Dagster (``gaze-pipeline demo``, which also
evaluates with the ``paper`` normalisation), then materializes ``loso_folds`` for every eligible
driver and ``loso_results``, ``owlness`` and ``owl_lizard_groups`` again through Dagster with each
other normalisation (``EvaluationSettings(normalisation=...)``), and prints the paper's table for
each side by side: kept accuracy and share, every-decision accuracy, decision rates, r(owlness,
increase) over kept and over every decision, the groups' increases, and the per-driver spread.

    python benchmarks/identities.py                         # 16 drivers x 60 s, seed 0, quick
    python benchmarks/identities.py --seed 1 --faces ../shared/realdata/pexels_pupils_test
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from gaze_pipeline import evaluation as ev
from gaze_pipeline.features import NORMALISATIONS

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FACES = ROOT.parent / "shared" / "realdata" / "pexels_pupils_dev"
#: Keep Dagster's console to warnings: a line per event would bury the table.
QUIET = {"loggers": {"console": {"config": {"log_level": "WARNING"}}}}


def _fold(spec: tuple[str, str, dict]) -> tuple[str, bool]:
    import dagster as dg

    from assets.evaluation import EvaluationSettings, loso_folds
    from assets.resources import Warehouse, warehouse_resources

    driver, base_dir, settings = spec
    with dg.instance_for_test() as instance:
        instance.add_dynamic_partitions("drivers", [driver])
        result = dg.materialize(
            [loso_folds],
            partition_key=driver,
            instance=instance,
            resources=warehouse_resources(Warehouse(base_dir=base_dir))
            | {"evaluation": EvaluationSettings(**settings)},
            raise_on_error=False,
            run_config=QUIET,
        )
    return driver, result.success


def evaluate(warehouse: Path, drivers: list[str], settings: dict, jobs: int) -> None:
    """loso_folds of every driver, then the combining assets, through Dagster with ``settings``."""
    import dagster as dg

    from assets.evaluation import EvaluationSettings, loso_results, owl_lizard_groups, owlness_asset
    from assets.resources import Warehouse, warehouse_resources

    with ProcessPoolExecutor(jobs) as pool:
        failed = [d for d, ok in pool.map(_fold, [(d, str(warehouse), settings) for d in drivers]) if not ok]
    if failed:
        raise RuntimeError(f"loso_folds failed for {failed}")
    resources = warehouse_resources(Warehouse(base_dir=str(warehouse))) | {
        "evaluation": EvaluationSettings(**settings)
    }
    assert dg.materialize(
        [loso_results, owlness_asset, owl_lizard_groups], resources=resources, run_config=QUIET
    ).success


def paper_table(warehouse: Path) -> dict[str, float]:
    """The paper's figures from a warehouse's loso_results, owlness and owl_lizard_groups."""
    results = pd.read_parquet(warehouse / "loso_results.parquet")
    groups = pd.read_parquet(warehouse / "owl_lizard_groups.parquet")
    t = ev.overall(results).set_index("features")
    per = ev.per_driver_accuracy(results)
    _, summary = ev.owl_lizard_groups(
        pd.read_parquet(warehouse / "owlness.parquet"), per, float(groups.lizard_below.iloc[0]),
        float(groups.owl_above.iloc[0]),
    )  # fmt: skip
    summary = summary.set_index("group")
    kept = results.groupby(["features", "driver"]).kept_decisions.sum().unstack(0)
    out = {}
    for fs, name in (("head", "head"), ("head_eye", "head + eye")):
        out[f"kept accuracy, {name}"] = t.loc[fs, "accuracy"]
        out[f"kept share, {name}"] = t.loc[fs, "kept_share"]
        out[f"every decision, {name}"] = t.loc[fs, "accuracy_all"]
        out[f"decisions/s detected, {name}"] = t.loc[fs, "decision_rate_detected_hz"]
        out[f"decisions/s all frames, {name}"] = t.loc[fs, "decision_rate_all_hz"]
        out[f"drivers keeping no decision, {name}"] = int((kept[fs] == 0).sum())
    for column, label in (("increase", "kept"), ("increase_all", "every decision")):
        out[f"r(owlness, increase), {label}"] = ev.owlness_increase_correlation(groups, column)[0]
    for g in ev.GROUPS:
        out[f"{g} increase, kept"] = summary.loc[g, "increase"]
        out[f"{g} increase, every decision"] = summary.loc[g, "increase_all"]
    for column, label in (("accuracy_all_head", "head"), ("accuracy_all_head_eye", "head + eye")):
        values = per[column].to_numpy(float)
        out[f"every decision per driver, {label}: sd"] = float(np.nanstd(values, ddof=1))
        out[f"every decision per driver, {label}: min"] = float(np.nanmin(values))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--faces", type=Path, default=DEFAULT_FACES, help="folder of frontal face photos")
    parser.add_argument("--drivers", type=int, default=16, help="drivers to render (default 16)")
    parser.add_argument("--seconds", type=float, default=60.0, help="length of each drive (default 60)")
    parser.add_argument("--seed", type=int, default=0, help="population seed (default 0)")
    parser.add_argument("--preset", default="quick", help="evaluation preset (default quick)")
    parser.add_argument("--jobs", type=int, default=2, help="folds at once (default 2)")
    parser.add_argument("--keep", type=Path, help="work in this folder and keep it")
    args = parser.parse_args()
    if not args.faces.is_dir():
        print(f"{args.faces}: not a folder of face photos (pass --faces)", file=sys.stderr)
        return 2

    root = args.keep or Path(tempfile.mkdtemp(prefix="identities-"))
    data = root / "data"
    env = dict(os.environ, GAZE_DATA_DIR=str(data), GAZE_PRESET=args.preset)
    env.pop("DAGSTER_HOME", None)
    if not (data / "drives").is_dir():
        start = time.perf_counter()
        synth = [sys.executable, "-m", "gaze_pipeline.cli", "synth", "--drivers", str(args.drivers),
                 "--seconds", str(args.seconds), "--seed", str(args.seed), "--faces", str(args.faces),
                 "--out", str(data / "drives"), "--quiet"]  # fmt: skip
        if subprocess.run(synth, env=env).returncode != 0:
            return 1  # synth said which photos cannot serve, and why
        print(f"rendered {args.drivers} drives of {args.seconds:g} s from {args.faces} in "
              f"{time.perf_counter() - start:.0f} s")  # fmt: skip
    start = time.perf_counter()
    demo_cmd = [sys.executable, "-m", "gaze_pipeline.cli", "demo", "--quiet", "--preset", args.preset]
    demo = subprocess.run(demo_cmd, env=env, capture_output=True, text=True)
    print(f"demo (vision, features, roster, paper evaluation): exit {demo.returncode} in "
          f"{time.perf_counter() - start:.0f} s")  # fmt: skip
    if demo.returncode != 0:
        print(demo.stdout[-3000:], demo.stderr[-3000:], sep="\n")
        return 1
    warehouse = data / "warehouse"
    roster = pd.read_parquet(warehouse / "driver_roster.parquet")
    eligible = sorted(roster.driver[roster.eligible].astype(str))
    print(f"{len(eligible)} of {len(roster)} drivers eligible")

    columns = {"paper": paper_table(warehouse)}
    os.environ["GAZE_DATA_DIR"] = str(data)
    for normalisation in NORMALISATIONS:
        if normalisation == "paper":
            continue
        start = time.perf_counter()
        evaluate(warehouse, eligible, {"preset": args.preset, "normalisation": normalisation}, args.jobs)
        print(
            f"{normalisation}: {len(eligible)} folds through Dagster in {time.perf_counter() - start:.0f} s"
        )
        columns[normalisation] = paper_table(warehouse)
    table = pd.DataFrame(columns)
    print(f"\n{args.preset} preset, {len(eligible)} drivers from {args.faces.name}, seed {args.seed}\n")
    print(table.to_markdown(floatfmt=".3f"))
    if not args.keep:
        shutil.rmtree(root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
