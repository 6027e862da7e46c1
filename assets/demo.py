"""Materialize the whole graph on the persistent instance: ``python -m assets.demo``.

Called by ``gaze-pipeline demo`` (which renders sample drives first when ``data/drives`` is empty);
every run lands in ``$DAGSTER_HOME``, so ``dagster dev`` shows them afterwards.
"""

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import dagster as dg

from gaze_pipeline.drives import scan_drives

from .definitions import defs
from .resources import drives_dir, warehouse_dir
from .vision import drivers_partitions

#: Keep the console to warnings: the per-event log is in the UI.
QUIET = {"loggers": {"console": {"config": {"log_level": "WARNING"}}}}


def _materialize_driver(driver: str) -> tuple[str, bool, str]:
    job = defs.resolve_job_def("process_driver")
    result = job.execute_in_process(
        run_config=QUIET, partition_key=driver, instance=dg.DagsterInstance.get(), raise_on_error=False
    )
    if result.success:
        return driver, True, ""
    failure = result.failure_data_for_node("vision_tables") or result.failure_data_for_node("features")
    cause = failure.error if failure else None
    while cause is not None and cause.cause is not None:
        cause = cause.cause  # the library's own error, which names the file and what to do
    return driver, False, cause.message.strip() if cause else "failed (see the run in the Dagster UI)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--jobs", type=int, default=2, help="drivers processed at once (default 2)")
    parser.add_argument("--preset", choices=("quick", "paper"), default="quick", help="evaluation preset")
    args = parser.parse_args(argv)
    instance = dg.DagsterInstance.get()
    valid, invalid = scan_drives(drives_dir())
    for folder, reason in invalid:
        print(f"skipped {folder}: {reason}", file=sys.stderr)
    if not valid:
        print(f"no valid drive folders in {drives_dir()}", file=sys.stderr)
        return 1
    keys = [d.driver_id for d in valid]
    instance.add_dynamic_partitions(drivers_partitions.name, keys)
    start = time.perf_counter()
    failed = []
    with ProcessPoolExecutor(max(1, args.jobs)) as pool:
        futures = [pool.submit(_materialize_driver, k) for k in keys]
        for n, f in enumerate(as_completed(futures), start=1):
            driver, ok, message = f.result()
            print(f"[{n}/{len(keys)}] driver {driver}: {'ok' if ok else 'FAILED: ' + message}", flush=True)
            if not ok:
                failed.append(driver)
    print(
        f"per-driver assets: {len(keys) - len(failed)}/{len(keys)} drivers "
        f"in {time.perf_counter() - start:.0f} s"
    )
    downstream = defs.resolve_job_def("update_roster")
    result = downstream.execute_in_process(run_config=QUIET, instance=instance, raise_on_error=False)
    print(f"driver_roster: {'ok' if result.success else 'FAILED'}")
    print(f"warehouse: {warehouse_dir()}")
    return 0 if result.success and not failed else 1


if __name__ == "__main__":
    sys.exit(main())
