"""The analysts' per-drive glance metrics (NHTSA's vocabulary: eyes-off-road time, long off-road
glances), side by side for annotated and predicted glances, and their summary over a population."""

import numpy as np
import pandas as pd

from gaze_pipeline.agreement import cohen_kappa, paired_frames
from gaze_pipeline.annotations import REGIONS
from gaze_pipeline.glances.hmm import METHODS
from gaze_pipeline.glances.matching import SCORE_COLUMNS, glance_scores
from gaze_pipeline.glances.segmentation import region_codes
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme

#: Regions whose glances count as eyes off the road: every region but the forward road scene,
#: mirrors included (NHTSA's eyes-off-road time counts every glance away from the forward road).
OFF_ROAD = DEFAULT_SCHEME.off_road

#: NHTSA's limit on a single off-road glance, seconds.
LONG_GLANCE_S = 2.0


def drive_metrics(
    glances: pd.DataFrame, max_gap_s: float = 0.5, scheme: CodingScheme = DEFAULT_SCHEME
) -> dict[str, float]:
    """The glance metrics distraction studies report, for one drive.

    Parameters
    ----------
    glances : DataFrame
        One drive's glances (:data:`~gaze_pipeline.glances.GLANCE_COLUMNS`), predicted or annotated.
    max_gap_s : float, default 0.5
        Two consecutive glances count as a transition when at most this much time without a region
        separates them (an uncodable spell, or frames the method leaves empty).
    scheme : CodingScheme, default the paper's
        The coding scheme: its regions, and which of them are off the road.

    Returns
    -------
    dict of str to float
        ``coded_s`` (time in glances), ``eyes_off_road_s`` (time in glances to the scheme's
        off-road regions, :data:`OFF_ROAD` in the paper's),
        ``eyes_off_road_share`` (of ``coded_s``), ``off_road_glances``, ``long_off_road_glances``
        (off-road glances over :data:`LONG_GLANCE_S`), ``longest_off_road_s`` (0 with none);
        per region ``glances_<r>``, ``mean_duration_<r>_s`` and ``p85_duration_<r>_s`` (85th
        percentile, linear interpolation; NaN without glances); per ordered pair of regions
        ``transitions_<from>__<to>``.
    """
    region = glances.region.to_numpy(object)
    dur = glances.duration_s.to_numpy(float)
    off = np.isin(region, scheme.off_road)
    coded = float(dur.sum())
    out = {
        "coded_s": coded,
        "eyes_off_road_s": float(dur[off].sum()),
        "eyes_off_road_share": float(dur[off].sum() / coded) if coded > 0 else np.nan,
        "off_road_glances": int(off.sum()),
        "long_off_road_glances": int((off & (dur > LONG_GLANCE_S + 1e-9)).sum()),
        "longest_off_road_s": float(dur[off].max()) if off.any() else 0.0,
    }
    regions = scheme.regions
    for r in regions:
        d = dur[region == r]
        out[f"glances_{r}"] = int(len(d))
        out[f"mean_duration_{r}_s"] = float(d.mean()) if len(d) else np.nan
        out[f"p85_duration_{r}_s"] = float(np.percentile(d, 85)) if len(d) else np.nan
    codes = region_codes(region, regions)
    gap = glances.start_s.to_numpy(float)[1:] - glances.end_s.to_numpy(float)[:-1]
    step = gap <= max_gap_s + 1e-9
    k = len(regions)
    trans = np.zeros((k, k), dtype=np.int64)
    np.add.at(trans, (codes[:-1][step], codes[1:][step]), 1)
    for i, a in enumerate(regions):
        for j, b in enumerate(regions):
            if i != j:
                out[f"transitions_{a}__{b}"] = int(trans[i, j])
    return out


def metrics_side_by_side(
    predicted: pd.DataFrame, true: pd.DataFrame, max_gap_s: float = 0.5, scheme: CodingScheme = DEFAULT_SCHEME
) -> pd.DataFrame:
    """:func:`drive_metrics` of a drive's predicted and annotated glances (under ``scheme``).

    Returns
    -------
    DataFrame
        ``metric``, ``annotated``, ``predicted``, ``difference`` (predicted - annotated), one row
        per metric in the order of :func:`drive_metrics`.
    """
    a, p = drive_metrics(true, max_gap_s, scheme), drive_metrics(predicted, max_gap_s, scheme)
    out = pd.DataFrame({"metric": list(a), "annotated": [float(a[m]) for m in a]})
    out["predicted"] = [float(p[m]) for m in a]
    out["difference"] = out.predicted - out.annotated
    return out


#: The scores of :func:`glance_scores` that are undefined on an unannotated drive (its counts of
#: true and matched glances are 0, which is so, and stay integers for every partition alike).
COMPARED_SCORES = ["recall", "precision"] + [c for c in SCORE_COLUMNS if c.endswith("_s")]


def frame_kappa(predicted: pd.DataFrame, true: pd.DataFrame) -> float:
    """Per-frame Cohen's kappa of one method's glances against the annotated ones (glance tables
    with ``start_frame``, ``end_frame``, exclusive, and ``region``): the model as a coder, by
    :mod:`gaze_pipeline.agreement`'s rules, over the frames the annotation gives a region (as the
    forest's accuracy; a frame the model leaves out is uncoded there)."""
    n = int(max([*predicted.end_frame, *true.end_frame], default=0))
    codes = []
    for table in (predicted, true):
        frames = np.full(n, None, dtype=object)
        for region, s, e in zip(table.region, table.start_frame, table.end_frame):
            frames[int(s) : int(e)] = region
        codes.append(frames)
    return cohen_kappa(*paired_frames(*codes, frames="b"))


def drive_glance_tables(
    glances: pd.DataFrame,
    max_gap_s: float = 0.5,
    annotated: bool = True,
    scheme: CodingScheme = DEFAULT_SCHEME,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Scores and analysts' metrics of every method of a :func:`~gaze_pipeline.glances.drive_glances` table.

    Parameters
    ----------
    glances : DataFrame
    max_gap_s : float, default 0.5
        See :func:`drive_metrics`.
    annotated : bool, default True
        False for a drive nobody annotated: what compares with the annotation (recall, precision,
        onset and duration errors; the metrics' ``annotated`` and ``difference``) is NaN, not zero.
    scheme : CodingScheme, default the paper's
        The coding scheme the glances' regions are of.

    Returns
    -------
    (scores, metrics) : DataFrame, DataFrame
        ``scores``: ``method``, the columns of :func:`glance_scores`, one row per method and region,
        and ``kappa`` (:func:`frame_kappa`, on the ``all`` rows); ``metrics``: ``method`` and the
        columns of :func:`metrics_side_by_side`.
    """
    true = glances[glances.source == "annotated"].reset_index(drop=True)
    scores, metrics = [], []
    for method in METHODS:
        pred = glances[glances.source == method].reset_index(drop=True)
        scores.append(glance_scores(pred, true, regions=scheme.regions).assign(method=method))
        metrics.append(metrics_side_by_side(pred, true, max_gap_s, scheme).assign(method=method))
    scores, metrics = pd.concat(scores, ignore_index=True), pd.concat(metrics, ignore_index=True)
    kappa = {m: frame_kappa(glances[glances.source == m], true) for m in METHODS} if annotated else {}
    scores["kappa"] = np.where(scores.region == "all", scores.method.map(kappa).astype(float), np.nan)
    if not annotated:
        scores[COMPARED_SCORES] = np.nan
        metrics[["annotated", "difference"]] = np.nan
    return (
        scores.reindex(columns=["method", *SCORE_COLUMNS, "kappa"]),
        metrics.reindex(columns=["method", "metric", "annotated", "predicted", "difference"]),
    )


def population_summary(
    scores: pd.DataFrame,
    metrics: pd.DataFrame,
    within_points: float = 5.0,
    regions: tuple[str, ...] = REGIONS,
) -> pd.DataFrame:
    """Per method, the glance figures of many drives (issue 15's targets among them).

    Parameters
    ----------
    scores, metrics : DataFrame
        :func:`drive_glance_tables`' two tables of every drive, each with a ``driver`` column.
    within_points : float, default 5
        A drive's predicted eyes-off-road share is "within" when it is this many percentage points
        or fewer from the annotation's.
    regions : tuple of str, default the paper's 6
        The coding scheme's regions (a ``recall_<region>`` column each).

    Returns
    -------
    DataFrame
        One row per method of :data:`METHODS`: ``drivers``; ``recall_<region>`` and ``recall_all``,
        pooled over drives (recalled true glances of at least 0.5 s over all such glances), and
        ``precision_all`` likewise; ``onset_error_abs_s`` and ``duration_error_abs_s``, the median
        over drives of each drive's median absolute error; ``share_error_points_median``, the
        median over drives of |predicted - annotated| eyes-off-road share, points; and
        ``share_within`` (the fraction of drives within ``within_points``); ``kappa_median``, the
        median over drives of the per-frame kappa against the annotation (:func:`frame_kappa`).
    """
    rows = []
    for method in METHODS:
        s = scores[scores.method == method]
        m = metrics[(metrics.method == method) & (metrics.metric == "eyes_off_road_share")]
        row = {"method": method, "drivers": int(s.driver.nunique())}
        for region in (*regions, "all"):
            r = s[s.region == region]
            row[f"recall_{region}"] = (
                r.recalled.sum() / r.true_glances.sum() if r.true_glances.sum() else np.nan
            )
        every = s[s.region == "all"]
        row["precision_all"] = (
            every.precise.sum() / every.predicted_glances.sum() if every.predicted_glances.sum() else np.nan
        )
        row["onset_error_abs_s"] = float(every.onset_error_abs_median_s.median())
        row["duration_error_abs_s"] = float(every.duration_error_abs_median_s.median())
        error = (m.predicted - m.annotated).abs().to_numpy(float) * 100
        error = error[np.isfinite(error)]
        row["share_error_points_median"] = float(np.median(error)) if len(error) else np.nan
        row["share_within"] = float((error <= within_points + 1e-9).mean()) if len(error) else np.nan
        row["kappa_median"] = float(every.kappa.median()) if "kappa" in every else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


#: The columns of :func:`eyes_off_road_table` after ``driver``.
EYES_OFF_ROAD_COLUMNS = [
    "coded_s", "eyes_off_road_share", "eyes_off_road_s", "off_road_glances", "long_off_road_glances",
    "longest_off_road_s",
]  # fmt: skip


def describe_eyes_off_road(m) -> str:
    """One line for a person: ``m`` holds :data:`EYES_OFF_ROAD_COLUMNS` (a :func:`drive_metrics`
    dict, or a row of :func:`eyes_off_road_table`)."""
    if not m["coded_s"] > 0:
        return "eyes off road: no glance (no frame with a face and both pupils)"
    return (
        f"eyes off road: {m['eyes_off_road_share']:.1%} of {m['coded_s']:.1f} s in glances "
        f"({m['eyes_off_road_s']:.1f} s); {int(m['long_off_road_glances'])} off-road glance(s) over "
        f"{LONG_GLANCE_S:g} s, the longest {m['longest_off_road_s']:.1f} s"
    )


def eyes_off_road_table(metrics: pd.DataFrame, method: str = "posterior") -> pd.DataFrame:
    """Per drive, the predicted eyes-off-road figures of one temporal model.

    Parameters
    ----------
    metrics : DataFrame
        :func:`drive_glance_tables`' metrics of several drives, with a ``driver`` column.
    method : str, default "posterior"
        One of :data:`~gaze_pipeline.glances.METHODS`.

    Returns
    -------
    DataFrame
        ``driver`` and :data:`EYES_OFF_ROAD_COLUMNS` (seconds, a share of ``coded_s``, counts), one
        row per drive, sorted by driver.
    """
    m = metrics[(metrics.method == method) & metrics.metric.isin(EYES_OFF_ROAD_COLUMNS)]
    wide = m.pivot(index="driver", columns="metric", values="predicted")
    wide = wide.reindex(columns=EYES_OFF_ROAD_COLUMNS)
    for c in ("off_road_glances", "long_off_road_glances"):
        wide[c] = wide[c].astype(np.int64)
    return wide.sort_index().reset_index().rename_axis(columns=None)
