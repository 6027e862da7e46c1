"""Per-driver assets: one pass over the video gives landmarks, pupils and pruning flags; then the
features with their glance regions; then the roster of drivers with enough data to train on."""

import os
from typing import Literal

import dagster as dg
import numpy as np
import pandas as pd
from pydantic import Field, field_validator

from gaze_pipeline.annotations import MIN_COVERAGE, coverage, coverage_problem
from gaze_pipeline.scheme import is_default, versioned
from gaze_pipeline.vision.extract import (
    DEFAULT_FRONT_END,
    FRONT_ENDS,
    build_features,
    extract_video,
    vision_path,
    vision_settings,
)
from gaze_pipeline.vision.previews import STORED, preview_tile
from gaze_pipeline.vision.pupil import DEFAULT_METHOD, METHODS
from gaze_pipeline.vision.video import probe_video
from gaze_pipeline.warehouse.atomic import to_arrow
from gaze_pipeline.warehouse.drives import drive_folder, driver_roster, open_drive
from gaze_pipeline.warehouse.schema import arrow_schema, describe, table_problems
from gaze_pipeline.warehouse.stamps import check_stamps, set_id
from gaze_pipeline.warehouse.table_sets import VISION_TABLES

from . import metadata
from .resources import SCHEME, Previews, Warehouse, drives_dir

drivers_partitions = dg.DynamicPartitionsDefinition(name="drivers")

PER_DRIVER_TABLES = VISION_TABLES

#: Each step's code_version. Bump a step's number when the same drive and settings would give
#: different tables (an algorithm, a default or a column changes), so the UI marks the partitions
#: it wrote stale; not for a refactor.
# vision_tables 2: dlib's threshold 0 and the tracker of issue 24 give other tables for the same drive.
# vision_tables 3: the tables record their front end (dlib or mesh), so every set id changes.
# driver_roster 2: the annotated column; usable_frames counts every usable frame, labelled or not.
# Under a coding scheme other than the paper's, each carries the scheme's digest (versioned): another
# scheme reads other labels from the same drive, so what the old one wrote shows stale.
CODE_VERSIONS = {
    step: versioned(version, SCHEME)
    for step, version in {"vision_tables": "3", "features": "1", "driver_roster": "2"}.items()
}


def _scheme_stamp() -> dict:
    """What a table's stamp records of the coding scheme: nothing under the paper's (the tables it
    always wrote, byte for byte; a stamp without a scheme is the paper's), else the scheme."""
    return {} if is_default(SCHEME) else {"scheme": SCHEME.as_dict()}


class VisionConfig(dg.Config):
    """Steps 1-3."""

    vision: Literal[FRONT_ENDS] = Field(
        default=os.environ.get("GAZE_VISION") or DEFAULT_FRONT_END,
        description="The front end: dlib (the paper's: HOG face detection, dlib's 68-point fit, the pupil "
        "method below) or mesh (MediaPipe's face mesh tracked from frame to frame, its iris centres as "
        "pupils; finds turned heads HOG loses). GAZE_VISION sets the default for the code location.",
    )
    pupil_method: Literal[METHODS] = Field(
        default=DEFAULT_METHOD,
        description="Pupil detector of the dlib front end (gaze_pipeline.vision.pupil.METHODS): vote (the "
        "default, chosen by cross-validation on real photos), cdf (the paper's, as written), or another; the "
        "mesh front end reads its iris model instead.",
    )
    face_found_warning_floor: float = Field(
        default=0.5, ge=0, le=1, description="Share of frames with a face below which the check warns."
    )


class FeaturesConfig(dg.Config):
    """Step 4."""

    region_of_label: dict[str, str] = Field(
        default=dict(SCHEME.region_of_label),
        description="The coding scheme's labels to its regions (by default the scheme's own mapping: the "
        "paper's 11 labels to its 6 regions, unless GAZE_SCHEME names another scheme); labels left out (by "
        "default the scheme's excluded ones, the paper's uncodable and other) are excluded.",
    )

    @field_validator("region_of_label")
    @classmethod
    def _known(cls, mapping: dict[str, str]) -> dict[str, str]:
        labels = sorted(set(mapping) - set(SCHEME.labels))
        regions = sorted({r for r in mapping.values() if r not in SCHEME.regions})
        problems = []
        if labels:
            problems.append(f"labels outside the vocabulary {list(SCHEME.labels)}: {labels}")
        if regions:
            problems.append(f"regions outside {list(SCHEME.regions)}: {regions}")
        if problems:
            raise ValueError("; ".join(problems))
        return mapping


class RosterConfig(dg.Config):
    min_frames_per_region: int = Field(
        default=120, ge=0, description="Usable frames a driver needs in every region (paper: 120)."
    )


def _schema_metadata(name: str) -> dg.TableSchema:
    return dg.TableSchema(
        columns=[
            dg.TableColumn(f.name, str(f.type), description=describe(name)[f.name])
            for f in arrow_schema(name)
        ]
    )


def _preview(df: pd.DataFrame, columns: list[str]) -> dg.MetadataValue:
    return metadata.table(df[columns].head(8))


def _check(asset: str, problems: list[str]) -> dg.AssetCheckResult:
    return dg.AssetCheckResult(
        asset_key=asset,
        check_name="valid_table",
        passed=not problems,
        metadata={"problems": dg.MetadataValue.md("\n".join(f"- {p}" for p in problems) or "none")},
    )


def _picture(warehouse: Warehouse, driver: str, frames: list, policy: str) -> dict:
    """The frames' landmarks, pupils and head axes under the previews policy (on a plain canvas by
    default): the full picture in the warehouse beside the driver's pupils, a thumbnail and the
    file's path in metadata; under ``none`` nothing is drawn or stored."""
    tiles = [preview_tile(image, result, policy) for _, image, result in frames]
    if policy == "none" or not tiles:
        # A picture an earlier run stored under another policy goes too.
        (warehouse.folder("pupils", driver) / "_preview.png").unlink(missing_ok=True)
        return {}
    picture = np.hstack(tiles)
    png = metadata.png_bytes(picture)
    path = warehouse.write_file("pupils", "_preview.png", lambda tmp: tmp.write_bytes(png), driver=driver)
    return {
        "picture": metadata.thumbnail(picture, f"landmarks and pupils ({policy})"),
        "picture_file": dg.MetadataValue.path(str(path)),
        "picture_frames": dg.MetadataValue.json([int(i) for i, _, _ in frames]),
    }


@dg.multi_asset(
    # The step writes its three tables itself, as one set through the Warehouse resource; the IO
    # manager only reads them back for the assets downstream.
    specs=[
        dg.AssetSpec(
            name,
            description=f"per-frame {name}; columns in gaze_pipeline.warehouse.schema",
            code_version=CODE_VERSIONS["vision_tables"],
            kinds={"opencv", "dlib", "litert", "parquet"},
            group_name="vision",
        ).with_io_manager_key("warehouse_io")
        for name in PER_DRIVER_TABLES
    ],
    partitions_def=drivers_partitions,
    check_specs=[dg.AssetCheckSpec("valid_table", asset=name) for name in PER_DRIVER_TABLES]
    + [
        dg.AssetCheckSpec("face_found_rate", asset="landmarks"),
        dg.AssetCheckSpec(
            "glance_coverage",
            asset="pruning_flags",
            description=f"the glance intervals cover at least {MIN_COVERAGE:.0%} of the video",
        ),
    ],
    description="Face detection, 68-point alignment and pupil detection over one driver's video, "
    "in one pass.",
)
def vision_tables(
    context: dg.AssetExecutionContext, config: VisionConfig, warehouse: Warehouse, previews: Previews
):
    drive = open_drive(drive_folder(drives_dir(), context.partition_key), SCHEME)  # checks the key first
    info = probe_video(drive.video)
    glances = drive.read_glances(info.frame_count / info.fps, SCHEME) if drive.annotated else None
    content = drive.content_hash()
    settings = vision_settings(config.vision, config.pupil_method)
    stamp = {"driver": drive.driver_id, "content_hash": content, "set": set_id(content, settings)}
    stamp |= {"vision": settings, "annotated": drive.annotated} | _scheme_stamp()
    keep: list[tuple[int, np.ndarray, object]] = []
    step = max(1, info.frame_count // 4)

    def keep_some(i, image, result):
        # Three frames with a face, spread over the drive, for the picture in the UI.
        if len(keep) < 3 and result.face is not None and i >= step * (len(keep) + 1):
            keep.append((i, image, result))

    tables = extract_video(
        drive.video,
        glances,
        vision=vision_path(config.vision, config.pupil_method),
        progress=False,
        on_frame=keep_some,
    )
    flags = tables.pruning_flags
    face_rate, pupil_rate = float(flags.face_found.mean()), float(flags.usable.mean())
    common = {
        "face_found_rate": face_rate,
        "pupil_found_rate": pupil_rate,
        "frames_per_second": float(tables.frames_per_second),
        "front_end": settings["front_end"],
        "pupil_method": settings["pupil_method"],
        "annotated": drive.annotated,
        "content_hash": content,
        "set": stamp["set"],
        "previews": STORED[previews.policy],
    }
    shown = {
        "landmarks": ["frame", "timestamp_s", "face_found", "face_score", "x30", "y30"],
        "pupils": ["frame", "right_x", "right_y", "right_found", "right_reason", "left_found"],
        "pruning_flags": ["frame", "face_found", "eye_closed", "alignment_failure", "usable", "label"],
    }
    metas = {}
    for name in PER_DRIVER_TABLES:
        df = getattr(tables, name)
        metas[name] = common | {
            "dagster/row_count": len(df),
            "dagster/column_schema": _schema_metadata(name),
            "preview": _preview(df, shown[name]),
            "path": dg.MetadataValue.path(str(warehouse.path(name, drive.driver_id))),
        }
    metas["pupils"] |= _picture(warehouse, drive.driver_id, keep, previews.policy)
    # Metadata first, so nothing can fail between the write and the results. All old or all new for
    # every reader: the three tables are committed together.
    warehouse.write_vision_set(
        drive.driver_id,
        {name: to_arrow(getattr(tables, name), None, stamp | {"table": name}) for name in PER_DRIVER_TABLES},
    )
    for name in PER_DRIVER_TABLES:
        df = getattr(tables, name)
        yield dg.MaterializeResult(asset_key=name, metadata=metas[name])
        yield _check(name, table_problems(name, df, SCHEME))
    floor = config.face_found_warning_floor
    yield dg.AssetCheckResult(
        asset_key="landmarks",
        check_name="face_found_rate",
        passed=face_rate >= floor,
        severity=dg.AssetCheckSeverity.WARN,
        description=f"driver {context.partition_key}: face found in {face_rate:.1%} of frames "
        f"(floor {floor:.0%})",
    )
    yield _coverage_check(context.partition_key, drive.glances, glances, flags, len(flags) / info.fps)


def _coverage_check(driver, path, glances, flags: pd.DataFrame, duration: float) -> dg.AssetCheckResult:
    if glances is None:
        # Nothing to check on an unannotated drive: passed, saying it was skipped and why.
        return dg.AssetCheckResult(
            asset_key="pruning_flags",
            check_name="glance_coverage",
            passed=True,
            description=f"driver {driver}: skipped, the drive is unannotated (no glances.csv); its "
            "gaze comes from the model trained on the annotated drives",
            metadata={"skipped": "unannotated", "labelled_frames": 0},
        )
    problem = coverage_problem(glances, duration, path)
    share = coverage(glances, duration)
    return dg.AssetCheckResult(
        asset_key="pruning_flags",
        check_name="glance_coverage",
        passed=problem is None,
        description=problem or f"driver {driver}: glances cover {share:.1%} of the video",
        metadata={"coverage": share, "labelled_frames": int(flags.label.notna().sum())},
    )


@dg.asset(
    io_manager_key="warehouse_io",
    partitions_def=drivers_partitions,
    group_name="vision",
    code_version=CODE_VERSIONS["features"],
    kinds={"python", "parquet"},
    check_specs=[dg.AssetCheckSpec("valid_table", asset="features")],
    description="Normalised head and eye features of the frames that passed face and pupil detection, "
    "with their glance label and the paper's region.",
)
def features(
    context: dg.AssetExecutionContext,
    config: FeaturesConfig,
    landmarks: pd.DataFrame,
    pupils: pd.DataFrame,
    pruning_flags: pd.DataFrame,
):
    driver = context.partition_key
    stamp = check_stamps(
        {n: t.attrs.get("gaze_stamp") for n, t in zip(PER_DRIVER_TABLES, (landmarks, pupils, pruning_flags))},
        f"driver {driver}",
        f"run process_driver for partition {driver} (the vision pass and its features)",
    )
    df = build_features(landmarks, pupils, pruning_flags, config.region_of_label)
    df.attrs["gaze_stamp"] = stamp | {"table": "features", "region_of_label": config.region_of_label}
    per_region = df.region.value_counts().reindex(list(SCHEME.regions), fill_value=0)
    yield dg.Output(
        df,
        metadata={
            "dagster/row_count": len(df),
            "dagster/column_schema": _schema_metadata("features"),
            "usable_share": float(len(df) / max(len(pruning_flags), 1)),
            "frames_per_region": metadata.table(
                per_region.rename_axis("region").to_frame("frames"), index=True
            ),
            "preview": _preview(df, ["frame", "x30", "y30", "right_pupil_x", "right_pupil_y", "region"]),
        },
    )
    yield _check("features", table_problems("features", df, SCHEME))


@dg.asset(
    name="driver_roster",
    io_manager_key="warehouse_io",
    deps=[features],
    group_name="vision",
    code_version=CODE_VERSIONS["driver_roster"],
    kinds={"pandas", "parquet"},
    automation_condition=dg.AutomationCondition.eager(),
    description="Per driver: usable frames per region and eligibility for training (paper: >= 120 in each).",
)
def driver_roster_asset(config: RosterConfig, warehouse: Warehouse) -> dg.Output:
    # Reads the two columns it needs from the warehouse: loading every partition through the IO
    # manager would hold them all in memory at once (and returns a bare frame when there is only one).
    features = warehouse.read_partitions("features", columns=["driver", "region", "label"])
    drivers = sorted(features.driver.astype(str).unique())
    # Whether each drive had a glances.csv, as its vision pass recorded (None in older tables).
    annotated = {d: (warehouse.stamp("features", d) or {}).get("annotated") for d in drivers}
    df = driver_roster(features, config.min_frames_per_region, annotated, SCHEME.regions)
    return dg.Output(
        df,
        metadata={
            "dagster/row_count": len(df),
            "eligible_drivers": int(df.eligible.sum()),
            "unannotated_drivers": int((~df.annotated).sum()),
            "roster": metadata.table(df),
        },
    )
