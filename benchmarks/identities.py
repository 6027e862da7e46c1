"""Drivers the model never saw, from many faces (issue 26): the paper's table per normalisation.

Renders ``--drivers`` drives from the photos in ``--faces`` (one identity per photo, in turn), runs
the vision pass, features and the roster through Dagster (``gaze-pipeline demo --preset quick
--normalisation paper``, whose evaluation is the ``paper`` column when the preset is ``quick``),
then materializes ``loso_folds`` for every eligible driver and ``loso_results``, ``owlness`` and
``owl_lizard_groups`` through Dagster for each normalisation asked for
(``EvaluationSettings(preset=..., engine=..., normalisation=...)``), and prints the paper's table
for each side by side: kept accuracy and share, every-decision accuracy, decision rates, r(owlness,
increase) over kept and over every decision, the groups' increases, the per-driver spread, and the
forests grown and their hours.

    python benchmarks/identities.py                         # 16 drivers x 60 s, seed 0, quick
    python benchmarks/identities.py --seed 1 --faces ../shared/realdata/pexels_pupils_test
    # the paper's size: 2000-tree forests with the stopping rule, one fold at a time on 2 cores,
    # resumable (--keep: folds already grown with the same settings are not grown again)
    python benchmarks/identities.py --drivers 29 --faces F --preset paper_stop --engine onedal_hist \
        --normalisations driver_median --jobs 1 --forest-jobs 2 --keep K
"""

import argparse
import json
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


def _fold(spec: tuple[str, str, dict]) -> tuple[str, bool, float]:
    import dagster as dg

    from assets.evaluation import EvaluationSettings, loso_folds
    from assets.resources import Warehouse, warehouse_resources

    driver, base_dir, settings = spec
    start = time.perf_counter()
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
    return driver, result.success, time.perf_counter() - start


def evaluate(warehouse: Path, drivers: list[str], settings: dict, jobs: int) -> dict[str, float]:
    """loso_folds of every driver, then the combining assets, through Dagster with ``settings``.

    Each fold grown is recorded with its wall seconds in ``warehouse/identities_folds.json``; a
    rerun with the same settings grows only the folds missing there (a long run can be resumed),
    and other settings start afresh. Returns the seconds of every fold.
    """
    import dagster as dg

    from assets.evaluation import EvaluationSettings, loso_results, owl_lizard_groups, owlness_asset
    from assets.resources import Warehouse, warehouse_resources

    record = warehouse / "identities_folds.json"
    done = json.loads(record.read_text()) if record.is_file() else {}
    if done.get("settings") != settings or set(done.get("seconds", {})) - set(drivers):
        done = {"settings": settings, "seconds": {}}
    todo = [d for d in drivers if d not in done["seconds"]]
    if len(todo) < len(drivers):
        print(f"{len(drivers) - len(todo)} folds already grown with these settings; growing {len(todo)}")
    failed = []
    with ProcessPoolExecutor(jobs) as pool:
        for driver, ok, seconds in pool.map(_fold, [(d, str(warehouse), settings) for d in todo]):
            if not ok:
                failed.append(driver)
                continue
            done["seconds"][driver] = seconds
            record.write_text(json.dumps(done, indent=1))
            print(f"  fold {driver}: {seconds:.0f} s ({len(done['seconds'])} of {len(drivers)})", flush=True)
    if failed:
        raise RuntimeError(f"loso_folds failed for {failed}")
    resources = warehouse_resources(Warehouse(base_dir=str(warehouse))) | {
        "evaluation": EvaluationSettings(**settings)
    }
    assert dg.materialize(
        [loso_results, owlness_asset, owl_lizard_groups], resources=resources, run_config=QUIET
    ).success
    return done["seconds"]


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
    for fs, name in (("head", "head"), ("head_eye", "head + eye")):
        repeats = results[results.features == fs].groupby("driver").repeat.nunique()
        out[f"repeats per fold, {name}: median"] = float(repeats.median())
        out[f"repeats per fold, {name}: max"] = int(repeats.max())
    out["forests grown"] = len(results)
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
    parser.add_argument("--engine", help="forest engine, if not the preset's (e.g. onedal_hist)")
    parser.add_argument(
        "--normalisations", default=",".join(NORMALISATIONS),
        help=f"comma-separated normalisations to evaluate (default {','.join(NORMALISATIONS)})",
    )  # fmt: skip
    parser.add_argument("--jobs", type=int, default=2, help="folds at once (default 2)")
    parser.add_argument("--forest-jobs", type=int, default=1, help="cores per forest (default 1)")
    parser.add_argument("--keep", type=Path, help="work in this folder and keep it")
    args = parser.parse_args()
    if not args.faces.is_dir():
        print(f"{args.faces}: not a folder of face photos (pass --faces)", file=sys.stderr)
        return 2
    normalisations = args.normalisations.split(",")
    if unknown := set(normalisations) - set(NORMALISATIONS):
        print(f"--normalisations: unknown {sorted(unknown)}; choose from {NORMALISATIONS}", file=sys.stderr)
        return 2

    root = args.keep or Path(tempfile.mkdtemp(prefix="identities-"))
    data = root / "data"
    env = dict(os.environ, GAZE_DATA_DIR=str(data))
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
    warehouse = data / "warehouse"
    if not (warehouse / "driver_roster.parquet").is_file():
        start = time.perf_counter()
        demo_cmd = [sys.executable, "-m", "gaze_pipeline.cli", "demo", "--quiet", "--preset", "quick",
                    "--normalisation", "paper"]  # fmt: skip
        demo = subprocess.run(demo_cmd, env=env, capture_output=True, text=True)
        print(f"demo (vision, features, roster, quick evaluation with paper): exit {demo.returncode} in "
              f"{time.perf_counter() - start:.0f} s")  # fmt: skip
        if demo.returncode != 0:
            print(demo.stdout[-3000:], demo.stderr[-3000:], sep="\n")
            return 1
    roster = pd.read_parquet(warehouse / "driver_roster.parquet")
    eligible = sorted(roster.driver[roster.eligible].astype(str))
    print(f"{len(eligible)} of {len(roster)} drivers eligible")

    columns = {}
    os.environ["GAZE_DATA_DIR"] = str(data)
    for normalisation in normalisations:
        if normalisation == "paper" and args.preset == "quick" and args.engine is None and \
                not (warehouse / "identities_folds.json").is_file():  # fmt: skip
            columns[normalisation] = paper_table(warehouse)  # demo's own evaluation
            continue
        settings = {"preset": args.preset, "normalisation": normalisation, "n_jobs": args.forest_jobs}
        if args.engine:
            settings["engine"] = args.engine
        start = time.perf_counter()
        seconds = evaluate(warehouse, eligible, settings, args.jobs)
        hours = sum(seconds.values()) / 3600
        print(f"{normalisation}: {len(eligible)} folds through Dagster, {time.perf_counter() - start:.0f} s "
              f"this run; the folds took {hours:.2f} h in all")  # fmt: skip
        columns[normalisation] = paper_table(warehouse) | {"fold hours": hours}
    table = pd.DataFrame(columns)
    engine = f", engine {args.engine}" if args.engine else ""
    print(f"\n{args.preset} preset{engine}, {len(eligible)} drivers from {args.faces.name}, "
          f"seed {args.seed}\n")  # fmt: skip
    print(table.to_markdown(floatfmt=".3f"))
    if not args.keep:
        shutil.rmtree(root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
