"""The repeat-stopping rules: ``paper_stop``'s (a feature set of a fold repeats until the standard
error of its mean accuracy is below a bound) and ``table_stop``'s (a feature set repeats until the
forests' randomness is small against the spread between drivers of every figure of the paper's
table it enters); see :data:`~gaze_pipeline.learning.presets.PRESETS` for the reasoning."""

import math
from collections import Counter

import numpy as np
import pandas as pd

#: The per-repeat scores whose per-driver means make the paper's table: kept accuracy, kept share
#: and accuracy over every decision (``loso_folds`` columns).
TABLE_SCORES = ("accuracy", "kept_share", "accuracy_all")
#: The feature sets whose difference is the accuracy increase from eye pose (the owl / lizard
#: increases and r(owlness, increase) rest on it).
INCREASE = ("head", "head_eye")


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


def driver_means(rows) -> pd.DataFrame:
    """Each driver's means over its repeats of :data:`TABLE_SCORES`, the numbers the paper's table
    averages over drivers.

    Parameters
    ----------
    rows : DataFrame or list of dict
        ``loso_folds`` rows of one or more drivers (``driver``, ``features`` and the scores).

    Returns
    -------
    DataFrame
        Index ``driver``, columns ``(features, score)``; kept accuracy is NaN for a driver none of
        whose repeats kept a decision.
    """
    df = pd.DataFrame(rows, columns=["driver", "features", *TABLE_SCORES])
    df["driver"] = df.driver.astype(str)
    return df.groupby(["driver", "features"])[list(TABLE_SCORES)].mean().unstack("features").swaplevel(axis=1)


def between_driver_spread(means: pd.DataFrame) -> dict[tuple[str, str], float]:
    """The standard deviation between drivers of each figure's per-driver value.

    Parameters
    ----------
    means : DataFrame
        :func:`driver_means` of the drivers.

    Returns
    -------
    dict
        ``(feature set, score)`` to the sd over drivers (fractions); with both sets of
        :data:`INCREASE`, also ``("increase", score)`` for kept accuracy and every-decision
        accuracy: the sd of head + eye minus head. NaN with fewer than two drivers defined.
    """
    out = {key: float(means[key].std(ddof=1)) for key in means.columns}
    if all((fs, "accuracy") in means.columns for fs in INCREASE):
        for score in ("accuracy", "accuracy_all"):
            out[("increase", score)] = float(
                (means[(INCREASE[1], score)] - means[(INCREASE[0], score)]).std(ddof=1)
            )
    return out


def fold_standard_errors(rows) -> dict[tuple[str, str], float]:
    """Per ``(feature set, score)`` of one fold, the standard error of its mean over the repeats
    so far (sd / sqrt(n), ddof 1, over the repeats where the score is defined).

    Infinite with one defined repeat, or none while the score is an accuracy over every decision or
    a share; 0 for a kept accuracy that no repeat defined (no repeat kept a decision: the driver has
    no kept accuracy, and so is in no kept figure).
    """
    df = pd.DataFrame(rows, columns=["features", *TABLE_SCORES])
    out = {}
    for name, g in df.groupby("features"):
        for score in TABLE_SCORES:
            v = g[score].dropna().to_numpy(float)
            if len(v) >= 2:
                out[(name, score)] = float(v.std(ddof=1) / np.sqrt(len(v)))
            else:
                out[(name, score)] = 0.0 if (len(v) == 0 and score == "accuracy") else float("inf")
    return out


def table_precision(rows) -> pd.DataFrame:
    """The two uncertainties of each headline figure that ``table_stop`` weighs: the drivers'
    (``sigma / sqrt N``, which no repeat reduces) and the forests' (``sqrt(sum_d se_d**2) / N``,
    se_d a driver's :func:`fold_standard_errors`), so a grown table shows whether the rule met its
    aim: the forests' well under the drivers'. A fold's set stops at se_d under ``stop_spread``
    times the sigma it saw then, so the ratio is at most about ``stop_spread``; it can go above
    where the half-point floor is over that, where the 100-repeat cap stopped a set, or where the
    spread narrowed after a fold stopped.

    Parameters
    ----------
    rows : DataFrame
        ``loso_folds`` rows of every driver (``driver``, ``features`` and :data:`TABLE_SCORES`).

    Returns
    -------
    DataFrame
        Index ``(feature set, score)``, the sets of the rows and ``("increase", score)`` for kept
        and every-decision accuracy (head + eye minus head; a driver's se_d is both sets' in
        quadrature, their forests being independent); columns ``drivers`` (N, the drivers defining
        the figure), ``value`` (the mean over them), ``drivers_se``, ``forests_se`` and ``ratio``
        (forests' over drivers'), all fractions.
    """
    rows = pd.DataFrame(rows)
    rows["driver"] = rows.driver.astype(str)
    means = driver_means(rows)
    spread = between_driver_spread(means)  # the sigma the rule's bounds come from
    errors = pd.DataFrame({d: fold_standard_errors(g) for d, g in rows.groupby("driver")}).T.reindex(
        index=means.index, columns=means.columns
    )
    if all((fs, "accuracy") in means.columns for fs in INCREASE):
        for score in ("accuracy", "accuracy_all"):
            head, head_eye = ((fs, score) for fs in INCREASE)
            means[("increase", score)] = means[head_eye] - means[head]
            errors[("increase", score)] = np.hypot(errors[head_eye], errors[head])
    out = {}
    for key in means.columns:
        defined = means[key].notna()  # kept accuracy: the drivers that kept a decision
        n = int(defined.sum())
        with np.errstate(divide="ignore", invalid="ignore"):  # no driver, or drivers all alike
            drivers = spread[key] / np.sqrt(n)
            forests = np.sqrt((errors[key][defined] ** 2).sum(skipna=False)) / n
            ratio = np.float64(forests) / drivers
        out[key] = {"drivers": n, "value": means[key][defined].mean(), "drivers_se": drivers,
                    "forests_se": forests, "ratio": ratio}  # fmt: skip
    return pd.DataFrame(out).T.astype({"drivers": int})


def table_bounds(
    spread: dict[tuple[str, str], float], stop_spread: float, stop_se: float
) -> dict[tuple[str, str], float]:
    """The bound of each ``(feature set, score)``'s standard error in a fold: ``stop_spread`` times
    the smallest spread between drivers of a figure the score enters (its own, and for kept and
    every-decision accuracy the increase's divided by sqrt 2: the increase is the difference of two
    sets' means, each with its own standard error), and never under ``stop_se``."""
    out = {}
    for (fs, score), sd in spread.items():
        if fs == "increase":
            continue
        limit = sd
        if fs in INCREASE and ("increase", score) in spread:
            limit = min(limit, spread[("increase", score)] / np.sqrt(2))
        out[(fs, score)] = max(stop_se, stop_spread * limit)
    return out


def fold_bounds(
    rows, other_means: pd.DataFrame | None, stop_spread: float, min_folds: int, stop_se: float
) -> dict[tuple[str, str], float]:
    """:func:`table_bounds` for one fold: the spread between drivers over the folds already grown
    (``other_means``, :func:`driver_means`) and this fold's means so far (``rows``); until
    ``min_folds`` drivers define every spread, it is not known, and every bound is ``stop_se``."""
    mine = driver_means(rows)
    means = mine if other_means is None or other_means.empty else pd.concat([other_means, mine])
    spread = between_driver_spread(means)
    if means.notna().sum().min() < min_folds:
        spread = dict.fromkeys(spread, 0.0)  # not known yet: the floor alone
    return table_bounds(spread, stop_spread, stop_se)


def projected_repeats(rows, fs: str, bounds: dict, repeats: int, unknown: int | None = None) -> int:
    """The repeats feature set ``fs`` of one fold is projected to stop at: the largest
    ``ceil(n (se / bound)^2)`` over its scores, n its repeats so far (a standard error falls as
    1 / sqrt n), at least n and at most ``repeats``.

    Parameters
    ----------
    rows : list of dict
        The fold's rows so far (``features`` and :data:`TABLE_SCORES`).
    fs : str
        The feature set.
    bounds : dict
        :func:`table_bounds` (or :func:`fold_bounds`) of the fold.
    repeats : int
        The most repeats a set grows (the preset's cap).
    unknown : int, optional
        The repeats counted for a score with no standard error yet (fewer than two repeats define
        it); default ``repeats``: no rule can stop it sooner, so only the cap does.

    Returns
    -------
    int
    """
    n = sum(r["features"] == fs for r in rows)
    want = n
    for (f, score), se in fold_standard_errors(rows).items():
        if f != fs:
            continue
        if not np.isfinite(se):
            want = max(want, repeats if unknown is None else unknown)
        elif bounds.get((f, score), 0) > 0:
            want = max(want, math.ceil(n * (se / bounds[(f, score)]) ** 2))
    return int(min(want, repeats))


def table_settled(
    rows,
    other_means: pd.DataFrame | None,
    stop_spread: float,
    min_repeats: int,
    min_folds: int,
    stop_se: float,
) -> set[str]:
    """``table_stop``'s rule: the feature sets of a fold whose repeats no longer move a figure of the
    paper's table.

    A set with at least ``min_repeats`` repeats is settled when, for each of its scores, the
    standard error of the fold's mean (:func:`fold_standard_errors`) is at most ``stop_spread``
    times the spread between drivers of the figures it enters, or at most ``stop_se``
    (:func:`table_bounds`); the spread is taken over the folds already grown (``other_means``,
    :func:`driver_means`) and this one's means so far. Until ``min_folds`` drivers (this one
    included) define every spread, it is not known, and the bound is ``stop_se``.

    Parameters
    ----------
    rows : list of dict
        This fold's rows so far (``driver``, ``features`` and :data:`TABLE_SCORES`).
    other_means : DataFrame or None
        :func:`driver_means` of the other drivers' folds already grown (with the same preset).
    stop_spread : float
        The fraction of the spread between drivers (0.2: a fifth).
    min_repeats, min_folds : int
    stop_se : float
        The floor of every bound (a fraction: 0.005 is half a point).

    Returns
    -------
    set of str
        The settled feature sets.
    """
    if not rows:
        return set()
    repeats = Counter(r["features"] for r in rows)
    bounds = fold_bounds(rows, other_means, stop_spread, min_folds, stop_se)
    errors = fold_standard_errors(rows)
    return {
        name
        for name, n in repeats.items()
        if n >= min_repeats
        and all(se <= bounds.get((f, score), stop_se) for (f, score), se in errors.items() if f == name)
    }


def stopped_sets(preset, rows, other_means: pd.DataFrame | None = None) -> set[str]:
    """The feature sets of a fold that repeat no more under ``preset``'s stopping rule (none
    without one): ``table_stop``'s when it sets ``stop_spread``, else ``paper_stop``'s when it sets
    ``stop_se``."""
    if preset.stop_spread is not None:
        return table_settled(
            rows, other_means, preset.stop_spread, preset.min_repeats, preset.min_folds, preset.stop_se
        )
    if preset.stop_se is not None:
        return settled(rows, preset.stop_se, preset.min_repeats)
    return set()
