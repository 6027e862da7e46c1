"""The report's figures, after the paper's "Results" figures, and the glance timeline."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no screen: render to files
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from gaze_pipeline.evaluation import GROUPS, confusion, regions_of  # noqa: E402
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme, is_default  # noqa: E402
from gaze_pipeline.warehouse.atomic import write_atomic  # noqa: E402

LABEL = {"head": "head pose", "head_eye": "head + eye pose"}

#: What an undefined number shows in the report's tables (an accuracy with no decision kept, a group
#: without drivers).
BLANK = "—"


def percent(value: float, digits: int = 1) -> str:
    return BLANK if pd.isna(value) else f"{value:.{digits}%}"


#: One colour per region (colour-blind-safe Okabe-Ito palette), road in grey.
REGION_COLOURS = {
    "road": "#999999", "center_stack": "#E69F00", "instrument_cluster": "#56B4E9",
    "rearview_mirror": "#009E73", "left": "#0072B2", "right": "#D55E00",
}  # fmt: skip
#: The rest of the Okabe-Ito palette, then matplotlib's tab20, for the regions of another scheme.
SPARE_COLOURS = ("#CC79A7", "#F0E442", "#000000") + tuple(
    matplotlib.colors.to_hex(c) for c in matplotlib.colormaps["tab20"].colors
)


def region_colours(scheme: CodingScheme = DEFAULT_SCHEME) -> dict[str, str]:
    """A colour per region of ``scheme``, in its order: the paper's own (:data:`REGION_COLOURS`);
    under another scheme a region named as one of the paper's keeps its colour, the first on-road
    region is grey like the paper's road, and the others take the colours left, in order."""
    if is_default(scheme):
        return dict(REGION_COLOURS)
    out = {r: REGION_COLOURS[r] for r in scheme.regions if r in REGION_COLOURS}
    out.setdefault(scheme.on_road[0], REGION_COLOURS["road"])
    spare = [c for c in (*REGION_COLOURS.values(), *SPARE_COLOURS) if c not in out.values()]
    for r in scheme.regions:
        if r not in out:
            out[r] = spare.pop(0)
    return {r: out[r] for r in scheme.regions}


def glance_timeline_figure(
    drives: dict[str, dict[str, pd.DataFrame]],
    seconds: float | None = None,
    scheme: CodingScheme = DEFAULT_SCHEME,
):
    """Annotated and predicted glances over time, one panel per drive, one row per glance table.

    Parameters
    ----------
    drives : dict of str to dict of str to DataFrame
        Drive name to ``{row label: glance table}`` (:data:`~gaze_pipeline.glances.GLANCE_COLUMNS`),
        drawn top to bottom, e.g. ``{"d001": {"annotated": true, "viterbi": pred, "kept": paper}}``.
    seconds : float, optional
        Show only the first ``seconds`` of each drive.
    scheme : CodingScheme, default the paper's
        The coding scheme of the glances' regions (their colours, :func:`region_colours`).

    Returns
    -------
    matplotlib.figure.Figure
        Save it with ``fig.savefig(path)``.
    """
    palette = region_colours(scheme)
    rows = max((len(v) for v in drives.values()), default=1)
    fig, axes = plt.subplots(
        len(drives), 1, figsize=(11, 0.45 * rows * len(drives) + 1.2), squeeze=False, sharex=True
    )
    for ax, (name, tables) in zip(axes[:, 0], drives.items()):
        for y, g in enumerate(tables.values()):
            spans = [(s, d) for s, d in zip(g.start_s, g.duration_s)]
            colours = [palette[r] for r in g.region]
            ax.broken_barh(spans, (y - 0.4, 0.8), facecolors=colours, edgecolor="none")
        ax.set_yticks(range(len(tables)), list(tables), fontsize=8)
        ax.set_ylim(len(tables) - 0.5, -0.5)
        ax.set_title(name, fontsize=9, loc="left")
        if seconds is not None:
            ax.set_xlim(0, seconds)
    axes[-1, 0].set_xlabel("time, s")
    fig.legend(
        handles=[Patch(color=c, label=r.replace("_", " ")) for r, c in palette.items()],
        loc="lower center",
        ncol=len(palette) if len(palette) <= 8 else (len(palette) + 1) // 2,
        fontsize=8,
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig


def save_figure(fig: plt.Figure, path: Path) -> None:
    # "tight" crops to what was drawn, labels included, however many drivers the axes hold. Through a
    # temporary file: a killed run leaves the previous figure, never a truncated one.
    write_atomic(
        path, lambda tmp: fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight", pad_inches=0.1)
    )
    plt.close(fig)


def _short(region: str) -> str:
    """A region's name on a figure's axis: its words, one to a line (the paper's as they always were)."""
    return region.replace("_", "\n").replace(" ", "\n")


def confusion_figure(results: pd.DataFrame, path: Path) -> None:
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
    save_figure(fig, path)


def region_increase_figure(table: pd.DataFrame, path: Path) -> None:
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
    save_figure(fig, path)


def per_driver_figure(acc: pd.DataFrame, path: Path) -> None:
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
        ax.set_title(f"{LABEL[fs]}: mean {percent(acc[f'accuracy_{fs}'].mean())}")
        ax.set_ylim(0, top + 3)
    axes[0].set_ylabel("accuracy (%), error bars: std over repeats")
    save_figure(fig, path)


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
    save_figure(fig, path)


def tradeoff_figure(tradeoff: pd.DataFrame, threshold: float, path: Path) -> None:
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
    save_figure(fig, path)


def group_figure(summary: pd.DataFrame, path: Path) -> None:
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
    save_figure(fig, path)
