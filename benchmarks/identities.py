"""Drivers the model never saw, from many faces (issue 26): the paper's table per normalisation.

Renders ``--drivers`` drives from the photos in ``--faces`` (one identity per photo, in turn), runs
the vision pass, features and the roster through Dagster (``gaze-pipeline demo --preset quick
--normalisation paper``, whose evaluation is the ``paper`` column when the preset is ``quick``;
with ``--vision-only`` when that column is not asked for), then materializes ``loso_folds`` for
every eligible driver and ``loso_results``, ``owlness`` and ``owl_lizard_groups`` through Dagster
for each normalisation asked for (``EvaluationSettings(preset=..., engine=..., normalisation=...)``),
and prints the paper's table for each side by side: kept accuracy and share, every-decision
accuracy, decision rates, r(owlness, increase) over kept and over every decision, the groups'
increases, the per-driver spread, and the forests grown and their hours.

    python benchmarks/identities.py                         # 16 drivers x 60 s, seed 0, quick
    python benchmarks/identities.py --seed 1 --faces ../shared/realdata/pexels_pupils_test
    # the paper's size: 2000-tree forests with the stopping rule, one fold at a time on 2 cores,
    # resumable (--keep: folds already grown with the same settings are not grown again, and a fold
    # stopped part-way goes on from its last repeat); with --record in the repository and --hours,
    # across sessions and machines (a run stopped part-way loses the repeat it was on; on another
    # machine, the repeats since the record's last look, every POLL_S seconds)
    python benchmarks/identities.py --drivers 29 --faces F --preset paper_stop --engine onedal_hist \
        --normalisations driver_median --jobs 1 --forest-jobs 2 --keep K --record R --hours 2
    # table_stop in two passes (every fold's first 5 repeats, then each fold on from them with every
    # other driver's spread known; the first pass recorded in R/first-pass)
    python benchmarks/identities.py --drivers 24 --seed 1 --faces F --preset table_stop --two-pass \
        --engine onedal_hist --normalisations driver_median --jobs 1 --forest-jobs 2 --keep K --record R
    # the same population through each front end (issue 45): render once, then the vision pass and
    # the evaluation per front end (--vision mesh works in K/data-mesh, on K/data's drives)
    python benchmarks/identities.py --keep K --normalisations driver_median --vision dlib
    python benchmarks/identities.py --keep K --normalisations driver_median --vision mesh

The table's first row is the share of all frames with a face (the front end's, over every drive).
"""

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

import numpy as np
import pandas as pd

from gaze_pipeline import evaluation as ev
from gaze_pipeline.features import EYE_FEATURES, HEAD_FEATURES, NORMALISATIONS
from gaze_pipeline.learning import PRESETS

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FACES = ROOT.parent / "shared" / "realdata" / "pexels_pupils_dev"
#: Seconds between looks at the repeats a running fold has saved.
POLL_S = 300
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


def fingerprint(warehouse: Path, drivers: list[str]) -> dict[str, list[float]]:
    """Per driver: frames with features, labelled frames, and the sums of the head and eye feature
    values and of their squares. A record of folds is resumed only on the population it was grown
    on; a population rendered again (another machine, another session) is that one when these agree
    to 1e-6 relative (another CPU may round the vision's floats differently)."""
    from gaze_pipeline.warehouse.partitions import read_partitions

    columns = list(HEAD_FEATURES + EYE_FEATURES)
    df = read_partitions(warehouse, "features", drivers, columns=[*columns, "region"])
    out = {}
    for driver, g in df.groupby("driver", sort=True):
        values = g[columns].to_numpy(float)
        out[str(driver)] = [len(g), int(g.region.notna().sum()), float(np.nansum(values)),
                            float(np.nansum(values**2))]  # fmt: skip
    return out


def same_population(a: dict[str, list[float]], b: dict[str, list[float]]) -> bool:
    return a.keys() == b.keys() and all(np.allclose(a[d], b[d], rtol=1e-6, atol=0) for d in a)


def load_record(folder: Path, settings: dict, population: dict) -> tuple[dict, pd.DataFrame, pd.DataFrame]:
    """The folds already grown with ``settings`` on ``population`` (their seconds, and their
    loso_folds rows), from ``folder/identities_folds_<normalisation>.{json,parquet}``, and the
    repeats grown so far of folds that did not end (``identities_repeats_<normalisation>.parquet``);
    none if the record is absent.

    Raises
    ------
    ValueError
        If the record was grown with other settings or on another population: hours of folds are
        never overwritten silently.
    """
    meta_path, rows_path, repeats_path = record_paths(folder, settings)
    none = pd.DataFrame(columns=["driver"])
    if not meta_path.is_file():
        return {"settings": settings, "population": population, "seconds": {}}, none, none
    meta = json.loads(meta_path.read_text())
    if meta["settings"] != settings:
        raise ValueError(
            f"{meta_path}: its folds were grown with {meta['settings']}, not {settings}; "
            "give another --record folder, or remove this one to start afresh"
        )
    if not same_population(meta["population"], population):
        raise ValueError(
            f"{meta_path}: its folds were grown on another population (drivers, frames or features "
            "differ); render the same population (--drivers, --seconds, --seed, --faces) or give "
            "another --record folder"
        )
    rows = pd.read_parquet(rows_path) if rows_path.is_file() else none
    repeats = pd.read_parquet(repeats_path) if repeats_path.is_file() else none
    # A crash between the two writes leaves rows of a fold the json does not list: not kept.
    grown = rows.driver.astype(str).isin(meta["seconds"])
    return (meta, rows[grown].reset_index(drop=True),
            repeats[~repeats.driver.astype(str).isin(meta["seconds"])].reset_index(drop=True))  # fmt: skip


def record_paths(folder: Path, settings: dict) -> tuple[Path, Path, Path]:
    name = settings["normalisation"]
    folds = f"identities_folds_{name}"
    return (
        folder / f"{folds}.json",
        folder / f"{folds}.parquet",
        folder / f"identities_repeats_{name}.parquet",
    )


def owlness_path(folder: Path) -> Path:
    """The population's owlness (the ``owlness`` asset), recorded once every fold is grown, so that
    the record alone gives the paper's table (``docs/results/tables.py``)."""
    return folder / "identities_owlness.parquet"


def save_record(folder: Path, meta: dict, rows: pd.DataFrame, repeats: pd.DataFrame) -> None:
    """Rows and the repeats of folds not ended first, then the json that lists the folds (and says
    what they were grown with), each through a temporary file and a rename."""
    from gaze_pipeline.warehouse.atomic import write_atomic, write_parquet_atomic

    meta_path, rows_path, repeats_path = record_paths(folder, meta["settings"])
    write_parquet_atomic(rows, rows_path)
    if repeats.empty:
        repeats_path.unlink(missing_ok=True)
    else:
        write_parquet_atomic(repeats, repeats_path)
    write_atomic(meta_path, lambda tmp: Path(tmp).write_text(json.dumps(meta, indent=1)))


def evaluate(
    warehouse: Path, drivers: list[str], settings: dict, jobs: int, record: Path, hours: float | None
) -> tuple[dict, pd.DataFrame]:
    """loso_folds of every driver through Dagster with ``settings``, then, once every fold is
    grown, the combining assets.

    Each fold grown is recorded in ``record`` (:func:`load_record`) with its wall seconds and its
    rows, so a run can be resumed, also on another machine after rendering the same population
    again: recorded folds are written back into the warehouse and not grown again. The repeats a
    fold saves as it goes are recorded every ``POLL_S`` seconds, with the seconds they took, and
    printed with their standard errors; a stopped fold goes on from them (the asset's saved
    repeats), and its seconds are the sum over runs up to each run's last recorded repeat. With
    ``hours``, no fold is started after that many hours of this run. Returns the record
    (``seconds`` of every fold grown, ``load_15min`` and ``cpu`` at its end) and the folds' rows.
    """
    import dagster as dg

    from assets.evaluation import (
        EvaluationSettings,
        loso_results,
        owl_lizard_groups,
        owlness_asset,
        repeats_key,
    )
    from assets.resources import Warehouse, warehouse_resources
    from gaze_pipeline.learning import standard_errors

    meta, rows, repeats = load_record(record, settings, fingerprint(warehouse, drivers))
    store = Warehouse(base_dir=str(warehouse))
    # Saved under this warehouse's key: the population is the recorded one (checked above), and a
    # render on another CPU may round a feature's last digit otherwise.
    preset = EvaluationSettings(**settings).resolve()
    key = repeats_key(store.read_partitions("features", drivers), drivers, preset)
    for driver, fold in rows.groupby("driver"):
        # Stamped as the asset writes them: table_stop's rule reads the folds grown under its key.
        store.write_table("loso_folds", fold.drop(columns="driver"), str(driver), stamp=key)
    before = dict(meta.setdefault("repeat_seconds", {}))  # of the runs before this one
    for driver, part in repeats.groupby("driver"):
        driver = str(driver)
        here = store.saved_repeats(driver, key)
        if here is None or len(here) < len(part):  # this warehouse may hold later repeats than the record
            store.save_repeats(driver, part, key)
        print(f"fold {driver} goes on from {max(len(part), 0 if here is None else len(here))} forests")
    todo = [d for d in drivers if d not in meta["seconds"]]
    if len(todo) < len(drivers):
        print(f"{len(drivers) - len(todo)} folds already grown with these settings ({record}); "
              f"growing {len(todo)}")  # fmt: skip
    start, failed, cpu = time.perf_counter(), [], cpu_model()
    with ProcessPoolExecutor(jobs) as pool:
        running = {}  # future: (driver, wall time it started)

        def in_hours() -> bool:
            return hours is None or time.perf_counter() - start < hours * 3600

        while todo or running:
            while todo and len(running) < jobs and in_hours():
                driver = todo.pop(0)
                running[pool.submit(_fold, (driver, str(warehouse), settings))] = (driver, time.time())
            if not running:
                break  # out of hours
            finished, _ = wait(running, timeout=POLL_S, return_when=FIRST_COMPLETED)
            for future in finished:
                driver, ok, seconds = future.result()
                del running[future]
                if not ok:
                    failed.append(driver)
                    continue
                fold = store.read_partitions("loso_folds", [driver])
                rows = pd.concat([rows, fold], ignore_index=True)
                meta["seconds"][driver] = seconds + before.get(driver, 0.0)
                meta["repeat_seconds"].pop(driver, None)
                # Whether the fold had the machine to itself: 2 with both cores on the forest alone.
                meta.setdefault("load_15min", {})[driver] = round(os.getloadavg()[2], 2)
                meta.setdefault("cpu", {})[driver] = cpu
                repeats = repeats[repeats.driver.astype(str) != driver]
                save_record(record, meta, rows, repeats)
                grown, took = len(meta["seconds"]), meta["seconds"][driver]
                print(f"  fold {driver}: {took:.0f} s ({grown} of {len(drivers)})", flush=True)
            for driver, started in running.values():
                part = store.saved_repeats(driver, key)
                mine = repeats.driver.astype(str) == driver
                if part is None or len(part) <= mine.sum():
                    continue
                # Up to the last saved repeat, on top of the runs before this one.
                took = store.repeats_path(driver).stat().st_mtime - started
                meta["repeat_seconds"][driver] = before.get(driver, 0.0) + took
                repeats = pd.concat([repeats[~mine], part], ignore_index=True)
                save_record(record, meta, rows, repeats)
                errors = ", ".join(f"{fs} {100 * se:.2f}" for fs, se in standard_errors(part).items())
                print(f"  fold {driver}: {len(part)} forests in {meta['repeat_seconds'][driver]:.0f} s, "
                      f"standard errors {errors} points", flush=True)  # fmt: skip
    if failed:
        raise RuntimeError(f"loso_folds failed for {failed}")
    if len(meta["seconds"]) == len(drivers):
        resources = warehouse_resources(store) | {"evaluation": EvaluationSettings(**settings)}
        assert dg.materialize(
            [loso_results, owlness_asset, owl_lizard_groups], resources=resources, run_config=QUIET
        ).success
        from gaze_pipeline.warehouse.atomic import write_parquet_atomic

        write_parquet_atomic(store.read_table("owlness"), owlness_path(record))
    return meta, rows


def cpu_model() -> str:
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        lines = []
    names = [line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")]
    return names[0] if names else platform.processor() or "unknown"


def fold_table(rows: pd.DataFrame, meta: dict) -> pd.DataFrame:
    """Per fold grown: per feature set the repeats, and the means over repeats of kept accuracy,
    kept share and every-decision accuracy; the fold's seconds, seconds per forest, and the
    machine's 15-minute load average when it ended (recorded from 2026-12-21's second fold run)."""
    statistics = {"repeats": ("repeat", "nunique"), "kept_accuracy": ("accuracy", "mean"),
                  "kept_share": ("kept_share", "mean"),
                  "every_decision": ("accuracy_all", "mean")}  # fmt: skip
    per = rows.groupby(["driver", "features"]).agg(**statistics).unstack("features")
    per = per.swaplevel(axis=1)[[(fs, name) for fs in ("head", "head_eye") for name in statistics]]
    per.columns = [f"{fs} {name}" for fs, name in per.columns]
    per = per.astype({f"{fs} repeats": "Int64" for fs in ("head", "head_eye")})
    per["seconds"] = pd.Series(meta["seconds"])
    per["s per forest"] = per.seconds / rows.groupby("driver").size()
    per["load, 15 min"] = pd.Series(meta.get("load_15min", {}), dtype=float)
    return per


def paper_table(
    results: pd.DataFrame,
    owl: pd.DataFrame,
    lizard_below: float | None = None,
    owl_above: float | None = None,
) -> dict[str, float]:
    """The paper's figures from ``loso_results`` (or a record's fold rows) and ``owlness``; the
    groups' thresholds as :func:`~gaze_pipeline.evaluation.owl_lizard_groups` (unset: terciles, as
    the ``owl_lizard_groups`` asset's default)."""
    t = ev.overall(results).set_index("features")
    per = ev.per_driver_accuracy(results)
    groups, summary = ev.owl_lizard_groups(owl, per, lizard_below, owl_above)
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


def face_found(warehouse: Path) -> float:
    """Share of all frames of every drive with a face (the vision pass's ``pruning_flags``)."""
    flags = pd.read_parquet(warehouse / "pruning_flags", columns=["face_found"])
    return float(flags.face_found.mean())


def warehouse_table(warehouse: Path) -> dict[str, float]:
    """:func:`paper_table` of a warehouse's ``loso_results`` and ``owlness``, with the thresholds its
    ``owl_lizard_groups`` used."""
    groups = pd.read_parquet(warehouse / "owl_lizard_groups.parquet")
    return paper_table(
        pd.read_parquet(warehouse / "loso_results.parquet"), pd.read_parquet(warehouse / "owlness.parquet"),
        float(groups.lizard_below.iloc[0]), float(groups.owl_above.iloc[0]),
    )  # fmt: skip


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
    parser.add_argument(
        "--vision", choices=("dlib", "mesh"), default="dlib",
        help="the front end of the vision pass (default dlib); mesh works in KEEP/data-mesh on the drives "
        "rendered in KEEP/data, so both front ends see the same population",
    )  # fmt: skip
    parser.add_argument("--jobs", type=int, default=2, help="folds at once (default 2)")
    parser.add_argument("--forest-jobs", type=int, default=1, help="cores per forest (default 1)")
    parser.add_argument("--keep", type=Path, help="work in this folder and keep it")
    parser.add_argument(
        "--record", type=Path,
        help="folder of the record of folds grown (default: the warehouse); a record kept elsewhere, e.g. "
        "in the repository, lets a run go on on another machine after rendering the same population",
    )  # fmt: skip
    parser.add_argument(
        "--hours", type=float,
        help="start no fold after this many hours of this run; the table waits for every fold, the "
        "folds grown so far are printed, and the same command goes on",
    )  # fmt: skip
    parser.add_argument(
        "--two-pass", action="store_true",
        help="table_stop's two passes: every fold's first min_repeats repeats (recorded in "
        "RECORD/first-pass), then each fold on from them with every other driver's spread known, instead "
        "of the first folds running on the half-point floor",
    )  # fmt: skip
    args = parser.parse_args()
    if not args.faces.is_dir():
        print(f"{args.faces}: not a folder of face photos (pass --faces)", file=sys.stderr)
        return 2
    if args.two_pass and PRESETS[args.preset].stop_spread is None:
        print(
            f"--two-pass: preset {args.preset} has no table_stop rule; use --preset table_stop",
            file=sys.stderr,
        )
        return 2
    normalisations = args.normalisations.split(",")
    if unknown := set(normalisations) - set(NORMALISATIONS):
        print(f"--normalisations: unknown {sorted(unknown)}; choose from {NORMALISATIONS}", file=sys.stderr)
        return 2

    root = args.keep or Path(tempfile.mkdtemp(prefix="identities-"))
    rendered = root / "data"
    data = rendered if args.vision == "dlib" else root / f"data-{args.vision}"
    env = dict(os.environ, GAZE_DATA_DIR=str(rendered))
    env.pop("DAGSTER_HOME", None)
    if not (rendered / "drives").is_dir():
        start = time.perf_counter()
        synth = [sys.executable, "-m", "gaze_pipeline.cli", "synth", "--drivers", str(args.drivers),
                 "--seconds", str(args.seconds), "--seed", str(args.seed), "--faces", str(args.faces),
                 "--out", str(rendered / "drives"), "--quiet"]  # fmt: skip
        if subprocess.run(synth, env=env).returncode != 0:
            return 1  # synth said which photos cannot serve, and why
        print(f"rendered {args.drivers} drives of {args.seconds:g} s from {args.faces} in "
              f"{time.perf_counter() - start:.0f} s")  # fmt: skip
    if data != rendered and not (data / "drives").exists():
        data.mkdir(parents=True, exist_ok=True)
        (data / "drives").symlink_to((rendered / "drives").resolve(), target_is_directory=True)
    env["GAZE_DATA_DIR"] = str(data)
    warehouse = data / "warehouse"
    # demo's own evaluation is the paper column of a quick run, on the run that called demo (a later
    # run's loso_results may be another normalisation's); any other run evaluates by itself.
    fresh = not (warehouse / "driver_roster.parquet").is_file()
    demo_column = fresh and "paper" in normalisations and args.preset == "quick" and args.engine is None
    if fresh:
        start = time.perf_counter()
        demo_cmd = [
            sys.executable,
            "-m",
            "gaze_pipeline.cli",
            "demo",
            "--quiet",
            "--preset",
            "quick",
            "--normalisation",
            "paper",
            "--vision",
            args.vision,
        ]
        demo_cmd += [] if demo_column else ["--vision-only"]  # fmt: skip
        demo = subprocess.run(demo_cmd, env=env, capture_output=True, text=True)
        did = "quick evaluation with paper" if demo_column else "no evaluation"
        print(f"demo (vision, features, roster, {did}): exit {demo.returncode} in "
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
        settings = {"preset": args.preset, "normalisation": normalisation, "n_jobs": args.forest_jobs}
        if args.engine:
            settings["engine"] = args.engine
        record = args.record or warehouse
        if normalisation == "paper" and demo_column:
            columns[normalisation] = {"face found": face_found(warehouse)} | warehouse_table(warehouse)
            continue
        record.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        first_seconds, hours_left = {}, args.hours
        try:
            if args.two_pass:
                first = settings | {"repeats": PRESETS[args.preset].min_repeats}
                (record / "first-pass").mkdir(exist_ok=True)
                meta, _ = evaluate(warehouse, eligible, first, args.jobs, record / "first-pass", hours_left)
                first_seconds = meta["seconds"]
                first_hours = sum(first_seconds.values()) / 3600
                print(f"{normalisation}, first pass ({first['repeats']} repeats a set): "
                      f"{len(meta['seconds'])} of {len(eligible)} folds, {first_hours:.2f} h")  # fmt: skip
                if len(meta["seconds"]) < len(eligible):
                    print("the first pass goes on: run the same command again")
                    continue
                if hours_left is not None:
                    hours_left -= (time.perf_counter() - start) / 3600
            meta, rows = evaluate(warehouse, eligible, settings, args.jobs, record, hours_left)
        except ValueError as err:
            print(err, file=sys.stderr)
            return 2
        if rows.empty:  # the first pass took the hours: no fold of the second grown yet
            print(f"{normalisation}: no fold of the second pass grown yet: run the same command again")
            continue
        seconds = meta["seconds"]
        # A second pass's fold goes on from its first pass: its seconds are both passes'.
        hours = (sum(seconds.values()) + sum(first_seconds.values())) / 3600
        meta = meta | {"seconds": {d: t + first_seconds.get(d, 0.0) for d, t in seconds.items()}}
        print(f"{normalisation}: {len(seconds)} of {len(eligible)} folds grown through Dagster, "
              f"{time.perf_counter() - start:.0f} s this run; they took {hours:.2f} h in all")  # fmt: skip
        print(f"\nfolds grown, {normalisation}\n\n{fold_table(rows, meta).to_markdown(floatfmt='.3f')}\n")
        if len(seconds) < len(eligible):
            print(f"{len(eligible) - len(seconds)} folds to grow: run the same command again "
                  f"(the record is in {record})")  # fmt: skip
            continue
        columns[normalisation] = {"face found": face_found(warehouse)} | warehouse_table(warehouse)
        columns[normalisation] |= {"fold hours": hours}
    if not columns:
        return 0  # no normalisation has every fold yet
    table = pd.DataFrame(columns)
    engine = f", engine {args.engine}" if args.engine else ""
    print(f"\n{args.preset} preset{engine}, {len(eligible)} drivers from {args.faces.name}, "
          f"seed {args.seed}, front end {args.vision}\n")  # fmt: skip
    print(table.to_markdown(floatfmt=".3f"))
    if not args.keep:
        shutil.rmtree(root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
