"""The warehouse's per-driver tables: ``<warehouse>/<table>/driver=<id>/data.parquet`` (hive
layout, so DuckDB and pandas read a ``driver`` column), written as sets and read back checked."""

from pathlib import Path

import pandas as pd
import pyarrow as pa

from gaze_pipeline.errors import TableSetError
from gaze_pipeline.warehouse.drives import DRIVER_ID, check_driver_id
from gaze_pipeline.warehouse.stamps import check_stamps, read_stamp
from gaze_pipeline.warehouse.table_sets import SET_TABLES, VISION_TABLES, reading, recover, write_set

__all__ = ["partition_file", "read_partition", "read_partitions", "write_features", "write_vision_set"]


def partition_file(warehouse: str | Path, table: str, driver: str) -> Path:
    """``<warehouse>/<table>/driver=<driver>/data.parquet``, after checking the driver id."""
    return Path(warehouse, table, f"driver={check_driver_id(driver)}", "data.parquet")


def write_vision_set(warehouse: str | Path, driver: str, tables: dict[str, pa.Table]) -> None:
    """Replace a driver's :data:`VISION_TABLES` in the warehouse as one set (:func:`write_set`); the
    driver's old ``features``, built from the tables replaced, go with them."""
    warehouse = Path(warehouse)
    write_set(
        {partition_file(warehouse, name, driver): tables[name] for name in VISION_TABLES},
        txn_dir=warehouse / ".txn",
        name=driver,
        remove=(partition_file(warehouse, "features", driver),),
    )


def write_features(warehouse: str | Path, driver: str, table: pa.Table, stamp: dict | None) -> Path:
    """Write a driver's ``features`` into its set, unless the vision tables they were built from
    (the set in ``stamp``) were replaced meanwhile: then TableSetError, and nothing is written."""
    warehouse = Path(warehouse)
    path, base = (
        partition_file(warehouse, "features", driver),
        partition_file(warehouse, "pruning_flags", driver),
    )

    def same_pass() -> None:
        current = read_stamp(base) if base.is_file() else None
        if stamp and current and current["set"] != stamp["set"]:
            raise TableSetError(
                f"driver {driver}: the vision tables were replaced (set {current['set']}) while this "
                f"run built features from set {stamp['set']} (another run of the partition?); "
                f"these features were not written: run process_driver for {driver} again"
            )

    write_set({path: table}, txn_dir=warehouse / ".txn", name=driver, check=same_pass)
    return path


def read_partition(warehouse: str | Path, table: str, driver: str, columns: list[str] | None = None):
    """One driver's table and its stamp, read under the set's lock (:func:`reading`).

    Raises FileNotFoundError (naming the file and what to materialize) when it is not there."""
    warehouse = Path(warehouse)
    path = partition_file(warehouse, table, driver)  # checks the id before it becomes a path
    with reading(warehouse / ".txn", driver):
        if not path.is_file():
            raise FileNotFoundError(
                f"{path}: not materialized yet; materialize {table} for driver {driver} first"
            )
        return pd.read_parquet(path, columns=columns), read_stamp(path)


def read_partitions(
    warehouse: str | Path,
    table: str,
    drivers: list[str] | None = None,
    *,
    consistent: bool = True,
    columns: list[str] | None = None,
) -> pd.DataFrame:
    """Every driver's ``<warehouse>/<table>/driver=<id>/data.parquet`` (or only ``drivers``'), in
    driver order, with the hive ``driver`` column; empty (columns ``driver``, ``region``) when none.
    ``columns``, if given, are the only ones read (besides ``driver``).

    With ``consistent`` (the default), a per-drive table of :data:`SET_TABLES` must carry the same
    stamp as that driver's ``pruning_flags``, so tables from different vision passes are never
    mixed; and ``features`` must exist for every driver that has ``pruning_flags``.

    Raises
    ------
    TableSetError
        On a partition folder whose name is not a valid driver id, mismatched stamps, or a driver
        whose vision tables have no features yet (naming the driver and what to rematerialize).
    """
    warehouse = Path(warehouse)
    recover(warehouse / ".txn")
    files = sorted(Path(warehouse, table).glob("driver=*/data.parquet"))
    for f in files:
        if not DRIVER_ID.match(f.parent.name.split("=", 1)[1]):
            raise TableSetError(
                f"{f.parent}: '{f.parent.name}' is not a driver partition (driver=<valid id>); remove it"
            )
    if drivers is not None:
        keep = {check_driver_id(d, "driver") for d in drivers}
        files = [f for f in files if f.parent.name.split("=", 1)[1] in keep]
    if consistent and table in SET_TABLES:
        have = {f.parent.name.split("=", 1)[1] for f in files}
        if table == "features":
            flags = sorted(warehouse.glob("pruning_flags/driver=*/data.parquet"))
            lacking = sorted(
                d
                for f in flags
                if (d := f.parent.name.split("=", 1)[1]) not in have and (drivers is None or d in drivers)
            )
            if lacking:
                raise TableSetError(
                    f"{warehouse / 'features'}: no features for driver(s) {', '.join(lacking)}, whose vision "
                    "tables are newer (a run stopped before its features step); run process_driver "
                    "for those partitions"
                )
    frames = []
    for f in files:
        driver = f.parent.name.split("=", 1)[1]
        with reading(warehouse / ".txn", driver):
            base = partition_file(warehouse, "pruning_flags", driver)
            if consistent and table in SET_TABLES and table != "pruning_flags" and base.is_file():
                check_stamps(
                    {table: read_stamp(f), "pruning_flags": read_stamp(base)},
                    f"driver {driver}",
                    f"run process_driver for partition {driver}",
                )
            read = [c for c in columns if c != "driver"] if columns is not None else None
            frames.append(pd.read_parquet(f, columns=read).assign(driver=driver))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["driver", "region"])
