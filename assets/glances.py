"""Beyond the paper: per-frame decisions become glances, scored against the annotated glances, with
the metrics distraction studies report (``gaze_pipeline.glances``)."""

import io as _io
from pathlib import Path

import cv2
import dagster as dg
import numpy as np
import pandas as pd
from pydantic import Field

from gaze_pipeline import glances as gm
from gaze_pipeline.agreement import AGREEMENT_COLUMNS, coders_and_model
from gaze_pipeline.annotation_files import glances_of_table, write_for_correction
from gaze_pipeline.annotations import Glances
from gaze_pipeline.errors import DriveError
from gaze_pipeline.learning import frame_rate
from gaze_pipeline.ranking import rank_for_annotation
from gaze_pipeline.report.figures import glance_timeline_figure
from gaze_pipeline.scheme import CodingScheme, versioned
from gaze_pipeline.warehouse.drives import (
    check_driver_id,
    drive_folder,
    find_video,
    open_drive,
    roster_annotated,
)

from . import metadata
from .evaluation import (
    NIGHTLY,
    TIMELINE_SOURCES,
    EvaluationSettings,
    _eligible,
    _scheme,
    _video,
    gaze_decisions,
)
from .resources import SCHEME, Warehouse, drives_dir
from .vision import driver_roster_asset, drivers_partitions

#: Bump an asset's number when the same inputs would give different outputs (see evaluation.py).
# glance_tables 3: NaN, not 0, for what an unannotated drive cannot be compared with.
# predicted_glances 3: writes the glances for correction (_glances.eaf, _glances.boris) beside them.
# glance_tables 4, glance_summary 3: the per-frame kappa against the annotation (the model as a coder).
# predicted_glances 4: the annotation read with the features' label -> region mapping (FeaturesConfig).
# glance_tables 5, glance_summary 4: that kappa over the frames the annotation gives a region only.
# Under a coding scheme other than the paper's, each carries the scheme's digest (see vision.py).
CODE_VERSIONS = {
    name: versioned(version, SCHEME)
    for name, version in {
        "predicted_glances": "4",
        "glance_tables": "5",
        "glance_summary": "4",
        "annotation_ranking": "1",
        "coder_agreement": "1",
    }.items()
}


class GlanceConfig(dg.Config):
    """The temporal model that fills the frames without a confident decision, and how glances are
    scored."""

    emission_weight: float = Field(
        default=1.0, gt=0, le=1, description="Power of the forest's probabilities in the glance HMM "
        "(both decodings); below 1 trusts the chain of glances more (1 chosen by leave-one-driver-out)."
    )  # fmt: skip
    max_gap_s: float = Field(
        default=0.5, ge=0, description="Two glances with at most this much time without a region between "
        "them count as a transition."
    )  # fmt: skip


def _timeline_png(tables: dict[str, dict[str, pd.DataFrame]]) -> bytes:
    import matplotlib.pyplot as plt

    fig = glance_timeline_figure(tables, scheme=SCHEME)
    buffer = _io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    return buffer.getvalue()


def _correction_files(
    warehouse: Warehouse, driver: str, glances: pd.DataFrame, frames: int, fps: float, scheme: CodingScheme
) -> dict[str, Path]:
    """The drive's default and kept glances as ``_glances.eaf`` and ``_glances.boris`` beside its
    partition, linked to its video, for a coder to correct (:func:`write_for_correction`)."""
    try:
        video = find_video(drive_folder(drives_dir(), driver))
    except FileNotFoundError:
        video = None  # the drive folder is gone: the files link no video
    codings = {m: glances_of_table(glances[glances.source == m], scheme) for m in (gm.DEFAULT_METHOD, "kept")}
    folder = warehouse.folder("predicted_glances", driver)
    return write_for_correction(
        folder / "_glances.eaf", folder / "_glances.boris", codings, video, fps, frames / fps, SCHEME.labels
    )


@dg.asset(
    io_manager_key="warehouse_io",
    partitions_def=drivers_partitions,
    deps=[gaze_decisions, dg.AssetKey("pruning_flags"), driver_roster_asset],
    group_name="glances",
    description="One drive's glances (region, start, end, duration): the annotated ones (`source` = "
    "annotated) and the predicted ones of each temporal model (kept, all, hold, viterbi, posterior), from "
    "gaze_decisions; the HMM's transitions come from the other eligible drivers' annotations. Beside "
    "it, _glances.eaf and _glances.boris: the posterior and kept glances for a coder to correct in ELAN "
    "or BORIS, linked to the drive's video.",
    code_version=CODE_VERSIONS["predicted_glances"],
    kinds={"numpy", "parquet"},
)
def predicted_glances(
    context: dg.AssetExecutionContext,
    config: GlanceConfig,
    evaluation: EvaluationSettings,
    warehouse: Warehouse,
) -> dg.Output:
    driver = check_driver_id(context.partition_key)
    flags, _ = warehouse.read_partition("pruning_flags", driver, columns=gm.FLAG_COLUMNS)
    decisions, _ = warehouse.read_partition("gaze_decisions", driver)
    others = [d for d in _eligible(warehouse) if d != driver]
    # The label -> region mapping the features were built with (FeaturesConfig), as gaze_model's prior.
    scheme = _scheme(warehouse, sorted({driver, *others}))
    prior = gm.estimate_prior(
        warehouse.read_partitions("pruning_flags", others, columns=gm.FLAG_COLUMNS), scheme=scheme
    )
    flags = flags.sort_values("frame")
    if not np.array_equal(flags.frame.to_numpy(), np.arange(len(flags))):
        raise ValueError(
            f"driver {driver}: pruning_flags lacks frames; rematerialize process_driver for {driver}"
        )
    fps = frame_rate(flags.frame, flags.timestamp_s)
    obs = gm.observations_from_decisions(decisions, len(flags), fps, SCHEME.regions)
    reference = gm.label_codes(
        flags.label.to_numpy(dtype=object, na_value=None), scheme.region_of_label, scheme.regions
    )
    glances = gm.drive_glances(
        obs, prior, reference, evaluation.resolve().confidence_threshold, config.emission_weight
    )
    annotated = bool((reference >= 0).any())
    # An unannotated drive's timeline has no annotated row to show.
    shown = {s: glances[glances.source == s] for s in TIMELINE_SOURCES if annotated or s != "annotated"}
    png = _timeline_png({driver: shown})
    path = warehouse.write_file(
        "predicted_glances", "_timeline.png", lambda tmp: tmp.write_bytes(png), driver
    )
    correction = _correction_files(warehouse, driver, glances, len(flags), fps, scheme)
    picture = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    counts = glances.groupby("source").size()
    return dg.Output(
        glances,
        metadata={
            "dagster/row_count": len(glances),
            "annotated_glances": int(counts.get("annotated", 0)),
            f"{gm.DEFAULT_METHOD}_glances": int(counts.get(gm.DEFAULT_METHOD, 0)),
            "annotated": annotated,
            "timeline": metadata.thumbnail(picture, f"{driver}: {', '.join(shown)} glances"),
            "timeline_file": dg.MetadataValue.path(str(path)),
        }
        | {f"correction_{kind}": dg.MetadataValue.path(str(p)) for kind, p in correction.items()},
    )


@dg.multi_asset(
    outs={
        "glance_scores": dg.AssetOut(
            io_manager_key="warehouse_io",
            description="One drive's glance detection per method and region: precision and recall of "
            "glances of >= 0.5 s (same region, overlap >= half of each), onset and duration errors.",
            kinds={"parquet"},
            code_version=CODE_VERSIONS["glance_tables"],
        ),
        "glance_metrics": dg.AssetOut(
            io_manager_key="warehouse_io",
            description="One drive's analysts' metrics per method, annotated and predicted side by side: "
            "eyes-off-road time and share, glance durations per region, off-road glances > 2 s, the "
            "longest, transitions.",
            kinds={"parquet"},
            code_version=CODE_VERSIONS["glance_tables"],
        ),
    },
    partitions_def=drivers_partitions,
    group_name="glances",
)
def glance_tables(config: GlanceConfig, predicted_glances: pd.DataFrame):
    # A drive with no annotated glance (unannotated, or nothing coded in the 6 regions) has nothing
    # to be scored against: its comparisons are NaN, its predicted metrics stand.
    annotated = bool((predicted_glances.source == "annotated").any())
    scores, metrics = gm.drive_glance_tables(predicted_glances, config.max_gap_s, annotated, SCHEME)
    default_row = scores[(scores.method == gm.DEFAULT_METHOD) & (scores.region == "all")].iloc[0]
    mine = metrics[metrics.method == gm.DEFAULT_METHOD].set_index("metric")
    recall = (
        {
            f"{gm.DEFAULT_METHOD}_recall": float(default_row.recall),
            f"{gm.DEFAULT_METHOD}_kappa": float(default_row.kappa),
        }
        if annotated
        else {}
    )
    yield dg.Output(
        scores,
        output_name="glance_scores",
        metadata={"dagster/row_count": len(scores), "annotated": annotated} | recall,
    )
    summary = {
        f"eyes_off_road_share_{gm.DEFAULT_METHOD}": float(mine.predicted["eyes_off_road_share"]),
        f"long_off_road_glances_{gm.DEFAULT_METHOD}": int(mine.predicted["long_off_road_glances"]),
        f"longest_off_road_s_{gm.DEFAULT_METHOD}": float(mine.predicted["longest_off_road_s"]),
    }
    if annotated:
        summary["eyes_off_road_share_annotated"] = float(mine.annotated["eyes_off_road_share"])
    yield dg.Output(
        metrics,
        output_name="glance_metrics",
        metadata={"dagster/row_count": len(metrics), "annotated": annotated} | summary,
    )


@dg.asset(
    io_manager_key="warehouse_io",
    deps=["glance_scores", "glance_metrics", driver_roster_asset],
    group_name="glances",
    automation_condition=NIGHTLY,
    description="Per temporal model over every eligible drive: pooled glance recall per region and "
    "precision, onset and duration errors, and how many drives' eyes-off-road share is within 5 "
    "points of the annotation's.",
    code_version=CODE_VERSIONS["glance_summary"],
    kinds={"pandas", "parquet"},
)
def glance_summary(warehouse: Warehouse) -> dg.Output:
    eligible = _eligible(warehouse)
    scores = warehouse.read_partitions("glance_scores", eligible)
    missing = sorted(set(eligible) - set(scores.driver.astype(str)))
    if missing:
        raise FileNotFoundError(
            f"glance_scores missing for eligible drivers {', '.join(missing)}: run evaluate_driver for them"
        )
    summary = gm.population_summary(
        scores, warehouse.read_partitions("glance_metrics", eligible), regions=SCHEME.regions
    )
    return dg.Output(
        summary,
        metadata={"dagster/row_count": len(summary), "summary": metadata.table(summary, floatfmt=".2f")},
    )


@dg.asset(
    io_manager_key="warehouse_io",
    deps=[predicted_glances, driver_roster_asset],
    group_name="glances",
    automation_condition=NIGHTLY,
    description="The eligible drives coded twice (a second_coder.* file, or a second tier, observation or "
    "subject named in the drive's own annotations.toml): the two coders' per-frame Cohen's kappa on their "
    "codes and on the scheme's regions, and the model's (posterior glances, from a forest that never saw "
    "the drive) against each coder over the frames that coder gave a region: the model as a third coder. "
    "Empty when no drive is coded twice; a drive whose second coding does not read is left out and named "
    "in the metadata (refused).",
    code_version=CODE_VERSIONS["coder_agreement"],
    kinds={"pandas", "parquet"},
)
def coder_agreement(context: dg.AssetExecutionContext, warehouse: Warehouse) -> dg.Output:
    tables, refused, eligible = [], {}, _eligible(warehouse)
    scheme = _scheme(warehouse, eligible)  # the label -> region mapping the features were built with
    for driver in eligible:
        folder = drive_folder(drives_dir(), driver)
        if not folder.is_dir():  # gone since the roster was made: nothing to read
            context.log.warning(f"driver {driver}: no drive folder {folder}; left out")
            continue
        # A fault in a second coding (or a drive gone bad since the roster) leaves that drive out,
        # named in the metadata, and the others in.
        try:
            drive = open_drive(folder, scheme)
            path = drive.second_coding()
            if path is None:  # coded once: nothing more to read
                continue
            frames, fps = _video(warehouse, driver)
            duration = frames / fps
            second = drive.read_second_coding(duration, scheme)
            first = drive.read_glances(duration, scheme)
        except DriveError as err:
            refused[driver] = str(err)
            context.log.warning(f"driver {driver}: left out of coder_agreement: {err}")
            continue
        glances, _ = warehouse.read_partition("predicted_glances", driver)
        model = glances[glances.source == gm.DEFAULT_METHOD].sort_values("start_s")
        model = Glances(
            model.start_s.to_numpy(float), model.end_s.to_numpy(float), tuple(model.region.astype(str))
        )
        table = coders_and_model(first, second, model, fps, duration, scheme.region_of_label)
        tables.append(table.assign(second_coding=path.name, driver=driver))
    columns = ["driver", "second_coding", *AGREEMENT_COLUMNS]
    table = pd.concat(tables, ignore_index=True)[columns] if tables else pd.DataFrame(columns=columns)
    table = table.astype(
        dict.fromkeys(["driver", "second_coding", "a", "b", "compared"], str)
        | {"kappa": float, "percent": float, "frames": int, "transition_agreement": float}
    )
    shown = (
        metadata.table(table, floatfmt=".3f")
        if tables
        else dg.MetadataValue.md(
            "No eligible drive is coded twice: put a second coder's file in a drive folder as "
            "second_coder.csv / .eaf / .boris / .tsv, or name a second tier in its own annotations.toml."
        )
    )
    problems = (
        {"refused": dg.MetadataValue.md("\n".join(f"- {d}: {e}" for d, e in refused.items()))}
        if refused
        else {}
    )
    return dg.Output(
        table,
        metadata={"dagster/row_count": len(table), "drives_coded_twice": len(tables), "agreement": shown}
        | problems,
    )


@dg.asset(
    io_manager_key="warehouse_io",
    deps=["gaze_decisions", driver_roster_asset],
    group_name="glances",
    automation_condition=NIGHTLY,
    description="The drives nobody annotated, most worth annotating first: the mean normalised entropy of "
    "the forest's votes over each drive's usable frames (gaze_decisions), the share of decisions pruned "
    "beside it (gaze_pipeline.ranking; `gaze-pipeline rank` prints it).",
    code_version=CODE_VERSIONS["annotation_ranking"],
    kinds={"pandas", "parquet"},
)
def annotation_ranking(warehouse: Warehouse) -> dg.Output:
    annotated = roster_annotated(warehouse.read_table("driver_roster"))
    decisions = {}
    for driver in sorted(annotated.index[~annotated.to_numpy()]):
        try:
            decisions[driver] = warehouse.read_partition("gaze_decisions", driver)[0]
        except FileNotFoundError:  # not evaluated yet: ranked at the next materialization
            continue
    ranking = rank_for_annotation(decisions)
    return dg.Output(
        ranking,
        metadata={
            "dagster/row_count": len(ranking),
            "ranking": metadata.table(ranking.head(20), floatfmt=".3f"),
        },
    )
