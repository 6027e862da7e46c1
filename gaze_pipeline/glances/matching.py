"""Glance-level scores: predicted glances paired one to one with annotated ones, recall, precision,
onset and duration errors per region, and the frame-level confusion of glances."""

import numpy as np
import pandas as pd

from gaze_pipeline.annotations import REGIONS
from gaze_pipeline.glances.segmentation import region_codes


def match_glances(predicted: pd.DataFrame, true: pd.DataFrame, min_overlap: float = 0.5) -> pd.DataFrame:
    """Pair predicted glances with annotated ones, one to one.

    A predicted glance P matches a true glance T when both have the same region and their common
    frames cover at least ``min_overlap`` of each: ``|P ∩ T| >= min_overlap * max(|P|, |T|)``, in
    frames. With ``min_overlap >= 0.5`` a glance can meet this with at most one glance of the other
    side (two disjoint glances cannot each hold more than half of it), up to exact halves, which
    go to the larger overlap, then the earlier glance.

    Returns
    -------
    DataFrame
        One row per matched pair: ``predicted`` and ``true`` (row positions in the inputs),
        ``region``, ``overlap_s``, ``onset_error_s`` (predicted start minus true start) and
        ``duration_error_s`` (predicted duration minus true duration).
    """
    cols = ["predicted", "true", "region", "overlap_s", "onset_error_s", "duration_error_s"]
    if predicted.empty or true.empty:
        return pd.DataFrame(columns=cols)
    ps, pe = predicted.start_frame.to_numpy()[:, None], predicted.end_frame.to_numpy()[:, None]
    ts, te = true.start_frame.to_numpy()[None, :], true.end_frame.to_numpy()[None, :]
    inter = np.clip(np.minimum(pe, te) - np.maximum(ps, ts), 0, None)
    same = predicted.region.to_numpy()[:, None] == true.region.to_numpy()[None, :]
    ok = same & (inter > 0) & (inter >= min_overlap * np.maximum(pe - ps, te - ts))
    i, j = np.nonzero(ok)
    order = np.lexsort((j, i, -inter[i, j]))  # larger overlaps first
    used_p, used_t, pairs = set(), set(), []
    for a, b in zip(i[order], j[order]):  # at most a few candidate pairs per glance
        if a not in used_p and b not in used_t:
            used_p.add(a)
            used_t.add(b)
            pairs.append((a, b))
    pairs.sort()
    a = np.array([p for p, _ in pairs], dtype=np.int64)
    b = np.array([t for _, t in pairs], dtype=np.int64)
    p, t = predicted.iloc[a], true.iloc[b]
    return pd.DataFrame(
        {
            "predicted": a,
            "true": b,
            "region": t.region.to_numpy(),
            "overlap_s": inter[a, b] * (t.duration_s.to_numpy() / (te[0, b] - ts[0, b])),
            "onset_error_s": p.start_s.to_numpy() - t.start_s.to_numpy(),
            "duration_error_s": p.duration_s.to_numpy() - t.duration_s.to_numpy(),
        },
        columns=cols,
    )


SCORE_COLUMNS = (
    "region", "true_glances", "predicted_glances", "recalled", "precise", "recall", "precision",
    "onset_error_median_s", "onset_error_abs_median_s", "duration_error_median_s",
    "duration_error_abs_median_s",
)  # fmt: skip


def glance_scores(
    predicted: pd.DataFrame,
    true: pd.DataFrame,
    min_duration_s: float = 0.5,
    min_overlap: float = 0.5,
    regions: tuple[str, ...] = REGIONS,
) -> pd.DataFrame:
    """Glance detection precision and recall, onset and duration errors, per region and overall.

    Parameters
    ----------
    predicted, true : DataFrame
        Glance tables (:data:`~gaze_pipeline.glances.GLANCE_COLUMNS`) of one drive.
    min_duration_s : float, default 0.5
        Recall counts the true glances at least this long, precision the predicted glances at least
        this long; either may match a glance of any length on the other side.
    min_overlap : float, default 0.5
        See :func:`match_glances`.
    regions : tuple of str, default the paper's 6
        The coding scheme's regions, in order.

    Returns
    -------
    DataFrame
        One row per region and a last row ``"all"``; columns :data:`SCORE_COLUMNS`: counts of
        true and predicted glances of at least ``min_duration_s``, how many of each are matched
        (``recalled``, ``precise``), ``recall`` and ``precision`` (NaN with nothing to count), and
        over the matched long true glances the median signed and absolute onset error
        (predicted start - true start) and duration error (predicted - true), seconds.
    """
    pairs = match_glances(predicted, true, min_overlap)
    long_true = true.duration_s.to_numpy() >= min_duration_s - 1e-9
    long_pred = predicted.duration_s.to_numpy() >= min_duration_s - 1e-9
    matched_true = np.zeros(len(true), dtype=bool)
    matched_pred = np.zeros(len(predicted), dtype=bool)
    matched_true[pairs.true.to_numpy(dtype=np.int64)] = True
    matched_pred[pairs.predicted.to_numpy(dtype=np.int64)] = True
    pairs = pairs[long_true[pairs.true.to_numpy(dtype=np.int64)]]
    rows = []
    for region in tuple(regions) + ("all",):
        t_in = long_true & ((true.region == region).to_numpy() if region != "all" else True)
        p_in = long_pred & ((predicted.region == region).to_numpy() if region != "all" else True)
        pr = pairs if region == "all" else pairs[pairs.region == region]
        onset, dur = pr.onset_error_s.to_numpy(float), pr.duration_error_s.to_numpy(float)
        rows.append(
            {
                "region": region,
                "true_glances": int(t_in.sum()),
                "predicted_glances": int(p_in.sum()),
                "recalled": int((t_in & matched_true).sum()),
                "precise": int((p_in & matched_pred).sum()),
                "recall": (t_in & matched_true).sum() / t_in.sum() if t_in.any() else np.nan,
                "precision": (p_in & matched_pred).sum() / p_in.sum() if p_in.any() else np.nan,
                "onset_error_median_s": _median(onset),
                "onset_error_abs_median_s": _median(np.abs(onset)),
                "duration_error_median_s": _median(dur),
                "duration_error_abs_median_s": _median(np.abs(dur)),
            }
        )
    return pd.DataFrame(rows, columns=list(SCORE_COLUMNS))


def _median(x: np.ndarray) -> float:
    return float(np.median(x)) if len(x) else float("nan")


def glance_confusion(
    true: pd.DataFrame, predicted_codes: np.ndarray, regions: tuple[str, ...] = REGIONS
) -> pd.DataFrame:
    """Per-region confusion at glance level: each true glance counts once, toward the region that
    the prediction gives most of its frames (ties to the earlier region in ``regions``, the coding
    scheme's, default the paper's), or ``"none"`` when the prediction gives none of its frames a
    region.

    Parameters
    ----------
    true : DataFrame
        Annotated glances (:data:`~gaze_pipeline.glances.GLANCE_COLUMNS`).
    predicted_codes : ndarray of shape (frames_total,), int
        The predicted region code of every frame (-1 for none), e.g. from
        :func:`~gaze_pipeline.glances.method_codes`.

    Returns
    -------
    DataFrame
        Rows the true region, columns the predicted regions and ``"none"``; glance counts.
    """
    k = len(regions)
    counts = np.zeros((k, k + 1), dtype=np.int64)
    if not true.empty:
        start, end = true.start_frame.to_numpy(), true.end_frame.to_numpy()
        if end.max() > len(predicted_codes):
            raise ValueError(
                f"a true glance ends at frame {end.max()}, past the {len(predicted_codes)} predicted frames"
            )
        glance_id = np.repeat(np.arange(len(true)), end - start)
        frames = np.concatenate([np.arange(s, e) for s, e in zip(start, end)])
        votes = np.zeros((len(true), k + 1), dtype=np.int64)
        # Column k counts frames without a predicted region.
        np.add.at(votes, (glance_id, np.where(predicted_codes[frames] >= 0, predicted_codes[frames], k)), 1)
        winner = np.where(votes[:, :k].any(axis=1), np.argmax(votes[:, :k], axis=1), k)
        np.add.at(counts, (region_codes(true.region.to_numpy(object), regions), winner), 1)
    return pd.DataFrame(counts, index=list(regions), columns=list(regions) + ["none"])
