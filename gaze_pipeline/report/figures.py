"""Figures beside the report's own: the glance timeline."""

import matplotlib

matplotlib.use("Agg")  # no screen: render to files
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme, is_default  # noqa: E402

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
