"""Storage, with no detector and no model: drive folders (:mod:`.drives`), the tables' columns
(:mod:`.schema`), files written so a crash leaves no truncated one (:mod:`.atomic`), several files
replaced as one set (:mod:`.table_sets`), the stamps that tie a drive's tables to one vision pass
(:mod:`.stamps`), and the warehouse's per-driver partitions (:mod:`.partitions`)."""

from gaze_pipeline.warehouse.atomic import row_count, to_arrow, write_atomic, write_parquet_atomic
from gaze_pipeline.warehouse.drives import (
    DRIVER_ID,
    MIN_ELIGIBLE,
    VIDEO_SUFFIXES,
    Drive,
    check_driver_id,
    content_hash,
    data_dir,
    drive_folder,
    driver_roster,
    eligible_drivers,
    find_video,
    open_drive,
    roster_annotated,
    scan_drives,
    why_not_eligible,
)
from gaze_pipeline.warehouse.partitions import (
    partition_file,
    read_partition,
    read_partitions,
    write_features,
    write_vision_set,
)
from gaze_pipeline.warehouse.schema import arrow_schema, describe, table_problems
from gaze_pipeline.warehouse.stamps import STAMP_KEY, check_stamps, read_stamp, set_id
from gaze_pipeline.warehouse.table_sets import SET_TABLES, VISION_TABLES, reading, recover, write_set

__all__ = [
    "DRIVER_ID",
    "MIN_ELIGIBLE",
    "SET_TABLES",
    "STAMP_KEY",
    "VIDEO_SUFFIXES",
    "VISION_TABLES",
    "Drive",
    "arrow_schema",
    "check_driver_id",
    "check_stamps",
    "content_hash",
    "data_dir",
    "describe",
    "drive_folder",
    "driver_roster",
    "eligible_drivers",
    "find_video",
    "open_drive",
    "partition_file",
    "read_partition",
    "read_partitions",
    "read_stamp",
    "reading",
    "recover",
    "row_count",
    "scan_drives",
    "set_id",
    "table_problems",
    "to_arrow",
    "roster_annotated",
    "why_not_eligible",
    "write_atomic",
    "write_features",
    "write_parquet_atomic",
    "write_set",
    "write_vision_set",
]
