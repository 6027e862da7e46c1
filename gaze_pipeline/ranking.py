"""What to annotate next: the unannotated drives ordered by how unsure the model is on them.

The rule is uncertainty sampling at the level of a drive: a drive's score is the mean over its
usable frames of the normalised entropy of the forest's class probabilities,
``-sum_k p_k log p_k / log K`` (0 when every tree votes for one region, 1 when the votes spread
evenly over the K regions). A drive the model is unsure on is one whose faces, strategy (owl or
lizard) or regions the annotated drives do not cover; its annotations move the forest where its
votes split, while a drive it already classifies with one voice adds frames like those it has.
The paper's own measure of doubt, the share of decisions its confidence pruning drops (``p1/p2``
at most the threshold), is reported beside it; the entropy uses every vote, not only the top two,
and does not depend on the threshold. ``benchmarks/annotation_ranking.py`` measures the order
against random ones.
"""

import numpy as np
import pandas as pd

#: The columns of :func:`rank_for_annotation`'s table.
RANK_COLUMNS = ["rank", "driver", "decisions", "mean_entropy", "pruned_share"]


def frame_entropy(proba: np.ndarray) -> np.ndarray:
    """Normalised entropy of each row of class probabilities, shape (n, K) -> (n,), in [0, 1]."""
    proba = np.asarray(proba, dtype=np.float64)
    if proba.shape[1] < 2:
        return np.zeros(len(proba))
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(proba > 0, proba * np.log(proba), 0.0)
    return -terms.sum(axis=1) / np.log(proba.shape[1])


def drive_uncertainty(decisions: pd.DataFrame) -> dict[str, float]:
    """A drive's doubt from its ``gaze_decisions`` rows (``proba_<region>`` columns and ``kept``):
    ``decisions``, ``mean_entropy`` (NaN without decisions) and ``pruned_share``."""
    proba = decisions[[c for c in decisions.columns if c.startswith("proba_")]].to_numpy()
    if not len(proba):
        return {"decisions": 0, "mean_entropy": float("nan"), "pruned_share": float("nan")}
    return {
        "decisions": len(proba),
        "mean_entropy": float(frame_entropy(proba).mean()),
        "pruned_share": float(1.0 - decisions.kept.astype(bool).mean()),
    }


def rank_for_annotation(decisions_by_driver: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The drives ordered for annotation, most uncertain first (:data:`RANK_COLUMNS`); a drive with
    no usable frame gives the model nothing to learn from its video and comes last."""
    rows = [{"driver": d} | drive_uncertainty(t) for d, t in decisions_by_driver.items()]
    table = pd.DataFrame(rows, columns=RANK_COLUMNS[1:])
    table = table.sort_values(["mean_entropy", "driver"], ascending=[False, True], na_position="last")
    return table.assign(rank=np.arange(1, len(table) + 1))[RANK_COLUMNS].reset_index(drop=True)
