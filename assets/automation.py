"""Jobs, the sensor that turns new drive folders into partitions, and the schedules."""

import json

import dagster as dg

from gaze_pipeline.warehouse.drives import DRIVER_ID, DriveError, scan_drives
from gaze_pipeline.warehouse.table_sets import SET_TABLES

from .evaluation import (
    correlation_screen,
    gaze_decisions,
    gaze_model,
    gaze_report,
    loso_folds,
    loso_results,
    owl_lizard_groups,
    owlness_asset,
)
from .glances import annotation_ranking, coder_agreement, glance_summary, glance_tables, predicted_glances
from .resources import SCHEME, Warehouse, drives_dir
from .vision import driver_roster_asset, drivers_partitions, features, vision_tables

process_driver = dg.define_asset_job(
    "process_driver",
    selection=dg.AssetSelection.assets(vision_tables, features),
    description="Rematerialize one driver: the vision pass and its features.",
)
update_roster = dg.define_asset_job("update_roster", selection=dg.AssetSelection.assets(driver_roster_asset))
#: One held-out driver's evaluation, the same on every executor.
EVALUATE_DRIVER = (loso_folds, gaze_decisions, predicted_glances, glance_tables)
#: The evaluation over every driver, after the folds.
EVALUATE = (
    loso_results, owlness_asset, owl_lizard_groups, correlation_screen, glance_summary, coder_agreement,
    gaze_report, gaze_model, annotation_ranking,
)  # fmt: skip

evaluate_driver = dg.define_asset_job(
    "evaluate_driver",
    selection=dg.AssetSelection.assets(*EVALUATE_DRIVER),
    description="One held-out driver: its leave-one-driver-out fold, its decisions and their glances.",
)


def celery_jobs() -> list:
    """``evaluate_driver`` on Dagster's Celery executor, when the ``[celery]`` extra is installed:
    each step a task for the workers (docs/protocol.md, "Across machines"); else none."""
    try:
        from dagster_celery import celery_executor
    except ImportError:
        return []
    return [
        dg.define_asset_job(
            "evaluate_driver_celery",
            selection=dg.AssetSelection.assets(*EVALUATE_DRIVER),
            executor_def=celery_executor,
            description="evaluate_driver with each step a Celery task (run config: execution: config: "
            "broker, backend).",
        )
    ]


evaluate = dg.define_asset_job(
    "evaluate",
    selection=dg.AssetSelection.assets(*EVALUATE),
    description="Combine the folds: results, owlness, groups, correlation screen, glance summary, the "
    "coders' agreement, report and the model.",
)


def _run_key(driver: str, content_hash: str) -> str:
    return f"{driver}:{content_hash[:16]}"


def in_warehouse(warehouse: Warehouse, driver: str) -> str | None:
    """The content hash the warehouse's tables of ``driver`` were built from, when its four
    per-drive tables are there as one set; else ``None`` (it needs a run)."""
    stamps = []
    for table in SET_TABLES:
        try:
            stamps.append(warehouse.stamp(table, driver))
        except Exception:  # an unreadable file: the drive needs a run
            return None
    if any(s is None for s in stamps) or len({s["set"] for s in stamps}) != 1:
        return None
    return stamps[0].get("content_hash")


def _load_cursor(raw: str | None) -> dict:
    try:
        cursor = json.loads(raw) if raw else {}
    except ValueError:
        return {}
    return cursor if isinstance(cursor, dict) else {}


@dg.sensor(job=process_driver, minimum_interval_seconds=30, default_status=dg.DefaultSensorStatus.RUNNING)
def new_drives(context: dg.SensorEvaluationContext, warehouse: Warehouse) -> dg.SensorResult | dg.SkipReason:
    """Add a partition for each new valid drive folder and request its run; a drive whose video or
    glances changed is requested again (its content hash is in the run key). Invalid folders are
    reported by name with the reason and skipped; the others go on.

    The cursor keeps each drive's sizes, modification times and content hash: a drive whose files
    did not change is not hashed again. A drive the warehouse already holds for its current content
    (materialized by ``gaze-pipeline demo``, or by a run before the cursor existed) is not requested.
    """
    try:
        valid, invalid = scan_drives(drives_dir(), SCHEME)
    except DriveError as err:
        return dg.SkipReason(str(err))
    for folder, reason in invalid:
        context.log.warning(f"skipped drive folder {folder.name}: {reason}")
    cursor = _load_cursor(context.cursor)
    known = set(context.instance.get_dynamic_partitions(drivers_partitions.name))
    seen, requests, new = {}, [], []
    for drive in valid:
        before = cursor.get(drive.driver_id)
        try:
            stat = drive.fingerprint()
            if isinstance(before, dict) and before.get("stat") == stat:
                seen[drive.driver_id] = before
                if drive.driver_id not in known:
                    new.append(drive.driver_id)
                continue
            content = drive.content_hash()
        except DriveError as err:
            context.log.warning(f"skipped drive folder {drive.driver_id}: {err}")
            if isinstance(before, dict):
                seen[drive.driver_id] = before  # unreadable for now: keep what was known
            continue
        seen[drive.driver_id] = {"stat": stat, "hash": content}
        if drive.driver_id not in known:
            new.append(drive.driver_id)
        changed = not isinstance(before, dict) or before.get("hash") != content
        if changed and in_warehouse(warehouse, drive.driver_id) != content:
            requests.append(
                dg.RunRequest(partition_key=drive.driver_id, run_key=_run_key(drive.driver_id, content))
            )
    if not valid:
        why = "; ".join(f"{f.name}: {r}" for f, r in invalid) or f"no drive folders in {drives_dir()}"
        return dg.SkipReason(why)
    return dg.SensorResult(
        run_requests=requests,
        cursor=json.dumps(seen, sort_keys=True),
        dynamic_partitions_requests=[drivers_partitions.build_add_request(new)] if new else [],
    )


def _valid_keys(context) -> list[str]:
    keys = context.instance.get_dynamic_partitions(drivers_partitions.name)
    for key in keys:
        if not DRIVER_ID.match(key):
            context.log.warning(
                f"partition key {key!r} is not a valid driver id: not run; delete that partition"
            )
    return [k for k in keys if DRIVER_ID.match(k)]


@dg.schedule(job=process_driver, cron_schedule="0 2 * * 0", default_status=dg.DefaultScheduleStatus.STOPPED)
def rerun_all_drivers(context: dg.ScheduleEvaluationContext):
    """Weekly: one run per driver partition (e.g. after a change to the vision code)."""
    for key in _valid_keys(context):
        yield dg.RunRequest(partition_key=key, run_key=f"{key}:{context.scheduled_execution_time:%Y%m%d}")


nightly_roster = dg.ScheduleDefinition(
    job=update_roster, cron_schedule="0 3 * * *", default_status=dg.DefaultScheduleStatus.STOPPED
)


@dg.schedule(job=evaluate_driver, cron_schedule="30 3 * * *", default_status=dg.DefaultScheduleStatus.STOPPED)
def nightly_evaluation(context: dg.ScheduleEvaluationContext):
    """Nightly, after the roster: one fold run per driver; the combined evaluation assets follow at
    05:00 through their automation condition."""
    for key in _valid_keys(context):
        yield dg.RunRequest(
            partition_key=key, run_key=f"eval:{key}:{context.scheduled_execution_time:%Y%m%d}"
        )
