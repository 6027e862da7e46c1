"""The paper's "Results": accuracy with and without eye pose, the owlness metric, owl / mixed /
lizard groups, and the search for per-driver variables that explain the accuracy increase."""

import numpy as np
import pandas as pd
from scipy import stats

from gaze_pipeline.features import owlness
from gaze_pipeline.learning import CONFIDENCE_SWEEP
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme

GROUPS = ("lizard", "mixed", "owl")


def owlness_table(features: pd.DataFrame) -> pd.DataFrame:
    """Per driver, the owlness metric (paper, equation 1) over its usable frames.

    Parameters
    ----------
    features : DataFrame
        The ``features`` table with a ``driver`` column.

    Returns
    -------
    DataFrame
        ``driver``, ``owlness`` (mean of d_h / (d_h + d_p)), ``head_movement`` (mean d_h),
        ``pupil_movement`` (mean d_p), ``frames``. Distances are in normalised units, in [0, sqrt 2].
    """
    rows = []
    for driver, df in features.groupby("driver", observed=True, sort=True):
        nose = df[["nose_tip_x", "nose_tip_y"]].to_numpy()
        pupil = df[["right_pupil_x", "right_pupil_y"]].to_numpy()
        rows.append(
            {
                "driver": str(driver),
                "owlness": owlness(nose, pupil),
                "head_movement": float(np.linalg.norm(nose - nose.mean(axis=0), axis=1).mean()),
                "pupil_movement": float(np.linalg.norm(pupil - pupil.mean(axis=0), axis=1).mean()),
                "frames": len(df),
            }
        )
    return pd.DataFrame(rows, columns=["driver", "owlness", "head_movement", "pupil_movement", "frames"])


def per_driver_accuracy(results: pd.DataFrame) -> pd.DataFrame:
    """Each driver's accuracy per feature set and the increase from adding eye pose.

    Returns
    -------
    DataFrame
        ``driver``; ``accuracy_head``, ``std_head``, ``accuracy_head_eye``, ``std_head_eye``: mean
        and standard deviation over repeats of the accuracy of the kept decisions (the paper's);
        ``increase``: head + eye minus head; ``accuracy_all_head``, ``accuracy_all_head_eye`` and
        ``increase_all``: the same over every decision, none dropped; ``kept_decisions_head``: the
        mean number of kept head-pose decisions a repeat, which says how much ``accuracy_head``
        rests on.
    """
    g = results.groupby(["driver", "features"])
    acc = g.accuracy.agg(["mean", "std"]).unstack("features")
    every = g.accuracy_all.mean().unstack("features")
    out = pd.DataFrame(
        {
            "driver": acc.index.astype(str),
            "accuracy_head": acc[("mean", "head")].to_numpy(),
            "std_head": acc[("std", "head")].fillna(0).to_numpy(),
            "accuracy_head_eye": acc[("mean", "head_eye")].to_numpy(),
            "std_head_eye": acc[("std", "head_eye")].fillna(0).to_numpy(),
        }
    )
    out["increase"] = out.accuracy_head_eye - out.accuracy_head
    out["accuracy_all_head"] = every["head"].to_numpy()
    out["accuracy_all_head_eye"] = every["head_eye"].to_numpy()
    out["increase_all"] = out.accuracy_all_head_eye - out.accuracy_all_head
    out["kept_decisions_head"] = g.kept_decisions.mean().unstack("features")["head"].to_numpy()
    return out


def owl_lizard_groups(
    owl: pd.DataFrame,
    accuracy: pd.DataFrame,
    lizard_below: float | None = None,
    owl_above: float | None = None,
):
    """Split drivers by owlness into lizard (< ``lizard_below``), owl (> ``owl_above``) and mixed.

    The paper gives no threshold values, and the metric's scale depends on the camera and the
    landmark normalisation; a threshold left ``None`` is the population's owlness tercile (1/3
    for ``lizard_below``, 2/3 for ``owl_above``), so the groups are the thirds of the drivers.

    Returns
    -------
    (per_driver, summary) : DataFrame, DataFrame
        ``per_driver``: driver, owlness, group, the columns of :func:`per_driver_accuracy`, and
        the two thresholds used. ``summary``: per group the number of drivers, mean owlness, mean
        and standard deviation of the increase, and mean increase over every decision
        (``increase_all``).
    """
    df = owl[["driver", "owlness"]].merge(accuracy, on="driver")
    if lizard_below is None:
        lizard_below = float(df.owlness.quantile(1 / 3))
    if owl_above is None:
        owl_above = float(df.owlness.quantile(2 / 3))
    if not lizard_below <= owl_above:
        raise ValueError(f"lizard_below ({lizard_below}) must not exceed owl_above ({owl_above})")
    df["group"] = np.where(
        df.owlness < lizard_below, "lizard", np.where(df.owlness > owl_above, "owl", "mixed")
    )
    summary = (
        df.groupby("group")
        .agg(
            drivers=("driver", "size"),
            owlness=("owlness", "mean"),
            increase=("increase", "mean"),
            increase_std=("increase", "std"),
            increase_all=("increase_all", "mean"),
        )
        .reindex(list(GROUPS))
        .reset_index()
    )
    summary["drivers"] = summary.drivers.fillna(0).astype(int)
    return df.assign(lizard_below=lizard_below, owl_above=owl_above), summary


def pearson(x, y) -> tuple[float, float, int]:
    """Pearson r between ``x`` and ``y`` over the pairs where both are finite.

    Returns
    -------
    (r, p_value, pairs) : float, float, int
        r, its two-sided p-value and the number of pairs used; r and p are NaN with fewer than 3
        pairs or when either side is constant there.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    pairs = int(ok.sum())
    if pairs < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return np.nan, np.nan, pairs
    r, p = stats.pearsonr(x[ok], y[ok])
    return float(r), float(p), pairs


def owlness_increase_correlation(
    per_driver: pd.DataFrame, increase: str = "increase"
) -> tuple[float, list[str]]:
    """Pearson r between owlness and an accuracy increase (column ``increase``, or
    ``increase_all`` for every decision), over the drivers where it is defined; returns r and the
    drivers left out.

    A driver's accuracy is undefined for a feature set when none of its decisions was confident
    enough to keep (typically a lizard's head-pose forest), and so is its increase.
    """
    ok = np.isfinite(per_driver.owlness.to_numpy(float)) & np.isfinite(per_driver[increase].to_numpy(float))
    left_out = sorted(per_driver.driver[~ok].astype(str))
    r, _, _ = pearson(per_driver.owlness, per_driver[increase])
    return r, left_out


def driver_summaries(
    features: pd.DataFrame,
    pruning_flags: pd.DataFrame,
    owl: pd.DataFrame,
    accuracy: pd.DataFrame,
    scheme: CodingScheme = DEFAULT_SCHEME,
) -> pd.DataFrame:
    """Per-driver variables for the correlation screen: owlness and movement magnitudes, the mean
    off-centre head and pupil movement per region of ``scheme`` (the centre: the mean over its
    on-road regions' frames), detection rates, usable frames and head-only accuracy."""
    rows = []
    for driver, df in features.groupby("driver", observed=True, sort=True):
        nose = df[["nose_tip_x", "nose_tip_y"]].to_numpy()
        pupil = df[["right_pupil_x", "right_pupil_y"]].to_numpy()
        road = df.region.isin(scheme.on_road).to_numpy()
        centre_nose = nose[road].mean(axis=0) if road.any() else nose.mean(axis=0)
        centre_pupil = pupil[road].mean(axis=0) if road.any() else pupil.mean(axis=0)
        row = {"driver": str(driver)}
        for r in scheme.regions:
            m = (df.region == r).to_numpy()
            row[f"head_offset_{r}"] = (
                float(np.linalg.norm(nose[m] - centre_nose, axis=1).mean()) if m.any() else np.nan
            )
            row[f"pupil_offset_{r}"] = (
                float(np.linalg.norm(pupil[m] - centre_pupil, axis=1).mean()) if m.any() else np.nan
            )
        rows.append(row)
    out = pd.DataFrame(rows)
    rates = (
        pruning_flags.groupby("driver", observed=True)
        .agg(
            face_found_rate=("face_found", "mean"),
            pupil_found_rate=("usable", "mean"),
            eye_closed_rate=("eye_closed", "mean"),
        )
        .reset_index()
    )
    rates["driver"] = rates.driver.astype(str)
    out = out.merge(rates, on="driver").merge(owl, on="driver")
    return out.merge(accuracy[["driver", "accuracy_head", "increase"]], on="driver")


def correlation_screen(summaries: pd.DataFrame, target: str = "increase") -> pd.DataFrame:
    """Pearson r (with its two-sided p-value) of every per-driver variable against ``target``,
    ranked by |r| — the paper's search for what explains the variation between drivers."""
    rows = []
    y = summaries[target].to_numpy(float)
    for name in summaries.columns:
        if name in ("driver", target) or not np.issubdtype(summaries[name].dtype, np.number):
            continue
        r, p, drivers = pearson(summaries[name], y)
        if np.isfinite(r):
            rows.append({"variable": name, "r": r, "p_value": p, "drivers": drivers})
    out = pd.DataFrame(rows, columns=["variable", "r", "p_value", "drivers"])
    return out.reindex(out.r.abs().sort_values(ascending=False).index).reset_index(drop=True)


def regions_of(results: pd.DataFrame) -> tuple[str, ...]:
    """The coding scheme's regions a fold results table (``loso_results``) was scored in, in order:
    its ``accuracy_<region>`` columns (:func:`gaze_pipeline.learning.result_columns`)."""
    return tuple(
        c.removeprefix("accuracy_")
        for c in results.columns
        if c.startswith("accuracy_") and c != "accuracy_all" and not c.startswith("accuracy_above_")
    )


def overall(results: pd.DataFrame) -> pd.DataFrame:
    """Per feature set: accuracy, per-region accuracy, kept share and decision rates, each the mean
    over drivers of the driver's mean over repeats, so every driver weighs the same (the paper's
    89.2 % / 94.6 %, 7.1 %, 2.3 Hz and 1.3 Hz), and accuracy over every decision."""
    cols = [
        "accuracy",
        "accuracy_all",
        "kept_share",
        "natural_kept_share",
        "decision_rate_detected_hz",
        "decision_rate_all_hz",
    ]
    cols += [f"accuracy_{r}" for r in regions_of(results)]
    per_driver = results.groupby(["features", "driver"])[cols].mean()
    return per_driver.groupby("features").mean().reindex(["head", "head_eye"]).reset_index()


def confusion(results: pd.DataFrame, feature_set: str) -> pd.DataFrame:
    """Confusion counts of the kept decisions, rows true region, columns predicted: each driver's
    mean counts per repeat, summed over drivers, so a driver weighs the same whatever the repeats
    the stopping rule ran for it and this feature set."""
    sub = results[results.features == feature_set]
    regions = regions_of(results)
    cols = [f"confusion_{t}__{p}" for t in regions for p in regions]
    m = sub.groupby("driver")[cols].mean().sum().to_numpy(float).reshape(len(regions), len(regions))
    return pd.DataFrame(m, index=list(regions), columns=list(regions))


def confidence_tradeoff(results: pd.DataFrame) -> pd.DataFrame:
    """Accuracy against the share of decisions kept as the confidence threshold rises: per feature
    set and threshold (1 = every decision, then :data:`~gaze_pipeline.learning.CONFIDENCE_SWEEP`),
    the mean over drivers of ``accuracy`` and ``kept_share``, and ``drivers``, how many drivers
    kept a decision at that threshold (the others have no accuracy there)."""
    rows = []
    for fs, sub in results.groupby("features", sort=False):
        per_driver = sub.groupby("driver").mean(numeric_only=True)
        rows.append({"features": fs, "threshold": 1.0, "accuracy": per_driver.accuracy_all.mean(),
                     "kept_share": 1.0, "drivers": len(per_driver)})  # fmt: skip
        for t in CONFIDENCE_SWEEP:
            acc = per_driver[f"accuracy_above_{t:g}"]
            rows.append({"features": fs, "threshold": t, "accuracy": acc.mean(),
                         "kept_share": per_driver[f"kept_share_above_{t:g}"].mean(),
                         "drivers": int(acc.notna().sum())})  # fmt: skip
    return pd.DataFrame(rows, columns=["features", "threshold", "accuracy", "kept_share", "drivers"])
