"""Leave-one-driver-out evaluation, owlness, owl / lizard groups, the correlation screen, the report,
and the deployable model with its per-driver decisions."""

import base64
import os
import re
import time
from pathlib import Path

import dagster as dg
import joblib
import numpy as np
import pandas as pd

from gaze_pipeline import evaluation as ev
from gaze_pipeline.drives import check_driver_id
from gaze_pipeline.io import partition_file
from gaze_pipeline.learning import (
    FEATURE_SETS,
    PRESETS,
    RESULT_COLUMNS,
    Preset,
    decide_proba,
    frame_rate,
    loso_fold,
    train_on_drivers,
    votes_on_drivers,
)
from gaze_pipeline.report import write_report

from .resources import warehouse_dir
from .vision import driver_roster_asset, drivers_partitions, features, read_partitions

HEAD_EYE = FEATURE_SETS["head_eye"]
#: Unpartitioned evaluation assets refresh once a night, after the per-driver folds.
NIGHTLY = dg.AutomationCondition.on_cron("0 5 * * *")


class EvaluationSettings(dg.ConfigurableResource):
    """The evaluation preset: ``quick`` (default; minutes on 2 cores) or ``paper`` (2000 trees,
    depth 25, 100 repeats, confidence threshold 10). Fields left unset take the preset's value.
    ``eyelids`` says which pose the eye-contour landmarks 36-47 count toward: ``head`` (the paper)
    or ``eye`` (head pose is then the 56 other landmarks). The environment variables
    ``GAZE_PRESET`` and ``GAZE_EYELIDS`` set both for the code location. ``paper_stop`` is the
    paper's forests with the repeat-stopping rule (docs/protocol.md); ``engine`` and ``stop_se``
    override a preset's forest engine and stopping rule; ``n_jobs`` is the cores per forest (the
    results do not depend on it)."""

    preset: str = "quick"
    n_estimators: int | None = None
    max_depth: int | None = None
    repeats: int | None = None
    confidence_threshold: float | None = None
    seed: int = 0
    eyelids: str = "head"
    engine: str | None = None
    stop_se: float | None = None
    n_jobs: int = 1

    def resolve(self) -> Preset:
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; use one of {sorted(PRESETS)}")
        base = PRESETS[self.preset].as_dict()
        overrides = {
            "n_estimators": self.n_estimators, "max_depth": self.max_depth, "repeats": self.repeats,
            "confidence_threshold": self.confidence_threshold, "engine": self.engine,
            "stop_se": self.stop_se,
        }  # fmt: skip
        fixed = {"seed": self.seed, "eyelids": self.eyelids}
        return Preset(**(base | {k: v for k, v in overrides.items() if v is not None} | fixed))


def default_settings() -> EvaluationSettings:
    return EvaluationSettings(
        preset=os.environ.get("GAZE_PRESET", "quick"), eyelids=os.environ.get("GAZE_EYELIDS", "head")
    )


def _roster() -> pd.DataFrame:
    path = warehouse_dir() / "driver_roster.parquet"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: materialize driver_roster first")
    return pd.read_parquet(path)


def _eligible() -> list[str]:
    roster = _roster()
    eligible = sorted(roster.driver[roster.eligible].astype(str))
    if len(eligible) < 2:
        raise ValueError(
            f"{len(eligible)} eligible driver(s) in driver_roster; leave-one-driver-out needs at least 2 "
            "(add drives, or lower driver_roster's min_frames_per_region)"
        )
    return eligible


def _video(driver: str) -> tuple[int, float]:
    """All frames of the driver's video and its frame rate."""
    flags = pd.read_parquet(
        partition_file(warehouse_dir(), "pruning_flags", driver),  # checks the driver id
        columns=["frame", "timestamp_s"],
    )
    return len(flags), frame_rate(flags.frame, flags.timestamp_s)


@dg.asset(
    io_manager_key="warehouse",
    partitions_def=drivers_partitions,
    deps=[driver_roster_asset, features, dg.AssetKey("pruning_flags")],
    group_name="evaluation",
    description="One held-out driver: every repeat of the leave-one-driver-out protocol, head and "
    "head + eye features (forests are not persisted).",
)
def loso_folds(context: dg.AssetExecutionContext, evaluation: EvaluationSettings) -> dg.Output:
    driver = check_driver_id(context.partition_key)
    preset = evaluation.resolve()
    roster = _roster().set_index("driver")
    if driver not in roster.index or not roster.loc[driver, "eligible"]:
        need = (
            "not in driver_roster"
            if driver not in roster.index
            else (f"{roster.loc[driver, 'min_region_frames']} usable frames in its sparsest region")
        )
        empty = pd.DataFrame(columns=list(RESULT_COLUMNS))
        return dg.Output(
            empty, metadata={"dagster/row_count": 0, "skipped": f"driver {driver} not eligible: {need}"}
        )
    start = time.perf_counter()
    frames_total, fps = _video(driver)
    results = loso_fold(
        read_partitions("features"), driver, _eligible(), preset, frames_total, fps, n_jobs=evaluation.n_jobs
    )
    means = results.groupby("features").accuracy.mean()
    return dg.Output(
        results,
        metadata={
            "dagster/row_count": len(results),
            "accuracy_head": float(means.get("head", np.nan)),
            "accuracy_head_eye": float(means.get("head_eye", np.nan)),
            "seconds": time.perf_counter() - start,
            "repeats": int(results.repeat.nunique()),
            "fps": fps,
            "preset": dg.MetadataValue.json(preset.as_dict()),
        },
    )


@dg.asset(
    io_manager_key="warehouse",
    deps=[loso_folds],
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="All folds: one row per driver, repeat and feature set (accuracy, per-region accuracy, "
    "kept share, decision rates, confusion counts; accuracy over every decision and at other "
    "confidence thresholds).",
)
def loso_results() -> dg.Output:
    eligible = _eligible()
    folds = read_partitions("loso_folds")
    missing = sorted(set(eligible) - set(folds.driver.astype(str)))
    if missing:
        raise FileNotFoundError(
            f"loso_folds missing for eligible drivers {', '.join(missing)}: "
            "materialize those partitions first"
        )
    results = folds[folds.driver.astype(str).isin(eligible)].reset_index(drop=True)
    results["driver"] = results.driver.astype(str)
    # Only accuracies may be undefined (nothing kept); a gap elsewhere is a fold from an older version.
    results = results.reindex(columns=list(RESULT_COLUMNS))
    always = [c for c in RESULT_COLUMNS if not c.startswith("accuracy") or c == "accuracy_all"]
    gaps = results[always].isna()
    if gaps.any().any():
        stale = sorted(results.driver[gaps.any(axis=1)].unique())
        raise ValueError(
            f"loso_folds for {', '.join(stale)} lack columns this version writes "
            f"({', '.join(gaps.columns[gaps.any()])}): written by an older gaze-pipeline; "
            "rematerialize those partitions"
        )
    table = ev.overall(results)
    return dg.Output(
        results,
        metadata={
            "dagster/row_count": len(results),
            "drivers": len(eligible),
            "overall": dg.MetadataValue.md(table.to_markdown(index=False, floatfmt=".3f")),
        },
    )


@dg.asset(
    name="owlness",
    io_manager_key="warehouse",
    deps=[features, driver_roster_asset],
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="Per driver: M = d_h / (d_h + d_p) averaged over its usable frames (paper, equation 1).",
)
def owlness_asset() -> dg.Output:
    df = ev.owlness_table(read_partitions("features"))
    roster = _roster()[["driver", "eligible"]]
    roster["driver"] = roster.driver.astype(str)
    df = df.merge(roster, on="driver", how="left")
    return dg.Output(
        df, metadata={"dagster/row_count": len(df), "preview": dg.MetadataValue.md(df.to_markdown())}
    )


class GroupsConfig(dg.Config):
    """Owlness thresholds: lizard below ``lizard_below``, owl above ``owl_above``, mixed between.
    Unset, each is the population's owlness tercile (the groups are thirds of the drivers)."""

    lizard_below: float | None = None
    owl_above: float | None = None


def _load(name: str) -> pd.DataFrame:
    return pd.read_parquet(warehouse_dir() / f"{name}.parquet")


@dg.asset(
    io_manager_key="warehouse",
    deps=[loso_results, owlness_asset],
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="Owl / mixed / lizard by owlness, with each driver's accuracy increase from eye pose.",
)
def owl_lizard_groups(config: GroupsConfig) -> dg.Output:
    accuracy = ev.per_driver_accuracy(_load("loso_results"))
    # The thresholds used travel with the groups (as columns), so the report draws those.
    per_driver, summary = ev.owl_lizard_groups(
        _load("owlness"), accuracy, config.lizard_below, config.owl_above
    )
    return dg.Output(
        per_driver,
        metadata={"dagster/row_count": len(per_driver), "groups": dg.MetadataValue.md(summary.to_markdown())},
    )


@dg.asset(
    io_manager_key="warehouse",
    deps=[loso_results, owlness_asset, dg.AssetKey("pruning_flags")],
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="Per-driver variables against the accuracy increase: Pearson r and p, ranked by |r|.",
)
def correlation_screen() -> dg.Output:
    accuracy = ev.per_driver_accuracy(_load("loso_results"))
    summaries = ev.driver_summaries(
        read_partitions("features"), read_partitions("pruning_flags"), _load("owlness"), accuracy
    )
    screen = ev.correlation_screen(summaries)
    return dg.Output(
        screen,
        metadata={
            "dagster/row_count": len(screen),
            "top": dg.MetadataValue.md(screen.head(10).to_markdown()),
        },
    )


def _inline_images(markdown: str, folder: Path) -> str:
    """The report's Markdown with its PNGs embedded, for the Dagster UI."""

    def embed(m: re.Match) -> str:
        data = base64.b64encode((folder / m.group(2)).read_bytes()).decode()
        return f"![{m.group(1)}](data:image/png;base64,{data})"

    return re.sub(r"!\[([^\]]*)\]\(([^)]+\.png)\)", embed, markdown)


@dg.asset(
    deps=[loso_results, owl_lizard_groups, correlation_screen],
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="Markdown report with figures, written to <warehouse>/gaze_report/report.md.",
)
def gaze_report(evaluation: EvaluationSettings) -> dg.MaterializeResult:
    results = _load("loso_results")
    groups = _load("owl_lizard_groups")
    accuracy = ev.per_driver_accuracy(results)
    thresholds = (float(groups.lizard_below.iloc[0]), float(groups.owl_above.iloc[0]))
    _, summary = ev.owl_lizard_groups(_load("owlness"), accuracy, *thresholds)
    folder = warehouse_dir() / "gaze_report"
    path = write_report(
        folder,
        results,
        accuracy,
        groups,
        summary,
        _load("correlation_screen"),
        thresholds,
        evaluation.resolve().as_dict(),
    )
    table = ev.overall(results).set_index("features")
    return dg.MaterializeResult(
        metadata={
            "path": dg.MetadataValue.path(str(path)),
            "accuracy_head": float(table.loc["head", "accuracy"]),
            "accuracy_head_eye": float(table.loc["head_eye", "accuracy"]),
            "report": dg.MetadataValue.md(_inline_images(path.read_text(), folder)),
        }
    )


@dg.asset(
    deps=[features, driver_roster_asset],
    group_name="evaluation",
    automation_condition=NIGHTLY,
    description="The deployable forest (head + eye features) trained on every eligible driver, as "
    "<warehouse>/gaze_model/model.joblib.",
)
def gaze_model(evaluation: EvaluationSettings) -> dg.MaterializeResult:
    preset = evaluation.resolve()
    forest, frames = train_on_drivers(read_partitions("features"), _eligible(), preset, salt=1)
    path = warehouse_dir() / "gaze_model" / "model.joblib"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(".model.joblib.tmp")
    # xz-compressed: a 2000-tree forest's node arrays shrink about 8x (joblib.load reads it as is).
    joblib.dump({"forest": forest, "features": HEAD_EYE, "preset": preset.as_dict()}, tmp, compress=("xz", 3))
    os.replace(tmp, path)
    return dg.MaterializeResult(
        metadata={
            "path": dg.MetadataValue.path(str(path)),
            "training_frames": frames,
            "megabytes": path.stat().st_size / 1e6,
        }
    )


@dg.asset(
    io_manager_key="warehouse",
    partitions_def=drivers_partitions,
    deps=[features, driver_roster_asset],
    group_name="evaluation",
    description="What a deployed system outputs for this driver: region and confidence per usable frame, "
    "from a forest (head + eye) trained on every other eligible driver.",
)
def gaze_decisions(context: dg.AssetExecutionContext, evaluation: EvaluationSettings) -> dg.Output:
    driver = check_driver_id(context.partition_key)
    preset = evaluation.resolve()
    data = read_partitions("features")
    data["driver"] = data.driver.astype(str)
    mine = data[data.driver == driver]
    others = [d for d in _eligible() if d != driver]
    classes, proba = votes_on_drivers(data, others, mine[HEAD_EYE].to_numpy(), preset, salt=2)
    d = decide_proba(classes, proba, preset.confidence_threshold)
    out = pd.DataFrame(
        {
            "frame": mine.frame.to_numpy(),
            "timestamp_s": mine.timestamp_s.to_numpy(),
            "region": d.region.astype(str),
            "confidence": d.confidence,
            "kept": d.kept,
            "true_region": mine.region.to_numpy(dtype=object, na_value=None),
        }
    )
    kept = out[out.kept & out.true_region.notna()]
    return dg.Output(
        out,
        metadata={
            "dagster/row_count": len(out),
            "kept_share": float(out.kept.mean()) if len(out) else 0.0,
            "accuracy_kept": float((kept.region == kept.true_region).mean()) if len(kept) else float("nan"),
        },
    )
