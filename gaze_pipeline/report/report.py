"""The gaze report: Markdown with PNG figures, after the paper's "Results" figures."""

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from gaze_pipeline.evaluation import (
    confidence_tradeoff,
    overall,
    owlness_increase_correlation,
)
from gaze_pipeline.learning.stopping import table_precision
from gaze_pipeline.report.figures import (
    BLANK,
    confusion_figure,
    glance_timeline_figure,
    group_figure,
    owlness_figure,
    per_driver_figure,
    percent,
    region_increase_figure,
    save_figure,
    tradeoff_figure,
)
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme, is_default
from gaze_pipeline.warehouse.atomic import write_atomic

#: The regions whose glance recall the report's glance table shows under the paper's scheme (under
#: another, every region's).
PAPER_RECALLS = ("road", "rearview_mirror")


def markdown_table(df: pd.DataFrame, floatfmt: str = ".3f") -> str:
    """``df`` (without its index) as a Markdown table: floats with ``floatfmt``, missing values as
    :data:`BLANK`, numbers right-aligned."""
    cells = df.astype(object)
    for column in df.columns:
        values = df[column]
        if pd.api.types.is_float_dtype(values):
            cells[column] = [BLANK if pd.isna(v) else format(v, floatfmt) for v in values]
        else:
            cells[column] = [BLANK if pd.api.types.is_scalar(v) and pd.isna(v) else v for v in values]
    align = ["right" if pd.api.types.is_numeric_dtype(df[c]) else "left" for c in df.columns]
    return cells.to_markdown(index=False, disable_numparse=True, colalign=align)


def _tradeoff_table(tradeoff: pd.DataFrame) -> str:
    drivers = int(tradeoff.drivers.max())

    def accuracy(row: pd.Series, fs: str) -> str:
        n = int(row[("drivers", fs)])
        if n == 0:
            return "none kept"
        return percent(row[("accuracy", fs)]) + (f" ({n} of {drivers} drivers)" if n < drivers else "")

    t = tradeoff.pivot(index="threshold", columns="features")
    lines = [
        "| confidence | head: kept | head: accuracy | head + eye: kept | head + eye: accuracy |",
        "| --- | --- | --- | --- | --- |",
    ]
    for threshold, row in t.iterrows():
        name = "every decision" if threshold == 1 else f"> {threshold:g}"
        lines.append(
            f"| {name} | {percent(row[('kept_share', 'head')])} | {accuracy(row, 'head')} "
            f"| {percent(row[('kept_share', 'head_eye')])} | {accuracy(row, 'head_eye')} |"
        )
    return "\n".join(lines)


@dataclass(frozen=True)
class ReportInputs:
    """What the report is written from, and what it derives from them once.

    Attributes
    ----------
    results : DataFrame
        The LOSO results (:func:`gaze_pipeline.learning.loso_fold` rows of every driver).
    accuracy : DataFrame
        :func:`~gaze_pipeline.evaluation.per_driver_accuracy` of ``results``.
    groups, group_summary : DataFrame
        The two tables of :func:`~gaze_pipeline.evaluation.owl_lizard_groups`.
    screen : DataFrame
        :func:`~gaze_pipeline.evaluation.correlation_screen`.
    thresholds : (float, float)
        The owlness below which a driver is a lizard and above which an owl.
    preset : dict
        The evaluation preset (:meth:`gaze_pipeline.learning.Preset.as_dict`).
    glance_summary : DataFrame, optional
        :func:`~gaze_pipeline.glances.population_summary`; with it the report gains a section on
        glances.
    timelines : dict, optional
        A few drives' glance tables for the timeline figure
        (:func:`~gaze_pipeline.report.figures.glance_timeline_figure`'s ``drives``).
    outside : DataFrame, optional
        The drives outside the evaluation (unannotated, or too few frames): ``driver``, ``why`` and
        :data:`~gaze_pipeline.glances.EYES_OFF_ROAD_COLUMNS`; with rows, the report gains a section
        on them.
    outside_timelines : dict, optional
        Their glance tables for a timeline figure, as ``timelines``.
    vision : dict, optional
        The vision settings the features came from (``front_end``, ``pupil_method``); the report says
        which front end ran.
    scheme : CodingScheme, default the paper's
        The coding scheme the tables were labelled and scored with; the report names it.
    coder_agreement : DataFrame, optional
        :func:`~gaze_pipeline.agreement.coders_and_model` rows of the drives coded twice, with
        ``driver``; with rows, the glance section shows the coders' kappa beside the model's.
    """

    results: pd.DataFrame
    accuracy: pd.DataFrame
    groups: pd.DataFrame
    group_summary: pd.DataFrame
    screen: pd.DataFrame
    thresholds: tuple[float, float]
    preset: dict
    glance_summary: pd.DataFrame | None = None
    timelines: dict | None = None
    outside: pd.DataFrame | None = None
    outside_timelines: dict | None = None
    vision: dict | None = None
    scheme: CodingScheme = DEFAULT_SCHEME
    coder_agreement: pd.DataFrame | None = None

    @cached_property
    def overall(self) -> pd.DataFrame:
        return overall(self.results)

    @cached_property
    def tradeoff(self) -> pd.DataFrame:
        return confidence_tradeoff(self.results)

    @cached_property
    def correlations(self) -> dict[str, tuple[float, list[str]]]:
        """Per increase column, Pearson r with owlness and the drivers left out."""
        return {c: owlness_increase_correlation(self.groups, c) for c in ("increase", "increase_all")}

    @property
    def threshold(self) -> float:
        return float(self.preset["confidence_threshold"])


def _write_figures(inputs: ReportInputs, out: Path) -> None:
    confusion_figure(inputs.results, out / "confusion.png")
    region_increase_figure(inputs.overall, out / "region_increase.png")
    per_driver_figure(inputs.accuracy, out / "per_driver_accuracy.png")
    r = {column: r for column, (r, _) in inputs.correlations.items()}
    owlness_figure(inputs.groups, r, inputs.thresholds, inputs.threshold, out / "owlness_increase.png")
    tradeoff_figure(inputs.tradeoff, inputs.threshold, out / "confidence_tradeoff.png")
    group_figure(inputs.group_summary, out / "groups.png")
    if inputs.timelines:
        save_figure(
            glance_timeline_figure(inputs.timelines, scheme=inputs.scheme), out / "glance_timeline.png"
        )
    if inputs.outside_timelines:
        save_figure(
            glance_timeline_figure(inputs.outside_timelines, scheme=inputs.scheme),
            out / "outside_timeline.png",
        )


#: The paper's figures (its Table 2 and text) beside each row of the accuracy table, on its 6 regions.
PAPER_FIGURES = ("89.2% / 94.6%", "", "7.1%", "2.3 Hz", "1.3 Hz")


def _accuracy_table(t: pd.DataFrame, paper_regions: bool) -> list[str]:
    """The head / head + eye table, with the paper's column when the regions are the paper's: under
    another scheme its figures measure another task (more zones, other boundaries)."""

    def both(column: str) -> tuple[str, str]:
        return percent(t.loc["head", column]), percent(t.loc["head_eye", column])

    def rate(column: str) -> tuple[str, str]:
        return tuple(BLANK if pd.isna(v) else f"{v:.2f} Hz" for v in t.loc[["head", "head_eye"], column])

    rows = [
        ("accuracy (kept decisions)", *both("accuracy")),
        ("accuracy (every decision, none dropped)", *both("accuracy_all")),
        ("share of decisions kept", *both("kept_share")),
        ("confident decisions / s, frames passing detection", *rate("decision_rate_detected_hz")),
        ("confident decisions / s, all frames", *rate("decision_rate_all_hz")),
    ]
    if paper_regions:
        lines = ["| | head pose | head + eye pose | paper |", "| --- | --- | --- | --- |"]
        lines += [f"| {' | '.join(row)} | {paper} |" for row, paper in zip(rows, PAPER_FIGURES)]
        return lines
    lines = ["| | head pose | head + eye pose |", "| --- | --- | --- |"]
    lines += [f"| {' | '.join(row)} |" for row in rows]
    return lines + [
        "",
        "The paper's figures (89.2% / 94.6% kept accuracy, 7.1% kept) are on its 6 regions; this "
        "scheme's regions are another task, so they are not set beside these.",
    ]


def _precision_line(results: pd.DataFrame) -> str:
    """How precise the accuracies are: their standard error from the drivers (another set of drivers
    gives another figure) beside the one from the forests' randomness (more repeats reduce it)."""
    p = table_precision(results)

    def pair(fs: str, score: str) -> str:
        x = p.loc[(fs, score)]
        return "/".join(f"{100 * v:.2f}" if np.isfinite(v) else BLANK for v in (x.drivers_se, x.forests_se))

    return (
        "Standard error from the drivers / from the forests' randomness, in points: kept accuracy "
        f"{pair('head', 'accuracy')} (head pose), {pair('head_eye', 'accuracy')} (head + eye pose); every "
        f"decision {pair('head', 'accuracy_all')}, {pair('head_eye', 'accuracy_all')}. More repeats shrink "
        f"only the second; more drivers, both ({BLANK}: a driver with one repeat gives it none yet)."
    )


def _accuracy_section(inputs: ReportInputs) -> list[str]:
    preset, t = inputs.preset, inputs.overall.set_index("features")
    head_pose = (
        "Head pose is all 68 landmarks, as in the paper."
        if preset.get("eyelids", "head") == "head"
        else "Head pose is the 56 landmarks off the eyes: the eye-contour landmarks 36-47 count with the "
        "eye pose (the paper counts them with the head)."
    )
    normalisation = (
        "Features are normalised as in the paper (normalisation: paper)."
        if preset.get("normalisation", "paper") == "paper"
        else "Beyond the paper, each feature is centred on the driver's own median over its drive "
        "(normalisation: driver_median; no label, no calibration step)."
    )

    vision = inputs.vision or {}
    if vision.get("front_end", "dlib") == "mesh":
        front_end = (
            "Steps 1-3 ran on the mesh front end (beyond the paper: MediaPipe's face mesh tracked from frame "
            "to frame, the 68 points taken from its 468, its iris centres as pupils)."
        )
    else:
        method = vision.get("pupil_method")
        front_end = "Steps 1-3 ran on the dlib front end (the paper's: HOG, dlib's 68-point fit" + (
            f", pupil method {method})." if method else ")."
        )

    repeats = f"{preset['repeats']} repeats"
    if preset.get("stop_se") is not None:
        n = inputs.results.groupby(["driver", "features"]).repeat.nunique()
        until = (
            f"the standard error of its mean accuracy is under {100 * preset['stop_se']:g} points"
            if preset.get("stop_spread") is None
            else f"its standard errors are under {preset['stop_spread']:g} of the spread between drivers of "
            f"each figure of the table it enters, and never need be under {100 * preset['stop_se']:g} points"
        )
        repeats = (
            f"{n.min()}-{n.max()} repeats per driver and feature set (median {n.median():g}; each repeats "
            f"until {until}, from {preset['min_repeats']} to {preset['repeats']})"
        )
    return [
        "# Gaze classification report",
        "",
        f"Coding scheme {inputs.scheme.name!r} (fingerprint {inputs.scheme.fingerprint()}): regions "
        f"{', '.join(inputs.scheme.regions)}; on the road: {', '.join(inputs.scheme.on_road)}.",
        "",
        f"Leave-one-driver-out over {inputs.accuracy.driver.nunique()} eligible drivers, "
        f"{repeats}, random forests of {preset['n_estimators']} trees (depth "
        f"{preset['max_depth']}), confidence threshold {preset['confidence_threshold']:g}. "
        f"{front_end} {head_pose} {normalisation} "
        "Accuracies are means over drivers and repeats of the accuracy of the kept decisions on the "
        "class-balanced test set; the confusion matrices pool every kept decision.",
        "",
        *_accuracy_table(t, is_default(inputs.scheme)),
        "",
        _precision_line(inputs.results),
        "",
        "![confusion matrices](confusion.png)",
        "",
        "![accuracy increase per region](region_increase.png)",
        "",
        "![per-driver accuracy](per_driver_accuracy.png)",
        "",
    ]


def _threshold_section(inputs: ReportInputs) -> list[str]:
    return [
        "## The confidence threshold",
        "",
        "Accuracy of the kept decisions and the share kept at other thresholds, means over drivers "
        "(a driver that kept no decision has no accuracy there, and the count says so). A "
        "higher threshold keeps fewer, surer decisions; for a driver whose head barely moves, the few "
        "head-pose decisions it keeps are the frames where the head did move, so its accuracy over "
        "kept decisions can stay high while the classifier says little about the rest.",
        "",
        _tradeoff_table(inputs.tradeoff),
        "",
        "![confidence trade-off](confidence_tradeoff.png)",
        "",
    ]


def _owl_lizard_section(inputs: ReportInputs) -> list[str]:
    (r_owl, left_out), (r_all, _) = inputs.correlations["increase"], inputs.correlations["increase_all"]
    undefined = (
        f" ({len(inputs.groups) - len(left_out)} drivers; left out, with no confident head-pose or "
        f"head + eye decision in any repeat: {', '.join(left_out)})"
        if left_out
        else ""
    )
    lizard_below, owl_above = inputs.thresholds
    return [
        "## Owl and lizard",
        "",
        f"Pearson r between owlness and the accuracy increase: **{r_owl:.2f}**{undefined}; over every "
        f"decision (none dropped): **{r_all:.2f}**. Groups: lizard below {lizard_below:g}, owl above "
        f"{owl_above:g}.",
        "",
        markdown_table(inputs.group_summary, ".3f"),
        "",
        "![owlness against accuracy increase](owlness_increase.png)",
        "",
        "![groups](groups.png)",
        "",
    ]


def _screen_section(inputs: ReportInputs) -> list[str]:
    return [
        "## What explains the increase (correlation screen, top 10)",
        "",
        markdown_table(inputs.screen.head(10), ".3g"),
        "",
    ]


def _glance_section(inputs: ReportInputs) -> list[str]:
    if inputs.glance_summary is None:
        return []
    recalls = PAPER_RECALLS if is_default(inputs.scheme) else inputs.scheme.regions
    shown = inputs.glance_summary[
        ["method", "drivers", *[f"recall_{r}" for r in recalls], "recall_all", "precision_all",
         "onset_error_abs_s", "duration_error_abs_s", "share_error_points_median", "share_within",
         "kappa_median"]
    ]  # fmt: skip
    return [
        "## Glances (beyond the paper)",
        "",
        "Per-frame decisions segmented into glances and scored against the annotated glances: a "
        "predicted glance matches a true one of the same region when their common frames cover at "
        "least half of each; recall and precision count glances of at least 0.5 s, pooled over "
        "drives. `kept` is the paper's kept decisions alone, `all` every decision, `hold` the last "
        "confident decision held, `viterbi` a hidden Markov model over the forest's probabilities "
        "with the transitions of the other drivers' annotations, its likeliest sequence of regions; "
        "`posterior` the same model's likeliest region frame by frame. `share_within` is the share of "
        "drives whose eyes-off-road share is within 5 points of the annotation's. `kappa_median` is the "
        "model as a coder: the median over drives of the per-frame Cohen's kappa between the method's "
        "regions and the annotation's, over the frames the annotation gives a region, every drive's "
        "decisions from a forest that never saw it (leave-one-driver-out).",
        "",
        markdown_table(shown, ".2f"),
        "",
        *(["![glance timelines](glance_timeline.png)", ""] if inputs.timelines else []),
        *_coders_lines(inputs.coder_agreement),
    ]


def _coders_lines(agreement: pd.DataFrame | None) -> list[str]:
    """The drives coded twice: the coders' kappa beside the model's against each coder."""
    if agreement is None or agreement.empty:
        return []
    kappa = agreement.assign(pair=agreement.a + " / " + agreement.b + ", " + agreement.compared)
    # pivot, not pivot_table: a drive whose kappa is undefined (NaN) keeps its row.
    wide = kappa.pivot(index="driver", columns="pair", values="kappa")
    columns = {
        "coder 1 / coder 2, codes": "coders, codes",
        "coder 1 / coder 2, regions": "coders, regions",
        "model / coder 1, regions": "model / coder 1",
        "model / coder 2, regions": "model / coder 2",
    }
    wide = wide.reindex(columns=list(columns)).rename(columns=columns)
    table = pd.concat([wide, wide.median().to_frame("median").T]).rename_axis("driver").reset_index()
    n = agreement.driver.nunique()
    return [
        "### The model beside the coders (drives coded twice)",
        "",
        f"{n} eligible drive{'s' if n != 1 else ''} coded twice. Per-frame Cohen's kappa: the two coders "
        "on their own codes and on the scheme's regions, over the frames either coded; the model "
        "(posterior glances, from a forest that never saw the drive) against each coder on regions, over "
        "the frames that coder gave a region (the model codes every frame). Coder 1 is the coding trained "
        "on and scored against; a dash is a kappa no frame defines.",
        "",
        markdown_table(table, ".3f"),
        "",
    ]


def _outside_section(inputs: ReportInputs) -> list[str]:
    if inputs.outside is None or inputs.outside.empty:
        return []
    t = inputs.outside
    table = pd.DataFrame(
        {
            "driver": t.driver.astype(str),
            "why not evaluated": t.why,
            "in glances, s": t.coded_s,
            "eyes off road": [percent(v) for v in t.eyes_off_road_share],
            "eyes off road, s": t.eyes_off_road_s,
            "off-road glances": t.off_road_glances,
            "over 2 s": t.long_off_road_glances,
            "longest, s": t.longest_off_road_s,
        }
    )
    return [
        "## Drives outside the evaluation: gaze from the model",
        "",
        "These drives are neither trained on nor scored (no `glances.csv`, or too few usable frames per "
        "region): their decisions come from the forest of every eligible driver (the deployable "
        "`gaze_model`), their glances from posterior decoding with the annotated drives' glance "
        "transitions. Eyes off road is the time in glances to any region but the road, as a share of "
        "the time in glances; \"over 2 s\" counts off-road glances longer than 2 s (NHTSA's limit). The "
        "accuracy these figures can be trusted to is the evaluation's above, on drivers the forest "
        "never saw.",
        "",
        markdown_table(table, ".1f"),
        "",
        *(["![glances of the drives outside the evaluation](outside_timeline.png)", ""]
          if inputs.outside_timelines else []),
    ]  # fmt: skip


def write_report(out_dir: str | Path, inputs: ReportInputs) -> Path:
    """Write ``report.md`` and its figures into ``out_dir``, each file through a temporary file and a
    rename, the Markdown last; returns the Markdown's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _write_figures(inputs, out)
    sections = (
        _accuracy_section, _threshold_section, _owl_lizard_section, _screen_section, _glance_section,
        _outside_section,
    )  # fmt: skip
    path = out / "report.md"
    text = "\n".join(line for section in sections for line in section(inputs))
    write_atomic(path, lambda tmp: tmp.write_text(text))
    return path
