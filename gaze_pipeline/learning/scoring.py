"""Step 6, decision pruning: the decision is the top class and its confidence the ratio of the top two
probabilities; and the scores of one repeat's decisions for a held-out driver."""

import itertools
from dataclasses import dataclass

import numpy as np
from sklearn.metrics import confusion_matrix

from gaze_pipeline.annotations import REGIONS

#: Confidence thresholds at which every fold also scores its decisions, for the trade-off between
#: accuracy and the share of decisions kept (the paper's threshold of 10 is one point of it).
CONFIDENCE_SWEEP = (2.0, 5.0, 10.0, 20.0, 50.0)


def frame_rate(frame: np.ndarray, timestamp_s: np.ndarray) -> float:
    """A video's frame rate from a table's frame indices and timestamps (``timestamp_s = frame /
    fps``); 30 when the table has no frame after the first."""
    frame, timestamp_s = np.asarray(frame, float), np.asarray(timestamp_s, float)
    later = frame > 0
    if not later.any():
        return 30.0
    return float(np.median(frame[later] / timestamp_s[later]))


def confidence_ratio(proba: np.ndarray) -> np.ndarray:
    """``p1 / p2``, the top class probability over the second (inf when the second is 0).

    Parameters
    ----------
    proba : ndarray of shape (n, n_classes)
    """
    top2 = np.sort(proba, axis=1)[:, -2:]
    with np.errstate(divide="ignore"):
        return np.where(top2[:, 0] > 0, top2[:, 1] / np.where(top2[:, 0] > 0, top2[:, 0], 1), np.inf)


@dataclass(frozen=True)
class Decisions:
    """Per-frame decisions: ``region`` (str), ``confidence`` (p1 / p2) and ``kept`` (confidence above
    the threshold); arrays of shape (n,)."""

    region: np.ndarray
    confidence: np.ndarray
    kept: np.ndarray


def decide(forest, X: np.ndarray, threshold: float) -> Decisions:
    """Step 6: the top class, its confidence, and whether it survives the confidence threshold.

    ``forest`` is anything with ``classes_`` and ``predict_proba`` (a scikit-learn forest, a
    :class:`YdfForest`)."""
    return decide_proba(forest.classes_, forest.predict_proba(X), threshold)


def decide_proba(classes: np.ndarray, proba: np.ndarray, threshold: float) -> Decisions:
    """:func:`decide` from the class probabilities (columns in the order of ``classes``)."""
    confidence = confidence_ratio(proba)
    return Decisions(np.asarray(classes)[np.argmax(proba, axis=1)], confidence, confidence > threshold)


def score_repeat(
    driver,
    repeat,
    name,
    truth,
    d: Decisions,
    natural_kept,
    frames_total,
    fps,
    regions: tuple[str, ...] = REGIONS,
) -> dict:
    right = d.region == truth

    def accuracy(among: np.ndarray) -> float:
        # Share of right decisions among those selected; undefined when none is.
        return float(right[among].mean()) if among.any() else float("nan")

    kept = d.kept
    row = {
        "driver": driver,
        "repeat": repeat,
        "features": name,
        "accuracy": accuracy(kept),
        "kept_share": float(kept.mean()),
        "decisions": int(len(kept)),
        "kept_decisions": int(kept.sum()),
        "natural_kept_share": float(natural_kept.mean()),
        # Confident decisions per second of video: over the frames that passed detection, and over
        # all frames (the paper's 2.3 Hz and 1.3 Hz).
        "decision_rate_detected_hz": float(natural_kept.mean() * fps),
        "decision_rate_all_hz": float(natural_kept.sum() / (frames_total / fps)),
        # Unpruned and at other thresholds: what the threshold trades, and whether a driver's
        # accuracy rests on a handful of kept decisions.
        "accuracy_all": float(right.mean()),
    }
    for t in CONFIDENCE_SWEEP:
        above = d.confidence > t
        row[f"accuracy_above_{t:g}"] = accuracy(above)
        row[f"kept_share_above_{t:g}"] = float(above.mean())
    for r in regions:  # the coding scheme's, in order
        row[f"accuracy_{r}"] = accuracy(kept & (truth == r))
    # scikit-learn refuses an empty input: with nothing kept, every count is 0.
    counts = (
        confusion_matrix(truth[kept], d.region[kept], labels=list(regions))
        if kept.any()
        else np.zeros((len(regions), len(regions)), int)
    )
    for (i, t), (j, p) in itertools.product(enumerate(regions), repeat=2):
        row[f"confusion_{t}__{p}"] = int(counts[i, j])
    return row
