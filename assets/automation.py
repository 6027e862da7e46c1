"""Jobs, the sensor that turns new drive folders into partitions, and the schedules."""

import dagster as dg

from gaze_pipeline.drives import scan_drives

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
from .resources import drives_dir
from .vision import driver_roster_asset, drivers_partitions, features, vision_tables

process_driver = dg.define_asset_job(
    "process_driver",
    selection=dg.AssetSelection.assets(vision_tables, features),
    description="Rematerialize one driver: the vision pass and its features.",
)
update_roster = dg.define_asset_job("update_roster", selection=dg.AssetSelection.assets(driver_roster_asset))
evaluate_driver = dg.define_asset_job(
    "evaluate_driver",
    selection=dg.AssetSelection.assets(loso_folds, gaze_decisions),
    description="One held-out driver: its leave-one-driver-out fold and its decisions.",
)
evaluate = dg.define_asset_job(
    "evaluate",
    selection=dg.AssetSelection.assets(
        loso_results, owlness_asset, owl_lizard_groups, correlation_screen, gaze_report, gaze_model
    ),
    description="Combine the folds: results, owlness, groups, correlation screen, report and the model.",
)


@dg.sensor(job=process_driver, minimum_interval_seconds=30, default_status=dg.DefaultSensorStatus.RUNNING)
def new_drives(context: dg.SensorEvaluationContext) -> dg.SensorResult | dg.SkipReason:
    """Add a partition for each new valid drive folder and request its run; a drive whose video or
    glances changed is requested again (its content hash is in the run key). Invalid folders are
    reported and skipped."""
    valid, invalid = scan_drives(drives_dir())
    for folder, reason in invalid:
        context.log.warning(f"skipped drive folder {folder.name}: {reason}")
    known = set(context.instance.get_dynamic_partitions(drivers_partitions.name))
    new = [d.driver_id for d in valid if d.driver_id not in known]
    requests = [
        dg.RunRequest(partition_key=d.driver_id, run_key=f"{d.driver_id}:{d.content_hash()[:16]}")
        for d in valid
    ]
    if not valid:
        why = "; ".join(f"{f.name}: {r}" for f, r in invalid) or f"no drive folders in {drives_dir()}"
        return dg.SkipReason(why)
    return dg.SensorResult(
        run_requests=requests,
        dynamic_partitions_requests=[drivers_partitions.build_add_request(new)] if new else [],
    )


@dg.schedule(job=process_driver, cron_schedule="0 2 * * 0", default_status=dg.DefaultScheduleStatus.STOPPED)
def rerun_all_drivers(context: dg.ScheduleEvaluationContext):
    """Weekly: one run per driver partition (e.g. after a change to the vision code)."""
    for key in context.instance.get_dynamic_partitions(drivers_partitions.name):
        yield dg.RunRequest(partition_key=key, run_key=f"{key}:{context.scheduled_execution_time:%Y%m%d}")


nightly_roster = dg.ScheduleDefinition(
    job=update_roster, cron_schedule="0 3 * * *", default_status=dg.DefaultScheduleStatus.STOPPED
)


@dg.schedule(job=evaluate_driver, cron_schedule="30 3 * * *", default_status=dg.DefaultScheduleStatus.STOPPED)
def nightly_evaluation(context: dg.ScheduleEvaluationContext):
    """Nightly, after the roster: one fold run per driver; the combined evaluation assets follow at
    05:00 through their automation condition."""
    for key in context.instance.get_dynamic_partitions(drivers_partitions.name):
        yield dg.RunRequest(
            partition_key=key, run_key=f"eval:{key}:{context.scheduled_execution_time:%Y%m%d}"
        )
