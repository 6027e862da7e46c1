"""The gaze report: Markdown with PNG figures, after the paper's "Results" figures."""

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no screen: render to files
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from gaze_pipeline.evaluation import (
    GROUPS,
    confidence_tradeoff,
    confusion,
    overall,
    owlness_increase_correlation,
    regions_of,
)
from gaze_pipeline.report.figures import glance_timeline_figure  # noqa: E402
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme, is_default  # noqa: E402
from gaze_pipeline.warehouse.atomic import write_atomic  # noqa: E402

LABEL = {"head": "head pose", "head_eye": "head + eye pose"}
#: The regions whose glance recall the report's glance table shows under the paper's scheme (under
#: another, every region's).
PAPER_RECALLS = ("road", "rearview_mirror")


#: What an undefined number shows in the report's tables (an accuracy with no decision kept, a group
#: without drivers).
BLANK = "—"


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


def _percent(value: float, digits: int = 1) -> str:
    return BLANK if pd.isna(value) else f"{value:.{digits}%}"


def _save(fig: plt.Figure, path: Path) -> None:
    # "tight" crops to what was drawn, labels included, however many drivers the axes hold. Through a
    # temporary file: a killed run leaves the previous figure, never a truncated one.
    write_atomic(
        path, lambda tmp: fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight", pad_inches=0.1)
    )
    plt.close(fig)


def _short(region: str) -> str:
    """A region's name on a figure's axis: its words, one to a line (the paper's as they always were)."""
    return region.replace("_", "\n").replace(" ", "\n")


def _confusion_figure(results: pd.DataFrame, path: Path) -> None:
    regions = regions_of(results)  # the coding scheme's, however many
    k = len(regions)
    size = (11, 4.8) if k <= 6 else (11 + 1.1 * (k - 6), 4.8 + 0.55 * (k - 6))
    fig, axes = plt.subplots(1, 2, figsize=size, layout="constrained")
    for ax, fs in zip(axes, ("head", "head_eye")):
        m = confusion(results, fs).to_numpy(float)
        share = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
        for i in range(k):
            for j in range(k):
                ax.text(
                    j,
                    i,
                    f"{share[i, j]:.0%}",
                    ha="center",
                    va="center",
                    fontsize=8,
                    color="white" if share[i, j] > 0.6 else "black",
                )
        acc = np.trace(m) / max(m.sum(), 1)
        ax.set_title(f"{LABEL[fs]}: {acc:.1%} of kept decisions (pooled, a repeat per driver)", fontsize=10)
        ax.set_xticks(range(k), [_short(r) for r in regions], fontsize=8)
        ax.set_yticks(range(k), [_short(r) for r in regions], fontsize=8)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
    _save(fig, path)


def _region_increase_figure(table: pd.DataFrame, path: Path) -> None:
    regions = regions_of(table)
    head, both = table.set_index("features").loc["head"], table.set_index("features").loc["head_eye"]
    inc = [both[f"accuracy_{r}"] - head[f"accuracy_{r}"] for r in regions]
    fig, ax = plt.subplots(
        figsize=(7 if len(regions) <= 6 else 7 + 0.9 * (len(regions) - 6), 3.6), layout="constrained"
    )
    ax.bar(range(len(regions)), np.array(inc) * 100, color=["#4c72b0" if v >= 0 else "#c44e52" for v in inc])
    ax.axhline(0, color="black", lw=0.8)
    ax.set_xticks(range(len(regions)), [_short(r) for r in regions], fontsize=8)
    ax.set_ylabel("accuracy increase (points)")
    ax.set_title("Increase in accuracy per region from adding eye pose")
    _save(fig, path)


def _per_driver_figure(acc: pd.DataFrame, path: Path) -> None:
    n = len(acc)
    fig, axes = plt.subplots(1, 2, figsize=(max(8.0, 4 + 0.35 * n), 3.8), sharey=True, layout="constrained")
    # Room above the highest error bar, which a fixed 105 % cut off.
    tops = pd.concat([acc[f"accuracy_{fs}"] + acc[f"std_{fs}"] for fs in ("head", "head_eye")])
    top = 100 * max(1.0, float(tops.fillna(0).max()))
    for ax, fs in zip(axes, ("head", "head_eye")):
        d = acc.sort_values(f"accuracy_{fs}", na_position="first")
        x = np.arange(n)
        ax.bar(
            x,
            d[f"accuracy_{fs}"] * 100,
            yerr=d[f"std_{fs}"] * 100,
            color="#4c72b0",
            error_kw={"elinewidth": 0.8, "capsize": 2},
        )
        # A driver without a kept decision has no accuracy: say so where its bar would be.
        for i in np.flatnonzero(d[f"accuracy_{fs}"].isna().to_numpy()):
            ax.text(i, 2, "none kept", rotation=90, ha="center", va="bottom", fontsize=7, color="#555555")
        ax.set_xticks(x, d.driver, rotation=90 if n > 8 else 0, fontsize=8 if n <= 16 else 6)
        ax.set_xlim(-0.6, n - 0.4)
        ax.set_title(f"{LABEL[fs]}: mean {_percent(acc[f'accuracy_{fs}'].mean())}")
        ax.set_ylim(0, top + 3)
    axes[0].set_ylabel("accuracy (%), error bars: std over repeats")
    _save(fig, path)


def owlness_figure(
    groups: pd.DataFrame, r: dict[str, float], thresholds: tuple[float, float], threshold: float, path: Path
) -> None:
    """Owlness against the accuracy increase from eye pose, kept decisions and every decision side by
    side (the paper's per-user correlation figure), written to ``path`` as PNG.

    Parameters
    ----------
    groups : DataFrame
        :func:`~gaze_pipeline.evaluation.owl_lizard_groups`'s ``per_driver``.
    r : dict
        Pearson r per increase column (``increase``, ``increase_all``), for the titles.
    thresholds : (float, float)
        The groups' owlness bounds (lizard below, owl above), drawn as dashed lines.
    threshold : float
        The confidence threshold of the kept decisions, for the left title.
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True, sharey=True, layout="constrained")
    colors = {"lizard": "#55a868", "mixed": "#8172b2", "owl": "#c44e52"}
    for ax, column, what in (
        (axes[0], "increase", f"kept decisions (confidence > {threshold:g})"),
        (axes[1], "increase_all", "every decision"),
    ):
        for g in GROUPS:
            d = groups[groups.group == g]
            ax.scatter(d.owlness, d[column] * 100, label=g, color=colors[g], s=22)
        for t in thresholds:
            ax.axvline(t, color="grey", ls="--", lw=0.8)
        ax.axhline(0, color="black", lw=0.6)
        ax.set_xlabel("owlness M = d_h / (d_h + d_p)")
        ax.set_title(f"{what}: Pearson r = {r[column]:.2f}", fontsize=10)
    axes[0].set_ylabel("accuracy increase from eye pose (points)")
    axes[0].legend()
    _save(fig, path)


def _tradeoff_figure(tradeoff: pd.DataFrame, threshold: float, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6.5, 4), layout="constrained")
    for fs, color in (("head", "#c44e52"), ("head_eye", "#4c72b0")):
        d = tradeoff[tradeoff.features == fs]
        ax.plot(d.kept_share * 100, d.accuracy * 100, "o-", color=color, label=LABEL[fs])
        # One label per distinct point: thresholds that keep the same decisions share it.
        for _, row in d.drop_duplicates(["kept_share", "accuracy"]).iterrows():
            name = "all" if row.threshold == 1 else f">{row.threshold:g}"
            weight = "bold" if row.threshold == threshold else "normal"
            ax.annotate(name, (row.kept_share * 100, row.accuracy * 100), textcoords="offset points",
                        xytext=(4, 4), fontsize=7, fontweight=weight)  # fmt: skip
    ax.set_xscale("log")
    ax.set_xlabel("share of decisions kept (%)")
    ax.set_ylabel("accuracy of the kept decisions (%)")
    ax.set_title("What the confidence threshold trades")
    ax.legend()
    _save(fig, path)


def _group_figure(summary: pd.DataFrame, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(5, 3.6), layout="constrained")
    x = np.arange(len(summary))
    ax.bar(
        x,
        summary.increase.fillna(0) * 100,
        yerr=summary.increase_std.fillna(0) * 100,
        color=["#55a868", "#8172b2", "#c44e52"],
        capsize=3,
    )
    # The group sizes go under the axis, where no bar or error bar can cover them.
    ax.set_xticks(x, [f"{g}\nn = {n}" for g, n in zip(summary.group, summary.drivers)])
    ax.axhline(0, color="black", lw=0.6)
    ax.set_ylabel("mean accuracy increase (points)")
    ax.set_title("Accuracy increase by gaze strategy")
    _save(fig, path)


def _tradeoff_table(tradeoff: pd.DataFrame) -> str:
    drivers = int(tradeoff.drivers.max())

    def accuracy(row: pd.Series, fs: str) -> str:
        n = int(row[("drivers", fs)])
        if n == 0:
            return "none kept"
        return _percent(row[("accuracy", fs)]) + (f" ({n} of {drivers} drivers)" if n < drivers else "")

    t = tradeoff.pivot(index="threshold", columns="features")
    lines = [
        "| confidence | head: kept | head: accuracy | head + eye: kept | head + eye: accuracy |",
        "| --- | --- | --- | --- | --- |",
    ]
    for threshold, row in t.iterrows():
        name = "every decision" if threshold == 1 else f"> {threshold:g}"
        lines.append(
            f"| {name} | {_percent(row[('kept_share', 'head')])} | {accuracy(row, 'head')} "
            f"| {_percent(row[('kept_share', 'head_eye')])} | {accuracy(row, 'head_eye')} |"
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
    _confusion_figure(inputs.results, out / "confusion.png")
    _region_increase_figure(inputs.overall, out / "region_increase.png")
    _per_driver_figure(inputs.accuracy, out / "per_driver_accuracy.png")
    r = {column: r for column, (r, _) in inputs.correlations.items()}
    owlness_figure(inputs.groups, r, inputs.thresholds, inputs.threshold, out / "owlness_increase.png")
    _tradeoff_figure(inputs.tradeoff, inputs.threshold, out / "confidence_tradeoff.png")
    _group_figure(inputs.group_summary, out / "groups.png")
    if inputs.timelines:
        _save(glance_timeline_figure(inputs.timelines, scheme=inputs.scheme), out / "glance_timeline.png")
    if inputs.outside_timelines:
        _save(
            glance_timeline_figure(inputs.outside_timelines, scheme=inputs.scheme),
            out / "outside_timeline.png",
        )


#: The paper's figures (its Table 2 and text) beside each row of the accuracy table, on its 6 regions.
PAPER_FIGURES = ("89.2% / 94.6%", "", "7.1%", "2.3 Hz", "1.3 Hz")


def _accuracy_table(t: pd.DataFrame, paper_regions: bool) -> list[str]:
    """The head / head + eye table, with the paper's column when the regions are the paper's: under
    another scheme its figures measure another task (more zones, other boundaries)."""

    def percent(column: str) -> tuple[str, str]:
        return _percent(t.loc["head", column]), _percent(t.loc["head_eye", column])

    def rate(column: str) -> tuple[str, str]:
        return tuple(BLANK if pd.isna(v) else f"{v:.2f} Hz" for v in t.loc[["head", "head_eye"], column])

    rows = [
        ("accuracy (kept decisions)", *percent("accuracy")),
        ("accuracy (every decision, none dropped)", *percent("accuracy_all")),
        ("share of decisions kept", *percent("kept_share")),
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
        repeats = (
            f"{n.min()}-{n.max()} repeats per driver and feature set (median {n.median():g}; each repeats "
            f"until the standard error of its mean accuracy is under {100 * preset['stop_se']:g} points, "
            f"from {preset['min_repeats']} to {preset['repeats']})"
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
            "eyes off road": [_percent(v) for v in t.eyes_off_road_share],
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
