"""The gaze report: Markdown with PNG figures, after the paper's "Results" figures."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no screen: render to files
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .evaluation import (  # noqa: E402
    GROUPS,
    confidence_tradeoff,
    confusion,
    overall,
    owlness_increase_correlation,
)
from .glances import REGIONS  # noqa: E402

LABEL = {"head": "head pose", "head_eye": "head + eye pose"}
SHORT = {"road": "road", "center_stack": "center\nstack", "instrument_cluster": "instrument\ncluster",
         "rearview_mirror": "rearview\nmirror", "left": "left", "right": "right"}  # fmt: skip


def _save(fig: plt.Figure, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _confusion_figure(results: pd.DataFrame, path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    for ax, fs in zip(axes, ("head", "head_eye")):
        m = confusion(results, fs).to_numpy(float)
        share = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
        for i in range(len(REGIONS)):
            for j in range(len(REGIONS)):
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
        ax.set_title(f"{LABEL[fs]}: {acc:.1%} of all kept decisions (pooled)", fontsize=10)
        ax.set_xticks(range(6), [SHORT[r] for r in REGIONS], fontsize=8)
        ax.set_yticks(range(6), [SHORT[r] for r in REGIONS], fontsize=8)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
    _save(fig, path)


def _region_increase_figure(table: pd.DataFrame, path: Path) -> None:
    head, both = table.set_index("features").loc["head"], table.set_index("features").loc["head_eye"]
    inc = [both[f"accuracy_{r}"] - head[f"accuracy_{r}"] for r in REGIONS]
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.bar(range(6), np.array(inc) * 100, color=["#4c72b0" if v >= 0 else "#c44e52" for v in inc])
    ax.axhline(0, color="black", lw=0.8)
    ax.set_xticks(range(6), [SHORT[r] for r in REGIONS], fontsize=8)
    ax.set_ylabel("accuracy increase (points)")
    ax.set_title("Increase in accuracy per region from adding eye pose")
    _save(fig, path)


def _per_driver_figure(acc: pd.DataFrame, path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), sharey=True)
    for ax, fs in zip(axes, ("head", "head_eye")):
        d = acc.sort_values(f"accuracy_{fs}")
        ax.bar(
            range(len(d)),
            d[f"accuracy_{fs}"] * 100,
            yerr=d[f"std_{fs}"] * 100,
            color="#4c72b0",
            error_kw={"elinewidth": 0.8, "capsize": 2},
        )
        ax.set_xticks(range(len(d)), d.driver, rotation=90, fontsize=6)
        ax.set_title(f"{LABEL[fs]}: mean {acc[f'accuracy_{fs}'].mean():.1%}")
        ax.set_ylim(0, 105)
    axes[0].set_ylabel("accuracy (%), error bars: std over repeats")
    _save(fig, path)


def _owlness_figure(
    groups: pd.DataFrame, r: dict[str, float], thresholds: tuple[float, float], threshold: float, path: Path
) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True, sharey=True)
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
    fig, ax = plt.subplots(figsize=(6.5, 4))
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
    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.bar(
        summary.group,
        summary.increase.fillna(0) * 100,
        yerr=summary.increase_std.fillna(0) * 100,
        color=["#55a868", "#8172b2", "#c44e52"],
        capsize=3,
    )
    for i, n in enumerate(summary.drivers):
        ax.text(i, 0, f"n={n}", ha="center", va="bottom", fontsize=8)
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
        return f"{row[('accuracy', fs)]:.1%}" + (f" ({n} of {drivers} drivers)" if n < drivers else "")

    t = tradeoff.pivot(index="threshold", columns="features")
    lines = [
        "| confidence | head: kept | head: accuracy | head + eye: kept | head + eye: accuracy |",
        "| --- | --- | --- | --- | --- |",
    ]
    for threshold, row in t.iterrows():
        name = "every decision" if threshold == 1 else f"> {threshold:g}"
        lines.append(
            f"| {name} | {row[('kept_share', 'head')]:.1%} | {accuracy(row, 'head')} "
            f"| {row[('kept_share', 'head_eye')]:.1%} | {accuracy(row, 'head_eye')} |"
        )
    return "\n".join(lines)


def write_report(
    out_dir: str | Path,
    results: pd.DataFrame,
    accuracy: pd.DataFrame,
    groups: pd.DataFrame,
    group_summary: pd.DataFrame,
    screen: pd.DataFrame,
    thresholds: tuple[float, float],
    preset: dict,
) -> Path:
    """Write ``report.md`` and its figures into ``out_dir``; returns the Markdown's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = overall(results)
    r_owl, left_out = owlness_increase_correlation(groups)
    r_all, _ = owlness_increase_correlation(groups, "increase_all")
    threshold = float(preset["confidence_threshold"])
    tradeoff = confidence_tradeoff(results)
    undefined = (
        f" ({len(groups) - len(left_out)} drivers; left out, with no confident head-pose or head + eye "
        f"decision in any repeat: {', '.join(left_out)})"
        if left_out
        else ""
    )
    _confusion_figure(results, out / "confusion.png")
    _region_increase_figure(table, out / "region_increase.png")
    _per_driver_figure(accuracy, out / "per_driver_accuracy.png")
    _owlness_figure(
        groups,
        {"increase": r_owl, "increase_all": r_all},
        thresholds,
        threshold,
        out / "owlness_increase.png",
    )
    _tradeoff_figure(tradeoff, threshold, out / "confidence_tradeoff.png")
    _group_figure(group_summary, out / "groups.png")
    t = table.set_index("features")
    head_pose = (
        "Head pose is all 68 landmarks, as in the paper."
        if preset.get("eyelids", "head") == "head"
        else "Head pose is the 56 landmarks off the eyes: the eye-contour landmarks 36-47 count with the "
        "eye pose (the paper counts them with the head)."
    )
    lines = [
        "# Gaze classification report",
        "",
        f"Leave-one-driver-out over {accuracy.driver.nunique()} eligible drivers, "
        f"{preset['repeats']} repeats, random forests of {preset['n_estimators']} trees (depth "
        f"{preset['max_depth']}), confidence threshold {preset['confidence_threshold']:g}. "
        f"{head_pose} "
        "Accuracies are means over drivers and repeats of the accuracy of the kept decisions on the "
        "class-balanced test set; the confusion matrices pool every kept decision.",
        "",
        "| | head pose | head + eye pose | paper |",
        "| --- | --- | --- | --- |",
        f"| accuracy (kept decisions) | {t.loc['head', 'accuracy']:.1%} "
        f"| {t.loc['head_eye', 'accuracy']:.1%} | 89.2% / 94.6% |",
        f"| accuracy (every decision, none dropped) | {t.loc['head', 'accuracy_all']:.1%} "
        f"| {t.loc['head_eye', 'accuracy_all']:.1%} | |",
        f"| share of decisions kept | {t.loc['head', 'kept_share']:.1%} "
        f"| {t.loc['head_eye', 'kept_share']:.1%} | 7.1% |",
        "| confident decisions / s, frames passing detection "
        f"| {t.loc['head', 'decision_rate_detected_hz']:.2f} Hz "
        f"| {t.loc['head_eye', 'decision_rate_detected_hz']:.2f} Hz | 2.3 Hz |",
        f"| confident decisions / s, all frames | {t.loc['head', 'decision_rate_all_hz']:.2f} Hz "
        f"| {t.loc['head_eye', 'decision_rate_all_hz']:.2f} Hz | 1.3 Hz |",
        "",
        "![confusion matrices](confusion.png)",
        "",
        "![accuracy increase per region](region_increase.png)",
        "",
        "![per-driver accuracy](per_driver_accuracy.png)",
        "",
        "## The confidence threshold",
        "",
        "Accuracy of the kept decisions and the share kept at other thresholds, means over drivers "
        "(a driver that kept no decision has no accuracy there, and the count says so). A "
        "higher threshold keeps fewer, surer decisions; for a driver whose head barely moves, the few "
        "head-pose decisions it keeps are the frames where the head did move, so its accuracy over "
        "kept decisions can stay high while the classifier says little about the rest.",
        "",
        _tradeoff_table(tradeoff),
        "",
        "![confidence trade-off](confidence_tradeoff.png)",
        "",
        f"## Owl and lizard\n\nPearson r between owlness and the accuracy increase: **{r_owl:.2f}**"
        f"{undefined}; over every decision (none dropped): **{r_all:.2f}**. "
        f"Groups: lizard below {thresholds[0]:g}, owl above {thresholds[1]:g}.",
        "",
        group_summary.to_markdown(index=False, floatfmt=".3f"),
        "",
        "![owlness against accuracy increase](owlness_increase.png)",
        "",
        "![groups](groups.png)",
        "",
        "## What explains the increase (correlation screen, top 10)",
        "",
        screen.head(10).to_markdown(index=False, floatfmt=".3g"),
        "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
