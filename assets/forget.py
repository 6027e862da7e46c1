"""Withdrawal of a participant from the Dagster instance and the warehouse: ``python -m assets.forget
DRIVER`` (``gaze-pipeline forget`` runs it) and the ``forget_driver`` job.

In this order, so that a failure half-way leaves nothing that names the driver as current:
the files (``gaze_pipeline.warehouse.forget``); the dynamic partition; the driver's runs with their
event logs and compute logs; the cross-driver tables rebuilt without it (roster, then the combined
evaluation; the model is not retrained, it shows as needing a run); the older runs whose events still
name the driver (the cross-driver runs the rebuild superseded); the instance's index rows that still
do (the latest materialization cached per asset, partition status caches, check executions, sensor
ticks); then ``VACUUM`` (SQLite) or ``VACUUM FULL`` (Postgres) so that the deleted rows' bytes go too.

Open-source Dagster's SQL storages do not implement ``wipe_asset_partitions``, so the rows are removed
through the storages' own tables; docs/privacy.md says what this cannot reach (backups, copies).
"""

import argparse
import json
import re
import shutil
import sqlite3
import sys
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import dagster as dg
from dagster._core.scheduler.instigation import SensorInstigatorData
from dagster._core.storage.dagster_run import IN_PROGRESS_RUN_STATUSES
from dagster._core.storage.event_log.schema import (
    AssetCheckExecutionsTable,
    AssetKeyTable,
    SqlEventLogStorageTable,
)
from dagster._core.storage.event_log.sql_event_log import SqlEventLogStorage
from dagster._core.storage.schedules.schema import JobTickTable

from gaze_pipeline.errors import GazePipelineError
from gaze_pipeline.privacy import models_trained_with
from gaze_pipeline.warehouse.drives import check_driver_id
from gaze_pipeline.warehouse.forget import DriverFiles, driver_files, remove_driver_files

from .resources import Warehouse, drives_dir
from .vision import drivers_partitions

#: Assets rebuilt over the remaining drivers: the roster first, then the combined evaluation without
#: the model (retraining is a run of its own: gaze_model shows as never materialized).
ROSTER = ["driver_roster"]
COMBINED = [
    "loso_results",
    "owlness",
    "owl_lizard_groups",
    "correlation_screen",
    "glance_summary",
    "coder_agreement",
    "gaze_report",
]
MODEL = "gaze_model"
QUIET = {"loggers": {"console": {"config": {"log_level": "WARNING"}}}}


class ForgetError(GazePipelineError):
    """Nothing was removed: the message says why and what to do."""


def _mentions(driver: str):
    # The id as a whole word: d002 must not match d0021 or video_d002x.
    return re.compile(rf"(?<![A-Za-z0-9_-]){re.escape(driver)}(?![A-Za-z0-9_-])").search


@dataclass
class Plan:
    driver: str
    files: DriverFiles
    partition: bool
    runs: list[dg.DagsterRun]
    notes: list[str] = field(default_factory=list)

    def lines(self, video: bool, keep_models: bool) -> list[str]:
        out = [f"  warehouse folder {p}" for p in self.files.partitions]
        out += [f"  table-set lock or journal {p}" for p in self.files.journals]
        verb = "mark (kept with --keep-models)" if keep_models else "delete"
        out += [f"  {verb} the model {p}, trained with the driver" for p in self.files.models]
        if self.files.drive is not None:
            out.append(
                f"  {'the drive folder' if video else 'move the drive folder aside'} {self.files.drive}"
            )
        if self.partition:
            out.append(f"  the dynamic partition {self.driver} of '{drivers_partitions.name}'")
        out += [f"  run {r.run_id} ({r.job_name}) and its event log" for r in self.runs]
        out.append("  the cross-driver tables, rebuilt without it: " + ", ".join(ROSTER + COMBINED))
        out.append("  older runs and instance rows whose events still name the driver; then VACUUM")
        return out


def plan(instance: dg.DagsterInstance, warehouse: Warehouse, driver: str, own_run: str | None = None) -> Plan:
    """What forgetting ``driver`` removes; ForgetError (nothing removed) for an unknown driver or a
    run in progress (other than ``own_run``, the forget_driver job's)."""
    check_driver_id(driver, "driver")
    files = driver_files(warehouse.root, drives_dir(), driver, models_trained_with(warehouse.root, driver))
    partition = instance.has_dynamic_partition(drivers_partitions.name, driver)
    runs = list(instance.get_runs(dg.RunsFilter(tags={"dagster/partition": driver})))
    if not (files or partition or runs):
        known = sorted(instance.get_dynamic_partitions(drivers_partitions.name))
        raise ForgetError(
            f"driver {driver}: nothing to forget (no partition, run, warehouse file or drive folder of that "
            f"id); check the id against the known drivers: {', '.join(known) or 'none'}"
        )
    active = instance.get_runs(dg.RunsFilter(statuses=IN_PROGRESS_RUN_STATUSES))
    blocking = [
        r for r in active if r.tags.get("dagster/partition") in (driver, None) and r.run_id != own_run
    ]
    if blocking:
        r = blocking[0]
        whose = "of that driver" if r.tags.get("dagster/partition") == driver else "that reads every driver"
        raise ForgetError(
            f"driver {driver}: run {r.run_id} ({r.job_name}) {whose} is {r.status.value}; wait until it ends "
            "or terminate it (Dagster UI: Runs), then forget again; nothing was removed"
        )
    return Plan(driver, files, partition, runs)


def _names(instance: dg.DagsterInstance, run: dg.DagsterRun, mentions) -> bool:
    """Whether the run's record or any of its events names the driver."""
    return bool(
        mentions(dg.serialize_value(run))
        or any(mentions(dg.serialize_value(e)) for e in instance.all_logs(run.run_id))
    )


def _delete_run(instance: dg.DagsterInstance, run_id: str) -> None:
    instance.delete_run(run_id)
    root = Path(instance.root_directory)
    # SQLite keeps a database per run (history/runs/<id>.db): emptied above, the file itself goes. The
    # local compute log manager keeps the run's stdout and stderr in storage/<id>/.
    (root / "history" / "runs" / f"{run_id}.db").unlink(missing_ok=True)
    shutil.rmtree(root / "storage" / run_id, ignore_errors=True)


def _rebuild(
    instance: dg.DagsterInstance, warehouse: Warehouse, runs_before: list[dg.DagsterRun], token: str
) -> list[str]:
    """The cross-driver tables again, with the run config their last runs had (the evaluation preset).
    A table that cannot be rebuilt (too few drivers left, say) still holds the driver's rows: it is
    removed and wiped from the event log, so it shows as needing a run."""
    from .definitions import defs

    done = []
    for job, assets in (("update_roster", ROSTER), ("evaluate", COMBINED)):
        last = next((r for r in runs_before if r.job_name == job), None)
        if last is None:
            continue
        config = {k: v for k, v in (last.run_config or {}).items() if k in ("resources", "ops")}
        result = defs.resolve_job_def(job).execute_in_process(
            run_config=QUIET | config,
            instance=instance,
            asset_selection=[dg.AssetKey(a) for a in assets],
            raise_on_error=False,
            tags={"gaze/forget": token},  # this forget's rebuild: not among the runs to delete
        )
        rebuilt = {e.asset_key.path[-1] for e in result.get_asset_materialization_events()}
        if rebuilt:
            done.append(f"rebuilt {', '.join(a for a in assets if a in rebuilt)} without the driver")
        if result.success:
            continue
        failures = [e.step_failure_data.error.message for e in result.all_node_events if e.is_step_failure]
        stale = [a for a in assets if a not in rebuilt]
        for asset in stale:
            warehouse.path(asset).unlink(missing_ok=True)
            if warehouse.folder(asset).is_dir():
                shutil.rmtree(warehouse.folder(asset))
        instance.wipe_assets([dg.AssetKey(a) for a in stale])
        if not rebuilt:
            _delete_run(instance, result.run_id)
        why = failures[0].strip().splitlines()[0] if failures else "failed"
        done.append(
            f"could not rebuild {', '.join(stale)} ({why}): removed and wiped from the event log; "
            "materialize them again when enough drivers are left"
        )
    return done


def _scrub_index(instance: dg.DagsterInstance, driver: str) -> list[str]:
    """Rows of the instance's index that still name the driver: the latest materialization each asset
    caches (set back to the latest one left), the partition status caches (Dagster rebuilds them),
    check executions, and sensor and schedule ticks."""
    mentions = _mentions(driver)
    storage = instance.event_log_storage
    if not isinstance(storage, SqlEventLogStorage):
        return [
            f"the event log storage {type(storage).__name__} is not SQL: its index rows were not scrubbed"
        ]
    done = []
    with storage.index_connection() as conn:
        conn.execute(AssetKeyTable.update().values(cached_status_data=None))
        rows = conn.execute(AssetKeyTable.select()).fetchall()
        for row in rows:
            if row.last_materialization and mentions(row.last_materialization):
                latest = conn.execute(
                    SqlEventLogStorageTable.select()
                    .where(SqlEventLogStorageTable.c.asset_key == row.asset_key)
                    .where(SqlEventLogStorageTable.c.dagster_event_type == "ASSET_MATERIALIZATION")
                    .order_by(SqlEventLogStorageTable.c.id.desc())
                    .limit(1)
                ).fetchone()
                record = None
                if latest is not None:
                    record = dg.serialize_value(
                        dg.EventLogRecord(
                            storage_id=latest.id, event_log_entry=dg.deserialize_value(latest.event)
                        )
                    )
                conn.execute(
                    AssetKeyTable.update()
                    .where(AssetKeyTable.c.id == row.id)
                    .values(last_materialization=record, last_run_id=latest.run_id if latest else None)
                )
                done.append(f"reset the latest materialization cached for {row.asset_key}")
        checks = conn.execute(
            AssetCheckExecutionsTable.select().where(AssetCheckExecutionsTable.c.partition == driver)
        ).fetchall()
        gone = [c.id for c in checks] + [
            c.id
            for c in conn.execute(AssetCheckExecutionsTable.select()).fetchall()
            if c.evaluation_event and mentions(c.evaluation_event)
        ]
        if gone:
            conn.execute(AssetCheckExecutionsTable.delete().where(AssetCheckExecutionsTable.c.id.in_(gone)))
            done.append(f"removed {len(set(gone))} asset check executions")
    schedules = instance.schedule_storage
    for state in schedules.all_instigator_state() if schedules is not None else []:
        data = state.instigator_data
        if isinstance(data, SensorInstigatorData) and mentions(dg.serialize_value(data)):
            # The new_drives sensor's cursor keeps each drive's sizes by id: the driver's entry goes,
            # the others stay (a cursor that is not such a dict is dropped: the sensor rebuilds it).
            try:
                cursor = {k: v for k, v in json.loads(data.cursor or "{}").items() if k != driver}
                cursor = json.dumps(cursor, sort_keys=True)
            except (ValueError, AttributeError):
                cursor = None
            last_key = None if mentions(data.last_run_key or "") else data.last_run_key
            schedules.update_instigator_state(
                state.with_data(data._replace(cursor=cursor, last_run_key=last_key))
            )
            done.append(f"removed the driver from the cursor of sensor {state.name}")
    if schedules is not None and hasattr(schedules, "connect"):
        with schedules.connect() as conn:
            ticks = [
                t.id for t in conn.execute(JobTickTable.select()).fetchall() if mentions(t.tick_body or "")
            ]
            if ticks:
                conn.execute(JobTickTable.delete().where(JobTickTable.c.id.in_(ticks)))
                done.append(f"removed {len(ticks)} sensor and schedule ticks that named the driver")
    return done


def _vacuum(instance: dg.DagsterInstance) -> list[str]:
    """The deleted rows' bytes: SQLite keeps them in free pages until VACUUM, Postgres in dead tuples
    until its vacuum (VACUUM FULL rewrites the tables)."""
    storages = [instance.run_storage, instance.event_log_storage, instance.schedule_storage]
    # One database may back all three storages (each with an engine of its own): vacuumed once.
    engines = {str(e.url): e for s in storages for e in [getattr(s, "_engine", None)] if e is not None}
    done = []
    for engine in engines.values():
        if engine.dialect.name == "postgresql":
            with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
                # ANALYZE too: the planner's statistics (pg_statistic) keep a column's most common
                # values, the driver's id among them; the old statistics rows go with a last pass.
                conn.exec_driver_sql("VACUUM FULL ANALYZE")
                conn.exec_driver_sql("VACUUM FULL pg_catalog.pg_statistic")
            done.append(f"VACUUM FULL on the Postgres database {engine.url.database}, statistics renewed")
    root = Path(instance.root_directory)
    files = sorted(root.rglob("*.db"))
    for path in files:
        with sqlite3.connect(path) as conn:
            conn.execute("VACUUM")
        conn.close()
    if files:
        done.append(f"VACUUM on the instance's {len(files)} SQLite files in {root}")
    return done


def forget(
    instance: dg.DagsterInstance,
    warehouse: Warehouse,
    driver: str,
    video: bool,
    keep_models: bool,
    own_run: str | None = None,
) -> list[str]:
    """Forget ``driver`` (checked by :func:`plan` first); returns what was done, a line each.
    ``own_run``: the forget_driver job's run, left alone. The rebuild's runs are this forget's own,
    tagged ``gaze/forget``; an earlier forget's rebuild that names this driver goes like any run."""
    p = plan(instance, warehouse, driver, own_run)
    runs_before = list(instance.get_runs())  # newest first
    done = remove_driver_files(p.files, video, keep_models, drives_dir() / ".withdrawn")
    if p.files.models and not keep_models:
        instance.wipe_assets([dg.AssetKey(MODEL)])
        done.append(f"wiped {MODEL} from the event log: it shows as needing a run")
    if p.partition:
        instance.delete_dynamic_partition(drivers_partitions.name, driver)
        done.append(f"deleted the partition {driver}")
    for run in p.runs:
        _delete_run(instance, run.run_id)
    if p.runs:
        done.append(f"deleted the driver's {len(p.runs)} runs with their event logs")
    token = uuid.uuid4().hex
    gone = {x.run_id for x in p.runs}
    done += _rebuild(instance, warehouse, [r for r in runs_before if r.run_id not in gone], token)
    mentions = _mentions(driver)
    older = [
        r
        for r in instance.get_runs()
        if r.tags.get("gaze/forget") != token and r.run_id != own_run and _names(instance, r, mentions)
    ]
    for run in older:
        _delete_run(instance, run.run_id)
    if older:
        done.append(
            f"deleted {len(older)} older runs whose events named the driver: "
            + ", ".join(f"{r.run_id[:8]} ({r.job_name})" for r in older)
        )
    done += _scrub_index(instance, driver)
    done += _vacuum(instance)
    return done


# -- the job -------------------------------------------------------------------------------------------


class ForgetConfig(dg.Config):
    driver: str
    video: bool = False
    keep_models: bool = False


@dg.op(description="Forget a participant who withdrew: see assets/forget.py and docs/privacy.md.")
def forget_driver_op(context: dg.OpExecutionContext, config: ForgetConfig, warehouse: Warehouse) -> None:
    lines = forget(
        context.instance, warehouse, config.driver, config.video, config.keep_models, own_run=context.run_id
    )
    for line in lines:
        context.log.info(line)


@dg.job(
    description="Withdrawal: remove a driver from the warehouse, the instance and (video: true) the drives "
    "folder, and rebuild the cross-driver tables without it. This run's own config names the driver: "
    "delete the run afterwards, or use `gaze-pipeline forget`, which leaves no run behind."
)
def forget_driver():
    forget_driver_op()


# -- python -m assets.forget (gaze-pipeline forget) ----------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="gaze-pipeline forget")
    parser.add_argument("driver")
    parser.add_argument("--video", action="store_true")
    parser.add_argument("--keep-models", action="store_true")
    parser.add_argument("--dry-run", action="store_true")
    parser.add_argument("--yes", action="store_true")
    args = parser.parse_args(argv)
    try:
        with dg.DagsterInstance.get() as instance:
            warehouse = Warehouse()
            p = plan(instance, warehouse, args.driver)
            print(f"forget driver {args.driver}: this removes")
            print("\n".join(p.lines(args.video, args.keep_models)))
            if args.dry_run:
                print("dry run: nothing removed")
                return 0
            if not args.yes:
                try:
                    answer = input(f"remove driver {args.driver} for good? type its id to confirm: ").strip()
                except EOFError:  # no one to ask (a script, a pipe): not a yes
                    print()
                    answer = ""
                if answer != args.driver:
                    print(f"not confirmed: nothing removed (type {args.driver} at the prompt, or pass --yes)")
                    return 1
            for line in forget(instance, warehouse, args.driver, args.video, args.keep_models):
                print(f"  {line}")
            print(
                f"driver {args.driver} forgotten; docs/privacy.md says what is out of reach (backups, copies)"
            )
            return 0
    except (GazePipelineError, ValueError) as err:
        print(f"gaze-pipeline forget: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
