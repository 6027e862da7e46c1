"""The leave-one-driver-out protocol of the paper's "Results": for each held-out driver the forest
trains on every other eligible driver with the classes balanced by random sub-sampling, and is
tested on the held-out driver with the classes balanced by super-sampling; the protocol repeats with
fresh randomness, for head features alone and for head and eye features."""

import hashlib
import json
import zlib
from collections.abc import Callable

import numpy as np
import pandas as pd
from sklearn.ensemble import RandomForestClassifier

from gaze_pipeline.annotations import REGIONS
from gaze_pipeline.learning.engines import forest_votes, train_forest
from gaze_pipeline.learning.feature_sets import compared_features, normalise
from gaze_pipeline.learning.presets import Preset
from gaze_pipeline.learning.scoring import CONFIDENCE_SWEEP, Decisions, decide_proba, score_repeat
from gaze_pipeline.learning.stopping import driver_means, stopped_sets


def balance_by_subsampling(y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices that keep, for every class, a random subset the size of the smallest class."""
    classes, counts = np.unique(y, return_counts=True)
    n = counts.min()
    return np.sort(np.concatenate([rng.choice(np.flatnonzero(y == c), n, replace=False) for c in classes]))


def balance_by_supersampling(y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices that raise every class to the size of the largest: each class's frames all once,
    then drawn again at random to make up the difference."""
    classes, counts = np.unique(y, return_counts=True)
    n = counts.max()
    out = []
    for c in classes:
        idx = np.flatnonzero(y == c)
        out.append(np.concatenate([idx, rng.choice(idx, n - len(idx), replace=True)]))
    return np.sort(np.concatenate(out))


def _training_set(
    features: pd.DataFrame, drivers: list[str], preset: Preset, salt: int, feature_set: str
) -> tuple[np.ndarray, np.ndarray]:
    data = features[features.driver.astype(str).isin(drivers) & features.region.notna()]
    if data.empty:
        raise ValueError(f"no labelled frames for drivers {drivers}")
    rng = np.random.default_rng([preset.seed, salt])
    idx = balance_by_subsampling(data.region.to_numpy(), rng)
    # Any set of compared_features, the geometric ones too (their angles must be in `features`).
    columns = compared_features(preset.eyelids, geometric=True)[feature_set]
    return data[columns].to_numpy()[idx], data.region.to_numpy()[idx]


def train_on_drivers(
    features: pd.DataFrame, drivers: list[str], preset: Preset, salt: int, feature_set: str = "head_eye"
) -> tuple[RandomForestClassifier, int]:
    """A forest on the given drivers' labelled frames, classes balanced by random sub-sampling.

    Returns the forest and the number of training frames; ``salt`` separates the random draws of
    different uses of the same preset.
    """
    X, y = _training_set(normalise(features, preset.normalisation), drivers, preset, salt, feature_set)
    return train_forest(X, y, preset, int(preset.seed)), len(y)


def votes_on_drivers(
    features: pd.DataFrame,
    drivers: list[str],
    X_test: np.ndarray,
    preset: Preset,
    salt: int,
    feature_set: str = "head_eye",
    n_jobs: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """The classes and class probabilities on ``X_test`` of :func:`train_on_drivers`' forest, grown
    chunk by chunk and dropped (:func:`forest_votes`): flat memory, the same probabilities.

    ``features`` and ``X_test`` come normalised by the caller (:func:`normalise` with the preset's
    normalisation), once: centring again would move the values by rounding error.
    """
    X, y = _training_set(features, drivers, preset, salt, feature_set)
    return forest_votes(X, y, X_test, preset, int(preset.seed), n_jobs)


#: ``salt`` of the deployable forest (``gaze_model``: every eligible driver) and of the forests
#: that give an eligible driver its decisions without having seen it.
DEPLOYED_SALT, HELD_OUT_SALT = 1, 2


def decision_table(
    frame: np.ndarray,
    timestamp_s: np.ndarray,
    true_region: np.ndarray,
    classes: np.ndarray,
    proba: np.ndarray,
    threshold: float,
    regions: tuple[str, ...] = REGIONS,
) -> pd.DataFrame:
    """Per frame, what a deployed system outputs: the top region, its confidence, whether it is kept.

    Parameters
    ----------
    frame, timestamp_s, true_region : ndarray of shape (n,)
        The frames' numbers, times (s) and annotated regions (``None`` where unlabelled).
    classes : ndarray of shape (k,)
        The forest's classes, the columns of ``proba``.
    proba : ndarray of shape (n, k)
        The forest's class probabilities.
    threshold : float
        Decisions whose confidence ``p1 / p2`` is at most this are not kept (the paper: 10).
    regions : tuple of str, default the paper's 6
        The coding scheme's regions: one ``proba_<region>`` column each, in order.

    Returns
    -------
    DataFrame
        ``frame``, ``timestamp_s``, ``region``, ``confidence`` (p1 / p2), ``kept``, ``true_region``
        and ``proba_<region>`` for each of ``regions`` (0 for a class the forest never saw).
    """
    d = decide_proba(classes, proba, threshold)
    classes = list(classes)
    return pd.DataFrame(
        {
            "frame": np.asarray(frame),
            "timestamp_s": np.asarray(timestamp_s),
            "region": d.region.astype(str),
            "confidence": d.confidence,
            "kept": d.kept,
            # A string column even when every value is missing (an unannotated drive), so every
            # driver's partition has one Arrow type and the hive folder reads as one table.
            "true_region": pd.Series(np.asarray(true_region, dtype=object), dtype="str"),
        }
        | {f"proba_{r}": proba[:, classes.index(r)] if r in classes else 0.0 for r in regions}
    )


def decisions_for_driver(
    features: pd.DataFrame,
    driver: str,
    eligible: list[str],
    preset: Preset,
    regions: tuple[str, ...] = REGIONS,
) -> pd.DataFrame:
    """What a deployed system outputs for ``driver``: per usable frame, the region and confidence of a
    head + eye forest that never saw the driver.

    An eligible driver gets the forest of every other eligible driver (its held-out forest); any
    other driver (unannotated, or too few frames to train on) gets the deployable forest, trained
    on every eligible driver with the draws of :func:`train_on_drivers` at :data:`DEPLOYED_SALT`:
    the ``gaze_model`` forest, probability for probability. ``regions`` are the coding scheme's
    (default the paper's 6): the ``proba_<region>`` columns.

    Returns
    -------
    DataFrame
        One row per frame of ``driver`` in ``features``; the columns of :func:`decision_table`, whose
        ``proba_<region>`` the glance HMM of :mod:`gaze_pipeline.glances` smooths over time.
    """
    features = normalise(features, preset.normalisation)
    mine = features[features.driver.astype(str) == driver]
    others = [d for d in eligible if d != driver]
    salt = HELD_OUT_SALT if driver in eligible else DEPLOYED_SALT
    columns = compared_features(preset.eyelids)["head_eye"]
    classes, proba = votes_on_drivers(features, others, mine[columns].to_numpy(), preset, salt=salt)
    return decision_table(
        mine.frame.to_numpy(),
        mine.timestamp_s.to_numpy(),
        mine.region.to_numpy(dtype=object, na_value=None),
        classes,
        proba,
        preset.confidence_threshold,
        regions,
    )


def _seed(preset: Preset, driver: str, repeat: int) -> np.random.Generator:
    return np.random.default_rng([preset.seed, zlib.crc32(driver.encode()), repeat])


def result_columns(regions: tuple[str, ...] = REGIONS) -> list[str]:
    """The columns of a fold's results under a coding scheme's ``regions`` (per-region accuracy
    and confusion counts, one per region and pair of regions)."""
    return (
        ["driver", "repeat", "features", "accuracy", "kept_share", "decisions", "kept_decisions"]
        + [f"accuracy_{r}" for r in regions]
        + ["natural_kept_share", "decision_rate_detected_hz", "decision_rate_all_hz", "accuracy_all"]
        + [f"{m}_above_{t:g}" for t in CONFIDENCE_SWEEP for m in ("accuracy", "kept_share")]
        + [f"confusion_{t}__{p}" for t in regions for p in regions]
    )


#: The columns of a fold's results under the paper's scheme.
RESULT_COLUMNS = result_columns()


def combine_folds(
    folds: pd.DataFrame, eligible: list[str], regions: tuple[str, ...] = REGIONS
) -> pd.DataFrame:
    """The eligible drivers' fold results (:func:`loso_fold`) as one table of
    :func:`result_columns` (of the coding scheme's ``regions``, default the paper's 6).

    Raises
    ------
    FileNotFoundError
        If an eligible driver has no fold results (naming the drivers).
    ValueError
        If a fold lacks a column this version writes (an older gaze-pipeline wrote it): only the
        accuracies among kept decisions may be undefined.
    """
    drivers = folds.driver.astype(str)
    missing = sorted(set(eligible) - set(drivers))
    if missing:
        raise FileNotFoundError(
            f"loso_folds missing for eligible drivers {', '.join(missing)}: "
            "materialize those partitions first"
        )
    results = (
        folds[drivers.isin(eligible)].reset_index(drop=True).assign(driver=lambda f: f.driver.astype(str))
    )
    columns = result_columns(regions)
    results = results.reindex(columns=columns)
    always = [c for c in columns if not c.startswith("accuracy") or c == "accuracy_all"]
    gaps = results[always].isna()
    if gaps.any().any():
        stale = sorted(results.driver[gaps.any(axis=1)].unique())
        raise ValueError(
            f"loso_folds for {', '.join(stale)} lack columns this version writes "
            f"({', '.join(gaps.columns[gaps.any()])}): written by an older gaze-pipeline; "
            "rematerialize those partitions"
        )
    return results


def empty_results(regions: tuple[str, ...] = REGIONS) -> pd.DataFrame:
    """:func:`loso_fold`'s table without a row (a driver that is not eligible), with its column types:
    a column of nothing but nulls would not combine with the other drivers' in a hive read."""
    ints = {"repeat", "decisions", "kept_decisions"}

    def dtype(column: str) -> str:
        if column in ("driver", "features"):
            return "str"
        return "int64" if column in ints or column.startswith("confusion_") else "float64"

    return pd.DataFrame({c: pd.Series(dtype=dtype(c)) for c in result_columns(regions)})


def fold_data(
    features: pd.DataFrame, held_out: str, eligible: list[str]
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The labelled frames of one fold: training (every other eligible driver) and test (the held-out
    driver)."""
    if held_out not in eligible:
        raise ValueError(f"driver {held_out} is not eligible for evaluation")
    data = features[features.region.notna()]
    train = data[data.driver.isin([d for d in eligible if d != held_out])]
    test = data[data.driver == held_out]
    if train.empty:
        raise ValueError("no other eligible driver to train on")
    return train, test


def repeat_draws(
    preset: Preset, held_out: str, repeat: int, train: pd.DataFrame, test: pd.DataFrame
) -> tuple[np.ndarray, np.ndarray, int]:
    """One repeat's random draws: balanced training and test indices and the forest's seed (shared
    by both feature sets)."""
    rng = _seed(preset, held_out, repeat)
    train_idx = balance_by_subsampling(train.region.to_numpy(), rng)
    test_idx = balance_by_supersampling(test.region.to_numpy(), rng)
    return train_idx, test_idx, int(rng.integers(2**31 - 1))


def fold_key(features: pd.DataFrame, eligible: list[str], preset: Preset) -> dict:
    """What one fold's results depend on besides the held-out driver, as JSON: the preset, a digest
    of the eligible drivers and a hash of every value of ``features``. Repeats saved by a stopped
    run (``loso_fold``'s ``on_repeat``) are taken up again (``done``) only under the same key, or
    one that differs from it in the maximum of repeats alone (:func:`grows_into`).

    The drivers are a digest, not a list: the key is every fold's stamp (and the combined
    results'), and a participant who withdraws must not stay named in the other drivers' folds,
    which ``gaze-pipeline forget`` leaves as they are (docs/privacy.md)."""
    # One hash per row, sorted: the same rows in another order (another read) are the same fold.
    values = np.sort(pd.util.hash_pandas_object(features.sort_index(axis=1), index=False).to_numpy())
    drivers = json.dumps(sorted(eligible)).encode()
    return {
        "preset": preset.as_dict(),
        "eligible": {"drivers": len(eligible), "sha256": hashlib.sha256(drivers).hexdigest()[:16]},
        "features": hashlib.sha256(values.tobytes()).hexdigest()[:16],
    }


def grows_into(grown: dict | None, key: dict) -> bool:
    """Whether a fold grown under the key ``grown`` (a stamp) holds the first repeats of one grown
    under ``key``, or ``key``'s the first of ``grown``'s: the two differ at most in the preset's
    ``repeats``, its maximum. A repeat's draws depend on the seed, the driver and the repeat's
    number alone (:func:`repeat_draws`), so repeat ``r`` is the same forest under both.

    This is what lets ``table_stop`` run in two passes: every fold's first ``min_repeats`` first
    (the preset with ``repeats = min_repeats``), then each fold on from them with the spread of all
    the others known (``docs/results/2026-12-24-stopping-rule.md``).
    """
    if grown is None:
        return False
    grown, key = json.loads(json.dumps(grown)), json.loads(json.dumps(key))  # as a stamp reads back
    grown_preset, preset = dict(grown.get("preset") or {}), dict(key.get("preset") or {})
    grown_preset.pop("repeats", None), preset.pop("repeats", None)
    return {**grown, "preset": grown_preset} == {**key, "preset": preset}


def first_repeats(rows: pd.DataFrame, repeats: int) -> pd.DataFrame:
    """A fold's rows of its repeats ``0 .. repeats-1`` (a longer run's, as a shorter run's)."""
    return rows[rows.repeat < repeats].reset_index(drop=True)


def loso_fold(
    features: pd.DataFrame,
    held_out: str,
    eligible: list[str],
    preset: Preset,
    frames_total: int,
    fps: float = 30.0,
    n_jobs: int = 1,
    feature_sets: dict[str, list[str]] | None = None,
    done: pd.DataFrame | None = None,
    on_repeat: Callable[[pd.DataFrame], object] | None = None,
    others: pd.DataFrame | None = None,
    regions: tuple[str, ...] = REGIONS,
) -> pd.DataFrame:
    """Every repeat and feature set of one held-out driver.

    Parameters
    ----------
    features : DataFrame
        The ``features`` table of all drivers with a ``driver`` column; rows without a region are
        ignored.
    held_out : str
        The test driver (must be in ``eligible``).
    eligible : list of str
        Drivers with enough data; the training set is all of them but ``held_out``.
    preset : Preset
    frames_total : int
        All frames of the held-out driver's video, for the decision rate over all frames.
    fps : float, default 30
        The video's frame rate.
    feature_sets : dict of str to list of str, optional
        Feature set name to columns; default ``compared_features(preset.eyelids)`` (``head`` and
        ``head_eye``).
    n_jobs : int, default 1
        Cores per forest. scikit-learn's forests do not depend on it; oneDAL's do (another thread
        count grows other trees: ``benchmarks/forest_threads.py``).
    done : DataFrame, optional
        This fold's results for its first repeats (each feature set's ``0 .. k-1``, as this function
        returned them, e.g. saved by a run that stopped): each set goes on from its repeat ``k``
        with the same draws, the stopping rule counts them, and the result includes them.
    on_repeat : callable, optional
        Called after each repeat that grew a forest, with this fold's rows so far (as ``done``
        takes them), e.g. to save them: a fold of the paper's size can run for hours, and a run
        stopped part-way then goes on from its last repeat instead of from the start.
    others : DataFrame, optional
        The results of other drivers' folds already grown with this preset, or one with another
        maximum of repeats (as this function returns them, with ``driver``): ``table_stop``'s rule
        (``preset.stop_spread``) takes the spread between drivers from them and this fold. Ignored
        by the other rules.
    regions : tuple of str, default the paper's 6
        The coding scheme's regions, in order (the per-region accuracies and confusion counts).

    Returns
    -------
    DataFrame
        One row per (repeat, feature set), columns :func:`result_columns`: ``accuracy`` over kept
        decisions on the class-balanced test set, per-region accuracy, ``kept_share``; the rates
        in decisions per second over the driver's own (unbalanced) usable frames and over all frames
        of the video; ``accuracy_all`` over every decision, none dropped; ``accuracy_above_<t>``
        and ``kept_share_above_<t>`` at each threshold of :data:`CONFIDENCE_SWEEP`; confusion
        counts ``confusion_<true>__<predicted>`` of kept decisions. With the preset's stopping rule,
        each feature set's repeats until it is met for that set (so the sets may differ in repeats).

    Examples
    --------
    Three drivers whose one feature says the region; driver ``a`` held out, 10-tree forests:

    >>> import numpy as np, pandas as pd
    >>> from gaze_pipeline.annotations import REGIONS
    >>> rng = np.random.default_rng(0)
    >>> features = pd.DataFrame(
    ...     [{"driver": d, "region": r, "pose": k + rng.normal(0, 0.1)}
    ...      for d in "abc" for k, r in enumerate(REGIONS) for _ in range(20)]
    ... )
    >>> results = loso_fold(features, "a", ["a", "b", "c"], Preset(n_estimators=10, repeats=2),
    ...                     frames_total=120, feature_sets={"pose": ["pose"]})
    >>> results[["repeat", "features", "accuracy", "kept_share"]].values.tolist()
    [[0, 'pose', 1.0, 1.0], [1, 'pose', 1.0, 1.0]]
    """
    # Centred over every usable frame of each drive, labelled or not, before the labelled ones are kept.
    train, test = fold_data(normalise(features, preset.normalisation), held_out, eligible)
    sets = feature_sets or compared_features(preset.eyelids)
    rows = _done_rows(done, held_out, sets)
    columns_out = result_columns(regions)
    grown = {name: sum(r["features"] == name for r in rows) for name in sets}
    other_means = None
    if preset.stop_spread is not None and others is not None and not others.empty:
        other_means = driver_means(others[others.driver.astype(str) != held_out])
    for repeat in range(preset.repeats):
        # Each feature set repeats until its own mean is settled: a settled set gains nothing from
        # more forests, and a fold's cost is its unsettled sets'.
        stopped = stopped_sets(preset, rows, other_means)
        todo = [name for name in sets if grown[name] == repeat and name not in stopped]
        if not todo:
            if all(n <= repeat for n in grown.values()):
                break
            continue  # repeats the saved rows already hold
        train_idx, test_idx, forest_seed = repeat_draws(preset, held_out, repeat, train, test)
        for name in todo:
            columns = sets[name]
            classes, proba = forest_votes(
                train[columns].to_numpy()[train_idx],
                train.region.to_numpy()[train_idx],
                test[columns].to_numpy(),
                preset,
                forest_seed,
                n_jobs,
            )
            natural = decide_proba(classes, proba, preset.confidence_threshold)
            balanced = Decisions(
                natural.region[test_idx], natural.confidence[test_idx], natural.kept[test_idx]
            )
            truth = test.region.to_numpy()[test_idx]
            rows.append(
                score_repeat(
                    held_out, repeat, name, truth, balanced, natural.kept, frames_total, fps, regions
                )
            )
            grown[name] += 1
        if on_repeat is not None:
            on_repeat(_as_results(rows, sets, columns_out))
    return _as_results(rows, sets, columns_out)


def _as_results(rows: list[dict], sets: dict, columns: list[str]) -> pd.DataFrame:
    order = list(sets)
    rows = sorted(rows, key=lambda r: (r["repeat"], order.index(r["features"])))  # as a run from repeat 0
    return pd.DataFrame(rows, columns=columns)


def _done_rows(done: pd.DataFrame | None, held_out: str, sets: dict) -> list[dict]:
    """``loso_fold``'s earlier results as rows, refused unless they are this driver's and each
    feature set's are its repeats 0 .. k-1."""
    if done is None or done.empty:
        return []
    whole = set(done.driver.astype(str)) == {held_out} and set(done.features) <= set(sets)
    for _, repeats in done.groupby("features").repeat:
        whole = whole and sorted(repeats) == list(range(len(repeats)))
    if not whole:
        raise ValueError(
            f"done: not repeats 0..k-1 of driver {held_out} for each of the feature sets {sorted(sets)}"
        )
    return done.to_dict("records")
