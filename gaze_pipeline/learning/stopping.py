"""The repeat-stopping rule of ``paper_stop``: a feature set of a fold repeats until the standard
error of its mean accuracy is below a bound."""

from collections import Counter

import numpy as np
import pandas as pd


def standard_errors(rows) -> dict[str, float]:
    """Per feature set, the standard error of the mean accuracy over the repeats so far (over the
    repeats with a kept decision; infinite with fewer than two)."""
    df = pd.DataFrame(rows, columns=["features", "accuracy"])
    out = {}
    for name, acc in df.groupby("features").accuracy:
        acc = acc.dropna()
        out[name] = float(acc.std(ddof=1) / np.sqrt(len(acc))) if len(acc) >= 2 else float("inf")
    return out


def settled(rows, stop_se: float, min_repeats: int) -> set[str]:
    """The repeat-stopping rule: the feature sets with at least ``min_repeats`` repeats whose mean
    accuracy has a standard error below ``stop_se``; they repeat no more."""
    repeats = Counter(r["features"] for r in rows)
    return {
        name for name, se in standard_errors(rows).items() if repeats[name] >= min_repeats and se < stop_se
    }
