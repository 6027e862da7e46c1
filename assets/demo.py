"""Materialize the whole graph on the persistent instance: ``python -m assets.demo``.

Called by ``gaze-pipeline demo`` (which renders sample drives first when ``data/drives`` is empty);
every run lands in ``$DAGSTER_HOME``, so ``dagster dev`` shows them afterwards.
"""

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import dagster as dg

from gaze_pipeline import glances as gm
from gaze_pipeline.evaluation import overall
from gaze_pipeline.warehouse.drives import MIN_ELIGIBLE, eligible_drivers, roster_annotated, scan_drives

from .definitions import defs
from .resources import SCHEME, Warehouse, drives_dir
from .vision import drivers_partitions

#: Keep the console to warnings: the per-event log is in the UI.
QUIET = {"loggers": {"console": {"config": {"log_level": "WARNING"}}}}


def _materialize_driver(driver: str, job_name: str = "process_driver") -> tuple[str, bool, str]:
    job = defs.resolve_job_def(job_name)
    result = job.execute_in_process(
        run_config=QUIET, partition_key=driver, instance=dg.DagsterInstance.get(), raise_on_error=False
    )
    if result.success:
        return driver, True, ""
    failures = [e.step_failure_data for e in result.all_node_events if e.is_step_failure]
    cause = failures[0].error if failures else None
    while cause is not None and cause.cause is not None:
        cause = cause.cause  # the library's own error, which names the file and what to do
    return driver, False, cause.message.strip() if cause else "failed (see the run in the Dagster UI)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--jobs", type=int, default=2, help="drivers processed at once (default 2)")
    parser.add_argument(
        "--vision-only", action="store_true", help="stop after the per-driver vision assets and the roster"
    )
    args = parser.parse_args(argv)
    instance = dg.DagsterInstance.get()
    warehouse = Warehouse()  # the code location's, as its runs here see it (no base_dir in their config)
    valid, invalid = scan_drives(drives_dir(), SCHEME)
    for folder, reason in invalid:
        print(f"skipped {folder}: {reason}", file=sys.stderr)
    if not valid:
        print(f"no valid drive folders in {drives_dir()}", file=sys.stderr)
        return 1
    keys = [d.driver_id for d in valid]
    instance.add_dynamic_partitions(drivers_partitions.name, keys)
    start = time.perf_counter()
    failed = _per_driver(keys, "process_driver", args.jobs)
    print(
        f"per-driver assets: {len(keys) - len(failed)}/{len(keys)} drivers "
        f"in {time.perf_counter() - start:.0f} s"
    )
    if not _run("update_roster", instance):
        return 1
    roster = warehouse.read_table("driver_roster")
    eligible = eligible_drivers(roster)
    annotated = roster_annotated(roster)
    unannotated = sorted(annotated.index[~annotated.to_numpy()])
    print(
        f"driver_roster: {len(eligible)} of {len(roster)} drivers eligible (annotated, enough usable frames "
        f"per region)" + (f"; {len(unannotated)} unannotated, gaze from the model" if unannotated else "")
    )
    if args.vision_only:
        print(f"warehouse: {warehouse.root}")
        return 1 if failed else 0
    if len(eligible) < MIN_ELIGIBLE:
        print("fewer than 2 eligible drivers: skipping the evaluation (render more or longer drives)")
        return 1 if failed else 0
    start = time.perf_counter()
    failed += _per_driver([k for k in keys if k not in failed], "evaluate_driver", args.jobs)
    print(f"leave-one-driver-out folds and decisions: {time.perf_counter() - start:.0f} s")
    ok = _run("evaluate", instance)
    report = warehouse.folder("gaze_report") / "report.md"
    if ok:
        summary = overall(warehouse.read_table("loso_results")).set_index("features").accuracy
        print(f"accuracy, head pose: {summary['head']:.1%}; head + eye pose: {summary['head_eye']:.1%}")
        _print_outside(warehouse, sorted(set(roster.driver.astype(str)) - set(eligible)))
        print(f"report: {report}")
    print(f"warehouse: {warehouse.root}")
    return 0 if ok and not failed else 1


def _print_outside(warehouse: Warehouse, drivers: list[str]) -> None:
    """Eyes off road of the drives outside the evaluation (unannotated, or too few frames)."""
    metrics = warehouse.read_partitions("glance_metrics", drivers)
    if metrics.empty:
        return
    for _, row in gm.eyes_off_road_table(metrics, gm.DEFAULT_METHOD).iterrows():
        print(f"  driver {row.driver} (not evaluated): {gm.describe_eyes_off_road(row)}")


def _per_driver(keys: list[str], job: str, jobs: int) -> list[str]:
    failed = []
    with ProcessPoolExecutor(max(1, jobs)) as pool:
        futures = [pool.submit(_materialize_driver, k, job) for k in keys]
        for n, f in enumerate(as_completed(futures), start=1):
            driver, ok, message = f.result()
            print(
                f"  {job} [{n}/{len(keys)}] driver {driver}: {'ok' if ok else 'FAILED: ' + message}",
                flush=True,
            )
            if not ok:
                failed.append(driver)
    return failed


def _run(job: str, instance: dg.DagsterInstance) -> bool:
    result = defs.resolve_job_def(job).execute_in_process(
        run_config=QUIET, instance=instance, raise_on_error=False
    )
    if not result.success:
        failures = [e.step_failure_data.error for e in result.all_node_events if e.is_step_failure]
        print(f"{job}: FAILED: {failures[0].to_string() if failures else 'see the run in the Dagster UI'}")
    return result.success


if __name__ == "__main__":
    sys.exit(main())
