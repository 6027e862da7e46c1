"""Leave-one-driver-out evaluation, owlness, owl / lizard groups, the correlation screen, the report,
and the deployable model with its per-driver decisions."""

import enum
import json
import os
import re
import time
from pathlib import Path
from typing import Literal

import cv2
import dagster as dg
import numpy as np
import pandas as pd
import pydantic
from pydantic import Field, model_validator

from gaze_pipeline import evaluation as ev
from gaze_pipeline import glances as gm
from gaze_pipeline.features import DEFAULT_NORMALISATION, EYELIDS, NORMALISATIONS
from gaze_pipeline.learning import (
    DEPLOYED_SALT,
    ENGINES,
    FEATURE_SETS,
    PRESETS,
    Preset,
    combine_folds,
    decisions_for_driver,
    empty_results,
    first_repeats,
    fold_key,
    frame_rate,
    grows_into,
    loso_fold,
    standard_errors,
    train_on_drivers,
)
from gaze_pipeline.learning.forest_store import save_forest
from gaze_pipeline.report import ReportInputs, write_report
from gaze_pipeline.scheme import CodingScheme, versioned
from gaze_pipeline.warehouse.drives import (
    MIN_ELIGIBLE,
    check_driver_id,
    eligible_drivers,
    roster_annotated,
    why_not_eligible,
)

from . import metadata
from .resources import SCHEME, Warehouse
from .vision import driver_roster_asset, drivers_partitions, features

HEAD_EYE = FEATURE_SETS["head_eye"]
#: Unpartitioned evaluation assets refresh once a night, after the per-driver folds.
NIGHTLY = dg.AutomationCondition.on_cron("0 5 * * *")

#: Each asset's code_version. Bump an asset's number when the same inputs and settings would give
#: different outputs (an algorithm, a default or a column changes), so the UI marks what it wrote
#: stale; not for a refactor.
CODE_VERSIONS = {
    "loso_folds": "3", "loso_results": "1", "owlness": "1", "owl_lizard_groups": "1",
    "correlation_screen": "1", "gaze_report": "8", "gaze_model": "5", "gaze_decisions": "3",
}  # fmt: skip
# Under a coding scheme other than the paper's, each carries the scheme's digest (as in vision.py).
CODE_VERSIONS = {name: versioned(version, SCHEME) for name, version in CODE_VERSIONS.items()}
# loso_folds 3, gaze_decisions 3, gaze_model 4: features centred on each driver's median by default.
# gaze_decisions 2: a driver outside the eligible set gets gaze_model's forest (DEPLOYED_SALT).
# gaze_model 3: its header keeps the pupil method and the glance prior. gaze_report 6: unannotated drives.
# gaze_model 5 and gaze_report 7: the header and the report say which coding scheme and which front
# end (dlib or mesh) the model and the report come from.
# gaze_report 8: the coders' kappa beside the model's on the drives coded twice (coder_agreement).

#: A forest engine other than the preset's (``None``: the preset's own).
Engine = enum.Enum("Engine", {e: e for e in ENGINES}, type=str)


class EvaluationSettings(dg.ConfigurableResource):
    """The evaluation preset (``gaze_pipeline.learning.PRESETS``) and what overrides it; the
    environment variables ``GAZE_PRESET`` and ``GAZE_EYELIDS`` set both for the code location.
    Dagster refuses an unknown name before the run starts, and a number out of bounds when it builds
    the resource, before any step's work."""

    preset: Literal[tuple(PRESETS)] = Field(
        default="quick",
        description="quick (minutes on 2 cores), paper (2000 trees, depth 25, 100 repeats, confidence "
        "threshold 10), paper_stop (the paper's forests with the repeat-stopping rule, "
        "docs/protocol.md) or table_stop (repeats stop when the table is precise enough). Fields left "
        "unset take the preset's value.",
    )
    n_estimators: int | None = Field(default=None, ge=1, description="Trees per forest.")
    max_depth: int | None = Field(default=None, ge=1, description="Tree depth.")
    repeats: int | None = Field(
        default=None, ge=1, description="Repeats of each fold (at most, with stop_se)."
    )
    confidence_threshold: float | None = Field(
        default=None, ge=1, description="Decisions with p1 / p2 at most this are dropped (p1 / p2 >= 1)."
    )
    seed: int = Field(default=0, ge=0, description="Root of every random draw.")
    eyelids: Literal[EYELIDS] = Field(
        default="head",
        description="Which pose the eye-contour landmarks 36-47 count toward: head (the paper) or eye "
        "(head pose is then the 56 other landmarks).",
    )
    engine: Engine | None = Field(
        default=None,
        description="The forest engine, if not the preset's: sklearn (scikit-learn, the paper's statistic), "
        "ydf, onedal or onedal_hist (other implementations, other random draws; docs/protocol.md).",
    )
    stop_se: float | None = Field(
        default=None, gt=0, description="The repeat-stopping rule's standard error (0.005: half a point)."
    )
    stop_spread: float | None = Field(
        default=None,
        gt=0,
        description="table_stop's rule: a fold's standard error as a fraction of each figure's spread "
        "between drivers (0.2: a fifth).",
    )
    min_repeats: int | None = Field(
        default=None, ge=2, description="Repeats before the stopping rule is first checked (at most repeats)."
    )
    min_folds: int | None = Field(
        default=None,
        ge=2,
        description="table_stop's rule: drivers that must define a spread before it is used.",
    )
    n_jobs: int = Field(
        default=1,
        ge=1,
        description="Cores per forest (scikit-learn's forests do not depend on it; oneDAL's do).",
    )
    normalisation: Literal[NORMALISATIONS] = Field(
        default=DEFAULT_NORMALISATION,
        description="How features are made comparable across drivers: driver_median (the default, beyond the "
        "paper: each feature minus the driver's median over its drive, chosen by benchmarks/identities.py on "
        "two populations of distinct faces) or paper (the paper's box normalisation, exactly).",
    )

    @model_validator(mode="after")
    def _resolves(self) -> "EvaluationSettings":
        self.resolve()  # e.g. a stopping rule with fewer repeats than it needs: refused here
        return self

    def resolve(self) -> Preset:
        base = PRESETS[self.preset].as_dict()
        overrides = {
            "n_estimators": self.n_estimators, "max_depth": self.max_depth, "repeats": self.repeats,
            "confidence_threshold": self.confidence_threshold,
            "engine": self.engine.value if self.engine else None, "stop_se": self.stop_se,
            "stop_spread": self.stop_spread, "min_repeats": self.min_repeats, "min_folds": self.min_folds,
        }  # fmt: skip
        fixed = {"seed": self.seed, "eyelids": self.eyelids, "normalisation": self.normalisation}
        return Preset(**(base | {k: v for k, v in overrides.items() if v is not None} | fixed))


def default_settings() -> EvaluationSettings:
    preset, eyelids = os.environ.get("GAZE_PRESET", "quick"), os.environ.get("GAZE_EYELIDS", "head")
    normalisation = os.environ.get("GAZE_NORMALISATION") or DEFAULT_NORMALISATION
    try:
        return EvaluationSettings(preset=preset, eyelids=eyelids, normalisation=normalisation)
    except pydantic.ValidationError as err:
        raise ValueError(
            f"GAZE_PRESET={preset!r} / GAZE_EYELIDS={eyelids!r} / GAZE_NORMALISATION={normalisation!r}: "
            f"presets are {', '.join(PRESETS)}; eyelids {' or '.join(EYELIDS)}; normalisations "
            f"{' or '.join(NORMALISATIONS)} ({err.errors()[0]['msg']})"
        ) from err


def _eligible(warehouse: Warehouse) -> list[str]:
    return eligible_drivers(warehouse.read_table("driver_roster"), at_least=MIN_ELIGIBLE)


def _video(warehouse: Warehouse, driver: str) -> tuple[int, float]:
    """All frames of the driver's video (from the Parquet footer) and its frame rate."""
    flags, _ = warehouse.read_partition("pruning_flags", driver, columns=["frame", "timestamp_s"])
    return warehouse.row_count("pruning_flags", driver), frame_rate(flags.frame, flags.timestamp_s)


def repeats_key(feature_rows: pd.DataFrame, eligible: list[str], preset: Preset) -> dict:
    """The key a fold's saved repeats are kept under (``Warehouse.save_repeats``): its inputs
    (``fold_key``) and this code's version of loso_folds."""
    return fold_key(feature_rows, eligible, preset) | {"code_version": CODE_VERSIONS["loso_folds"]}


def _grown_folds(warehouse: Warehouse, eligible: list[str], driver: str, key: dict) -> pd.DataFrame | None:
    """The other eligible drivers' ``loso_folds`` written under ``key`` (the same preset, drivers,
    features and code) or one that differs only in its maximum of repeats (``grows_into``: table_stop's
    first pass); ``None`` if there are none."""
    grown = [d for d in eligible if d != driver and grows_into(warehouse.stamp("loso_folds", d), key)]
    return warehouse.read_partitions("loso_folds", grown) if grown else None


def _union(*folds: pd.DataFrame | None) -> pd.DataFrame | None:
    """One driver's fold rows from several runs, each (feature set, repeat) once: the draws of a
    repeat are the same in every run whose key ``grows_into`` another's."""
    found = [f for f in folds if f is not None and not f.empty]
    if not found:
        return None
    rows = pd.concat(found, ignore_index=True).drop_duplicates(["features", "repeat"], keep="last")
    return rows.sort_values(["repeat", "features"], kind="stable").reset_index(drop=True)


def _covers(results: pd.DataFrame, rows: pd.DataFrame) -> bool:
    """Whether ``results`` holds every (feature set, repeat) of ``rows``."""
    have = set(zip(results.features, results.repeat))
    return all(k in have for k in zip(rows.features, rows.repeat))


def _earlier_repeats(warehouse: Warehouse, driver: str, key: dict) -> pd.DataFrame | None:
    """Every repeat of ``driver``'s fold grown before under ``key`` or a key that differs only in the
    maximum of repeats (``grows_into``): saved by a run stopped part-way, or the fold itself (table_stop's
    first pass; a run with more or fewer repeats). A fold grown under ``key`` itself is grown again
    (a rerun asked for). Whatever the partition holds beyond the saved repeats is saved with them
    first, so a run with fewer repeats, which rewrites the partition, loses none of them."""
    key = json.loads(json.dumps(key))  # as a stamp reads back
    saved = warehouse.saved_repeats_stamped(driver)
    saved_rows = saved[0] if saved is not None and grows_into(saved[1], key) else None
    stamp = warehouse.stamp("loso_folds", driver)
    fold = None
    if stamp != key and grows_into(stamp, key):
        fold = warehouse.read_partition("loso_folds", driver)[0].assign(driver=driver)
    rows = _union(fold, saved_rows)
    if rows is not None and (saved_rows is None or not _covers(saved_rows, rows)):
        warehouse.save_repeats(driver, rows, key)
    return rows


@dg.asset(
    io_manager_key="warehouse_io",
    partitions_def=drivers_partitions,
    deps=[driver_roster_asset, features, dg.AssetKey("pruning_flags")],
    group_name="evaluation",
    description="One held-out driver: every repeat of the leave-one-driver-out protocol, head and "
    "head + eye features (forests are not persisted).",
    code_version=CODE_VERSIONS["loso_folds"],
    kinds={"scikit-learn", "parquet"},
)
def loso_folds(
    context: dg.AssetExecutionContext, evaluation: EvaluationSettings, warehouse: Warehouse
) -> dg.Output:
    driver = check_driver_id(context.partition_key)
    preset = evaluation.resolve()
    why = why_not_eligible(warehouse.read_table("driver_roster"), driver)
    if why is not None:
        return dg.Output(
            empty_results(SCHEME.regions),
            metadata={"dagster/row_count": 0, "skipped": f"driver {driver} not eligible: {why}"},
        )
    start = time.perf_counter()
    eligible = _eligible(warehouse)
    frames_total, fps = _video(warehouse, driver)
    feature_rows = warehouse.read_partitions("features", eligible)
    # A fold of the paper's size runs for hours: each repeat is saved, and a run stopped part-way
    # (killed, a node lost) goes on from its last repeat on the same preset, drivers and features,
    # or with another maximum of repeats (table_stop's two passes).
    key = repeats_key(feature_rows, eligible, preset)
    earlier = _earlier_repeats(warehouse, driver, key)
    done = None if earlier is None else first_repeats(earlier, preset.repeats)
    # table_stop's rule takes the spread between drivers from the folds already grown under this key
    # (or one with another maximum of repeats).
    others = _grown_folds(warehouse, eligible, driver, key) if preset.stop_spread is not None else None

    def save(rows: pd.DataFrame) -> None:
        warehouse.save_repeats(driver, _union(earlier, rows), key)  # with a longer run's later repeats
        errors = ", ".join(f"{fs} {100 * se:.2f}" for fs, se in standard_errors(rows).items())
        context.log.info(f"{driver}: {len(rows)} forests grown; standard errors (points): {errors}")

    results = loso_fold(
        feature_rows, driver, eligible, preset, frames_total, fps, n_jobs=evaluation.n_jobs, done=done,
        on_repeat=save, others=others, regions=SCHEME.regions,
    )  # fmt: skip
    results.attrs["fold_key"] = key
    saved = warehouse.saved_repeats_stamped(driver)
    # Repeats this fold does not hold (a longer run's) stay, for that run.
    if saved is not None and (not grows_into(saved[1], key) or _covers(results, saved[0])):
        warehouse.drop_saved_repeats(driver)
    means = results.groupby("features").accuracy.mean()
    return dg.Output(
        results,
        metadata={
            "dagster/row_count": len(results),
            "accuracy_head": float(means.get("head", np.nan)),
            "accuracy_head_eye": float(means.get("head_eye", np.nan)),
            "seconds": time.perf_counter() - start,
            "forests_resumed": 0 if done is None else len(done),
            "other_folds_seen": 0 if others is None else int(others.driver.nunique()),
            # Per feature set: the stopping rule ends each on its own.
            **{f"repeats_{fs}": int(n) for fs, n in results.groupby("features").repeat.nunique().items()},
            "fps": fps,
            "preset": dg.MetadataValue.json(preset.as_dict()),
        },
    )


@dg.asset(
    io_manager_key="warehouse_io",
    deps=[loso_folds],
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="All folds: one row per driver, repeat and feature set (accuracy, per-region accuracy, "
    "kept share, decision rates, confusion counts; accuracy over every decision and at other "
    "confidence thresholds).",
    code_version=CODE_VERSIONS["loso_results"],
    kinds={"pandas", "parquet"},
)
def loso_results(warehouse: Warehouse) -> dg.Output:
    eligible = _eligible(warehouse)
    results = combine_folds(warehouse.read_partitions("loso_folds"), eligible, SCHEME.regions)
    return dg.Output(
        results,
        metadata={
            "dagster/row_count": len(results),
            "drivers": len(eligible),
            "overall": metadata.table(ev.overall(results)),
        },
    )


@dg.asset(
    name="owlness",
    io_manager_key="warehouse_io",
    deps=[features, driver_roster_asset],
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="Per driver: M = d_h / (d_h + d_p) averaged over its usable frames (paper, equation 1).",
    code_version=CODE_VERSIONS["owlness"],
    kinds={"pandas", "parquet"},
)
def owlness_asset(warehouse: Warehouse) -> dg.Output:
    roster = warehouse.read_table("driver_roster", columns=["driver", "eligible"])
    df = ev.owlness_table(warehouse.read_partitions("features")).merge(
        roster.assign(driver=roster.driver.astype(str)), on="driver", how="left"
    )
    return dg.Output(df, metadata={"dagster/row_count": len(df), "preview": metadata.table(df)})


class GroupsConfig(dg.Config):
    """Owlness thresholds: lizard below ``lizard_below``, owl above ``owl_above``, mixed between.
    Unset, each is the population's owlness tercile (the groups are thirds of the drivers)."""

    lizard_below: float | None = Field(default=None, ge=0, le=1)
    owl_above: float | None = Field(default=None, ge=0, le=1)

    @model_validator(mode="after")
    def _ordered(self) -> "GroupsConfig":
        if (
            self.lizard_below is not None
            and self.owl_above is not None
            and self.lizard_below > self.owl_above
        ):
            raise ValueError(f"lizard_below ({self.lizard_below}) is above owl_above ({self.owl_above})")
        return self


@dg.asset(
    io_manager_key="warehouse_io",
    deps=[loso_results, owlness_asset],
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="Owl / mixed / lizard by owlness, with each driver's accuracy increase from eye pose.",
    code_version=CODE_VERSIONS["owl_lizard_groups"],
    kinds={"pandas", "parquet"},
)
def owl_lizard_groups(config: GroupsConfig, warehouse: Warehouse) -> dg.Output:
    accuracy = ev.per_driver_accuracy(warehouse.read_table("loso_results"))
    # The thresholds used travel with the groups (as columns), so the report draws those.
    per_driver, summary = ev.owl_lizard_groups(
        warehouse.read_table("owlness"), accuracy, config.lizard_below, config.owl_above
    )
    return dg.Output(
        per_driver,
        metadata={"dagster/row_count": len(per_driver), "groups": metadata.table(summary, index=True)},
    )


@dg.asset(
    io_manager_key="warehouse_io",
    deps=[loso_results, owlness_asset, dg.AssetKey("pruning_flags")],
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="Per-driver variables against the accuracy increase: Pearson r and p, ranked by |r|.",
    code_version=CODE_VERSIONS["correlation_screen"],
    kinds={"scipy", "parquet"},
)
def correlation_screen(warehouse: Warehouse) -> dg.Output:
    accuracy = ev.per_driver_accuracy(warehouse.read_table("loso_results"))
    summaries = ev.driver_summaries(
        warehouse.read_partitions("features"),
        warehouse.read_partitions("pruning_flags"),
        warehouse.read_table("owlness"),
        accuracy,
        SCHEME,
    )
    screen = ev.correlation_screen(summaries)
    return dg.Output(
        screen,
        metadata={"dagster/row_count": len(screen), "top": metadata.table(screen.head(10), index=True)},
    )


FIGURE = re.compile(r"!\[([^\]]*)\]\(([^)]+\.png)\)")


#: The rows of a glance timeline picture, top to bottom.
TIMELINE_SOURCES = ("annotated", gm.DEFAULT_METHOD, "viterbi", "kept")


def _glances(warehouse: Warehouse, drivers: list[str], shown: int = 4) -> tuple:
    """The glance summary and the first few drives' annotated glances, the HMM's (both decodings) and
    the kept decisions', for the report's glance section."""
    summary = warehouse.read_table("glance_summary")
    glances = warehouse.read_partitions("predicted_glances", drivers[:shown])
    timelines = {
        d: {s: g[g.source == s] for s in TIMELINE_SOURCES}
        for d, g in glances.groupby(glances.driver.astype(str), sort=True)
    }
    return summary, timelines


def _outside(warehouse: Warehouse, shown: int = 6) -> tuple:
    """The drives outside the evaluation (unannotated, or too few frames) that have glances: their
    eyes-off-road figures with the reason, and the first few's timelines."""
    roster = warehouse.read_table("driver_roster")
    outside = sorted(roster.driver[~roster.eligible.astype(bool)].astype(str))
    metrics = warehouse.read_partitions("glance_metrics", outside)
    if metrics.empty:
        return None, None
    table = gm.eyes_off_road_table(metrics, gm.DEFAULT_METHOD)
    annotated = roster_annotated(roster)
    sparsest = roster.set_index(roster.driver.astype(str)).min_region_frames
    table.insert(1, "why", [
        f"{sparsest[d]} frames in its sparsest region" if annotated[d] else "unannotated"
        for d in table.driver.astype(str)
    ])  # fmt: skip
    glances = warehouse.read_partitions("predicted_glances", list(table.driver.astype(str))[:shown])
    timelines = {
        d: {s: g[g.source == s] for s in (gm.DEFAULT_METHOD, "kept")}
        for d, g in glances.groupby(glances.driver.astype(str), sort=True)
    }
    return table, timelines


def _report_metadata(path: Path) -> dict:
    """The report's text with each figure named (the figures stay files beside it), a thumbnail of
    the figures side by side, and the path of each file."""
    text = path.read_text()
    figures = [(alt, path.parent / name) for alt, name in FIGURE.findall(text)]
    named = FIGURE.sub(lambda m: f"*Figure: {m.group(1)} (`{m.group(2)}` beside the report)*", text)
    images = [cv2.imread(str(f)) for _, f in figures]
    out = {"report": dg.MetadataValue.md(named), "report_file": dg.MetadataValue.path(str(path))}
    if images:
        out["figures"] = metadata.thumbnail(metadata.contact_sheet(images), "the report's figures", 900)
    out |= {f"figure_{f.stem}": dg.MetadataValue.path(str(f)) for _, f in figures}
    return out


@dg.asset(
    deps=[
        loso_results,
        owl_lizard_groups,
        correlation_screen,
        "glance_summary",
        "coder_agreement",
        "predicted_glances",
        "glance_metrics",
    ],  # fmt: skip
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="Markdown report with figures: `gaze_report/report.md` and its PNGs in the warehouse.",
    code_version=CODE_VERSIONS["gaze_report"],
    kinds={"matplotlib", "markdown"},
)
def gaze_report(evaluation: EvaluationSettings, warehouse: Warehouse) -> dg.MaterializeResult:
    results = warehouse.read_table("loso_results")
    groups = warehouse.read_table("owl_lizard_groups")
    accuracy = ev.per_driver_accuracy(results)
    thresholds = (float(groups.lizard_below.iloc[0]), float(groups.owl_above.iloc[0]))
    _, summary = ev.owl_lizard_groups(warehouse.read_table("owlness"), accuracy, *thresholds)
    screen = warehouse.read_table("correlation_screen")
    inputs = ReportInputs(
        results, accuracy, groups, summary, screen, thresholds, evaluation.resolve().as_dict(),
        *_glances(warehouse, sorted(accuracy.driver)), *_outside(warehouse),
        vision=_vision_settings(warehouse, sorted(accuracy.driver)),
        scheme=_scheme(warehouse, sorted(accuracy.driver)),
        coder_agreement=warehouse.read_table("coder_agreement"),
    )  # fmt: skip
    path = write_report(warehouse.folder("gaze_report"), inputs)
    table = inputs.overall.set_index("features")
    outside = {} if inputs.outside is None else {
        "outside_evaluation": metadata.table(inputs.outside, floatfmt=".2f"),
    }  # fmt: skip
    return dg.MaterializeResult(
        metadata={
            "accuracy_head": float(table.loc["head", "accuracy"]),
            "accuracy_head_eye": float(table.loc["head_eye", "accuracy"]),
        }
        | outside
        | _report_metadata(path)
    )


def _vision_settings(warehouse: Warehouse, drivers: list[str]) -> dict:
    """The vision settings (pupil method) the drivers' features were built with: one for all."""
    found = {}
    for d in drivers:
        settings = (warehouse.stamp("features", d) or {}).get("vision")
        found.setdefault(json.dumps(settings, sort_keys=True), []).append(d)
    if len(found) != 1 or "null" in found:
        described = "; ".join(f"{k}: {', '.join(v)}" for k, v in sorted(found.items()))
        raise ValueError(
            f"the eligible drivers' features were built with different or unrecorded vision settings "
            f"({described}): rematerialize process_driver for them with one front end and pupil method"
        )
    return json.loads(next(iter(found)))


def _scheme(warehouse: Warehouse, drivers: list[str]) -> CodingScheme:
    """The coding scheme the drivers' features were labelled with: the code location's scheme with
    the label -> region mapping their stamps record (one for all)."""
    found = {
        json.dumps((warehouse.stamp("features", d) or {}).get("region_of_label"), sort_keys=True)
        for d in drivers
    }
    if len(found) != 1:
        raise ValueError(
            "the eligible drivers' features were labelled with different label -> region mappings: "
            "rematerialize features for them with one mapping"
        )
    mapping = json.loads(next(iter(found)))
    return SCHEME.with_mapping(mapping) if mapping else SCHEME


@dg.asset(
    deps=[features, driver_roster_asset, dg.AssetKey("pruning_flags")],
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="The deployable forest (head + eye features) trained on every eligible driver: "
    "`gaze_model/model.forest` in the warehouse (`gaze_pipeline.learning.forest_store.load_forest` reads it: "
    "the same probabilities bit for bit), with the pupil method of its features and the glance HMM's "
    "prior; `gaze-pipeline classify` runs it on any video.",
    code_version=CODE_VERSIONS["gaze_model"],
    kinds={"scikit-learn"},
)
def gaze_model(evaluation: EvaluationSettings, warehouse: Warehouse) -> dg.MaterializeResult:
    preset = evaluation.resolve()
    if preset.engine != "sklearn":
        raise ValueError(
            f"gaze_model is scikit-learn's forest (the paper's statistic), not engine={preset.engine!r}: "
            "unset the evaluation resource's engine for this asset"
        )
    eligible = _eligible(warehouse)
    forest, frames = train_on_drivers(
        warehouse.read_partitions("features", eligible), eligible, preset, salt=DEPLOYED_SALT
    )
    # What `gaze-pipeline classify` needs besides the forest: the vision settings its features came
    # from (a run with others is refused) and the glance HMM's prior from the annotated drives.
    scheme = _scheme(warehouse, eligible)
    prior = gm.estimate_prior(
        warehouse.read_partitions("pruning_flags", eligible, columns=gm.FLAG_COLUMNS), scheme=scheme
    )
    about = {
        "preset": preset.as_dict(),
        "training_frames": frames,
        "drivers": eligible,
        "vision": _vision_settings(warehouse, eligible),
        "glance_prior": prior.as_dict(),
        "scheme": scheme.as_dict(),  # classify refuses a model of another scheme
    }
    # Only what prediction needs, thresholds as float32 rounded down: 26.6 MB for a paper-size forest on
    # 35 drivers against 1163 MB pickled and 136 MB joblib-xz (benchmarks/model_size.py).
    path = warehouse.write_file(
        "gaze_model", "model.forest", lambda tmp: save_forest(tmp, forest, HEAD_EYE, about)
    )
    return dg.MaterializeResult(
        metadata={
            "path": dg.MetadataValue.path(str(path)),
            "training_frames": frames,
            "drivers": len(eligible),
            "front_end": about["vision"].get("front_end", "dlib"),
            "pupil_method": about["vision"]["pupil_method"],
            "scheme": f"{about['scheme']['name']} ({about['scheme']['fingerprint']})",
            "megabytes": path.stat().st_size / 1e6,
        }
    )


@dg.asset(
    io_manager_key="warehouse_io",
    partitions_def=drivers_partitions,
    deps=[features, driver_roster_asset],
    group_name="evaluation",
    description="What a deployed system outputs for this driver: region and confidence per usable frame, "
    "from a forest (head + eye) that never saw it: an eligible driver's is trained on every other eligible "
    "driver, any other driver's (unannotated, or too few frames) is gaze_model's, on every eligible driver.",
    code_version=CODE_VERSIONS["gaze_decisions"],
    kinds={"scikit-learn", "parquet"},
)
def gaze_decisions(
    context: dg.AssetExecutionContext, evaluation: EvaluationSettings, warehouse: Warehouse
) -> dg.Output:
    driver = check_driver_id(context.partition_key)
    eligible = _eligible(warehouse)
    data = warehouse.read_partitions("features", sorted(set(eligible) | {driver}))
    out = decisions_for_driver(data, driver, eligible, evaluation.resolve(), SCHEME.regions)
    kept = out[out.kept & out.true_region.notna()]
    held_out = driver in eligible
    forest = (
        f"the other {len(eligible) - 1} eligible drivers'"
        if held_out
        else f"all {len(eligible)} eligible drivers'"
        + (" (gaze_model's)" if evaluation.resolve().engine == "sklearn" else "")
    )
    return dg.Output(
        out,
        metadata={
            "dagster/row_count": len(out),
            "forest": forest,
            "kept_share": float(out.kept.mean()) if len(out) else 0.0,
            "accuracy_kept": float((kept.region == kept.true_region).mean()) if len(kept) else float("nan"),
            "regions": metadata.table(
                out.region.value_counts(normalize=True)
                .reindex(list(SCHEME.regions), fill_value=0.0)
                .rename_axis("region")
                .to_frame("share of decisions"),
                index=True,
            ),
        },
    )
