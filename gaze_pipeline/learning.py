"""Steps 5 and 6 of the pipeline: classification and decision pruning (paper, "Classification and
Decision Pruning"), and the leave-one-driver-out protocol of its "Results".

A random forest (scikit-learn, depth 25, 2000 trees in the paper) gives class probabilities as the
mean of its trees'; the decision is the top class and its confidence the ratio of the top two
probabilities; decisions with a confidence of at most the threshold (10) are dropped. For each
held-out driver the forest trains on every other eligible driver with the classes balanced by
random sub-sampling, and is tested on the held-out driver with the classes balanced by
super-sampling; the protocol repeats with fresh randomness, for head features alone and for head
and eye features.

What it costs at the paper's size, and what the faster paths change: ``benchmarks/protocol_cost.py``
and docs/protocol.md. A fold grows its forest a chunk of trees at a time, adds the chunk's votes on
the held-out driver and drops the trees, so memory stays flat whatever the forest size; with
scikit-learn the votes are bit for bit those of one forest grown at once.
"""

import itertools
import zlib
from collections import Counter
from dataclasses import asdict, dataclass, replace

import numpy as np
import pandas as pd
from sklearn.ensemble import RandomForestClassifier
from sklearn.metrics import confusion_matrix

from gaze_pipeline.annotations import REGIONS
from gaze_pipeline.features import EYE_FEATURES, EYELID_FEATURES, EYELIDS, HEAD_FEATURES, HEAD_POSE_FEATURES


def compared_features(eyelids: str = "head", geometric: bool = False) -> dict[str, list[str]]:
    """The two feature sets the protocol compares, ``head`` and ``head_eye``.

    Parameters
    ----------
    eyelids : {"head", "eye"}, default "head"
        Which pose the eye-contour landmarks 36-47 count toward. ``"head"`` is the paper's split:
        head pose is all 68 landmarks. ``"eye"`` leaves head pose the 56 other landmarks, so the
        increase from eye pose includes what the lids say about where the eyes point. Head + eye is
        all 68 landmarks and both pupils either way.
    geometric : bool, default False
        Also ``head_geometric`` (yaw, pitch, roll by ``solvePnP``, the paper's geometric
        alternative) and ``head_geometric_eye`` (those and both pupils). The ``features`` table
        does not carry the angles: merge :func:`~gaze_pipeline.features.head_pose_table` into it
        first.
    """
    if eyelids not in EYELIDS:
        raise ValueError(f"eyelids must be one of {EYELIDS}, not {eyelids!r}")
    head = [f for f in HEAD_FEATURES if eyelids == "head" or f not in EYELID_FEATURES]
    sets = {"head": head, "head_eye": list(HEAD_FEATURES) + list(EYE_FEATURES)}
    if geometric:
        sets |= {
            "head_geometric": list(HEAD_POSE_FEATURES),
            "head_geometric_eye": list(HEAD_POSE_FEATURES) + list(EYE_FEATURES),
        }
    return sets


#: The paper's feature sets.
FEATURE_SETS = compared_features("head")


#: Forest engines; ``sklearn`` gives the paper's statistic.
ENGINES = ("sklearn", "ydf", "onedal", "onedal_hist")

#: Trees grown, scored and dropped at a time (memory per worker is that of this many trees).
TREE_CHUNK = 200


@dataclass(frozen=True)
class Preset:
    """Forest size and protocol.

    Attributes
    ----------
    n_estimators : int
        Trees per forest (paper: 2000).
    max_depth : int
        Tree depth (paper: 25).
    repeats : int
        Repeats of each fold with fresh randomness (paper: 100).
    confidence_threshold : float
        Decisions with ``p1 / p2 <=`` this are dropped (paper: 10).
    seed : int
        Root of every random draw: the same preset and data give the same results.
    eyelids : {"head", "eye"}
        Which pose the eye-contour landmarks count toward (paper: head); see
        :func:`compared_features`.
    engine : {"sklearn", "ydf", "onedal", "onedal_hist"}
        The forest: scikit-learn's ``RandomForestClassifier`` (the paper's statistic); Yggdrasil
        Decision Forests' random forest with averaged probabilities (``winner_take_all=False``,
        ``min_examples=1``; information gain rather than Gini, other random draws); Intel
        oneDAL's through scikit-learn-intelex (:func:`onedal_forest`: scikit-learn's algorithm,
        other random draws); or oneDAL's with its default 256 histogram bins per feature, which
        searches fewer split points (about twice as fast as ``onedal`` at the paper's size).
    stop_se : float, optional
        The repeat-stopping rule: each feature set of a fold stops repeating once the standard
        error of its mean accuracy is below ``stop_se`` (a fraction: 0.005 is half a point), after
        at least ``min_repeats`` repeats and at most ``repeats``; the fold ends when every set has
        stopped. ``None``: always ``repeats``. Each set's repeats are the first ones of the full
        protocol's, draw for draw.
    min_repeats : int
        Repeats before the stopping rule is first checked.
    """

    n_estimators: int
    max_depth: int = 25
    repeats: int = 100
    confidence_threshold: float = 10.0
    seed: int = 0
    eyelids: str = "head"
    engine: str = "sklearn"
    stop_se: float | None = None
    min_repeats: int = 5

    def __post_init__(self) -> None:
        compared_features(self.eyelids)  # validates
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, not {self.engine!r}")
        if self.stop_se is not None and not (self.stop_se > 0 and 2 <= self.min_repeats <= self.repeats):
            raise ValueError("the stopping rule needs stop_se > 0 and 2 <= min_repeats <= repeats")

    def as_dict(self) -> dict:
        return asdict(self)


PRESETS = {
    "paper": Preset(n_estimators=2000, max_depth=25, repeats=100, confidence_threshold=10.0),
    # Minutes on 2 cores for the demo's population; the same protocol, smaller forests, fewer repeats.
    "quick": Preset(n_estimators=60, max_depth=25, repeats=3, confidence_threshold=10.0),
    # The paper's forests and threshold; each feature set of each fold repeats until the standard
    # error of its mean accuracy is under half a point (at least 5, at most 100 repeats): the first
    # repeats of `paper`, draw for draw, and the repeats used are in the results.
    "paper_stop": Preset(
        n_estimators=2000, max_depth=25, repeats=100, confidence_threshold=10.0, stop_se=0.005, min_repeats=5
    ),
}


def frame_rate(frame: np.ndarray, timestamp_s: np.ndarray) -> float:
    """A video's frame rate from a table's frame indices and timestamps (``timestamp_s = frame /
    fps``); 30 when the table has no frame after the first."""
    frame, timestamp_s = np.asarray(frame, float), np.asarray(timestamp_s, float)
    later = frame > 0
    if not later.any():
        return 30.0
    return float(np.median(frame[later] / timestamp_s[later]))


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


def train_forest(X: np.ndarray, y: np.ndarray, preset: Preset, random_state: int, n_jobs: int = 1):
    """Step 5: a random forest of the preset's size and engine; probabilities are the mean of the
    trees'."""
    if preset.engine == "ydf":
        return YdfForest.fit(X, y, preset.n_estimators, preset.max_depth, random_state, n_jobs)
    if preset.engine in ("onedal", "onedal_hist"):
        bins = len(X) if preset.engine == "onedal" else 0  # 0: oneDAL's default 256
        return onedal_forest(preset.n_estimators, preset.max_depth, random_state, n_jobs, bins).fit(X, y)
    forest = RandomForestClassifier(
        n_estimators=preset.n_estimators, max_depth=preset.max_depth, random_state=random_state, n_jobs=n_jobs
    )
    return forest.fit(X, y)


def forest_votes(
    X: np.ndarray,
    y: np.ndarray,
    X_test: np.ndarray,
    preset: Preset,
    random_state: int,
    n_jobs: int = 1,
    chunk: int = TREE_CHUNK,
    on_chunk=None,
) -> tuple[np.ndarray, np.ndarray]:
    """The classes and mean class probabilities on ``X_test`` of a forest of the preset's size
    trained on ``X, y``, grown ``chunk`` trees at a time: each chunk votes and is dropped, so memory
    is that of one chunk whatever the forest size.

    With scikit-learn the chunks continue one random stream and the votes are summed tree by tree
    in order: the result equals ``train_forest(...).predict_proba(X_test)`` with ``n_jobs=1``, bit
    for bit. With ydf and oneDAL each chunk is a forest of its own seed (other draws).
    ``on_chunk``, if given, is called with each chunk's forest before it is dropped.
    """
    n = preset.n_estimators
    stream = np.random.RandomState(random_state)
    X_test = np.ascontiguousarray(X_test, dtype=np.float32)
    total = classes = None
    grown = 0
    while grown < n:
        k = min(chunk, n - grown)
        if preset.engine != "sklearn":
            part = train_forest(X, y, replace(preset, n_estimators=k), int(stream.randint(2**31 - 1)), n_jobs)
            votes = part.predict_proba(X_test) * k
        else:
            part = RandomForestClassifier(
                n_estimators=k, max_depth=preset.max_depth, random_state=stream, n_jobs=n_jobs
            ).fit(X, y)
            votes = np.zeros((len(X_test), len(part.classes_)))
            for tree in part.estimators_:
                votes += tree.predict_proba(X_test, check_input=False)
        if on_chunk is not None:
            on_chunk(part)  # e.g. to measure it before it is dropped
        if total is None:
            classes, total = part.classes_, votes
        else:
            total += votes
        grown += k
        del part
    return classes, total / n


def onedal_forest(n_estimators: int, max_depth: int, random_state: int, n_jobs: int = 1, n_samples: int = 0):
    """Intel oneDAL's random forest (scikit-learn-intelex), set up as scikit-learn's: Gini,
    bootstrap samples of the training size, ``sqrt`` of the features tried per split, leaves down to
    one frame, the same depth counting, class probabilities averaged over the trees.

    oneDAL searches splits over histogram bins (256 by default, which moves split points); with at
    least ``n_samples`` bins every distinct value of a feature is a bin of its own, so the search is
    over the same candidate splits as scikit-learn's.

    Parameters
    ----------
    n_estimators, max_depth : int
        Trees, and their depth in scikit-learn's counting (the root is depth 0).
    random_state : int
        The forest's seed (oneDAL's own stream: not the trees scikit-learn grows from it).
    n_jobs : int, default 1
        Threads.
    n_samples : int, default 0
        Training frames the forest will be fitted on: the bins asked for (at least 256).

    Returns
    -------
    sklearnex.ensemble.RandomForestClassifier
        Unfitted; ``fit(X, y)``, ``classes_`` and ``predict_proba`` as scikit-learn's.
    """
    from sklearnex.ensemble import RandomForestClassifier as OneDalForest

    return OneDalForest(
        n_estimators=n_estimators,
        max_depth=max_depth,
        random_state=int(random_state),
        n_jobs=n_jobs,
        max_bins=max(256, int(n_samples)),
    )


class YdfForest:
    """A Yggdrasil Decision Forests random forest behind ``classes_`` and ``predict_proba``: trees of
    the same depth as scikit-learn's ``max_depth`` (ydf counts the root as depth 1), leaves down to
    one example, ``sqrt`` of the features tried per split, and class probabilities averaged over
    the trees (``winner_take_all=False``)."""

    def __init__(self, model, classes: np.ndarray, n_features: int):
        self.model = model
        self.n_features = n_features
        self.classes_ = classes
        self._order = None

    @classmethod
    def fit(cls, X, y, n_estimators: int, max_depth: int, random_state: int, n_jobs: int = 1) -> "YdfForest":
        import ydf

        ydf.verbose(0)
        X = np.asarray(X, dtype=np.float32)
        data = {f"f{i}": X[:, i] for i in range(X.shape[1])} | {"label": np.asarray(y).astype(str)}
        learner = ydf.RandomForestLearner(
            label="label",
            num_trees=n_estimators,
            max_depth=max_depth + 1,
            min_examples=1,
            winner_take_all=False,
            compute_oob_performances=False,
            random_seed=int(random_state),
            num_threads=max(1, n_jobs),
            pure_serving_model=True,
            keep_non_leaf_label_distribution=False,
        )
        model = learner.train(data)
        return cls(model, np.array(sorted(model.label_classes()), dtype=object), X.shape[1])

    def predict_proba(self, X) -> np.ndarray:
        X = np.asarray(X, dtype=np.float32)
        proba = np.asarray(self.model.predict({f"f{i}": X[:, i] for i in range(X.shape[1])}))
        labels = list(self.model.label_classes())
        if proba.ndim == 1:  # two classes: ydf returns the probability of the second
            proba = np.stack([1 - proba, proba], axis=1)
        return proba[:, [labels.index(c) for c in self.classes_]]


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
    X, y = _training_set(features, drivers, preset, salt, feature_set)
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
    chunk by chunk and dropped (:func:`forest_votes`): flat memory, the same probabilities."""
    X, y = _training_set(features, drivers, preset, salt, feature_set)
    return forest_votes(X, y, X_test, preset, int(preset.seed), n_jobs)


def decisions_for_driver(
    features: pd.DataFrame, driver: str, eligible: list[str], preset: Preset, salt: int = 2
) -> pd.DataFrame:
    """What a deployed system outputs for ``driver``: per usable frame, the region and confidence of a
    head + eye forest trained on every other eligible driver (:func:`votes_on_drivers`).

    Returns
    -------
    DataFrame
        One row per frame of ``driver`` in ``features``: ``frame``, ``timestamp_s``, ``region``,
        ``confidence`` (p1 / p2), ``kept`` (above the preset's threshold), ``true_region`` (the
        glance label's region, ``None`` where unlabelled) and ``proba_<region>`` for each of
        ``REGIONS`` (the forest's class probabilities, which the glance HMM of
        :mod:`gaze_pipeline.glances` smooths over time).
    """
    mine = features[features.driver.astype(str) == driver]
    others = [d for d in eligible if d != driver]
    columns = compared_features(preset.eyelids)["head_eye"]
    classes, proba = votes_on_drivers(features, others, mine[columns].to_numpy(), preset, salt=salt)
    d = decide_proba(classes, proba, preset.confidence_threshold)
    return pd.DataFrame(
        {
            "frame": mine.frame.to_numpy(),
            "timestamp_s": mine.timestamp_s.to_numpy(),
            "region": d.region.astype(str),
            "confidence": d.confidence,
            "kept": d.kept,
            "true_region": mine.region.to_numpy(dtype=object, na_value=None),
        }
        | {f"proba_{r}": proba[:, list(classes).index(r)] if r in classes else 0.0 for r in REGIONS}
    )


def _seed(preset: Preset, driver: str, repeat: int) -> np.random.Generator:
    return np.random.default_rng([preset.seed, zlib.crc32(driver.encode()), repeat])


#: Confidence thresholds at which every fold also scores its decisions, for the trade-off between
#: accuracy and the share of decisions kept (the paper's threshold of 10 is one point of it).
CONFIDENCE_SWEEP = (2.0, 5.0, 10.0, 20.0, 50.0)

RESULT_COLUMNS = (
    ["driver", "repeat", "features", "accuracy", "kept_share", "decisions", "kept_decisions"]
    + [f"accuracy_{r}" for r in REGIONS]
    + ["natural_kept_share", "decision_rate_detected_hz", "decision_rate_all_hz", "accuracy_all"]
    + [f"{m}_above_{t:g}" for t in CONFIDENCE_SWEEP for m in ("accuracy", "kept_share")]
    + [f"confusion_{t}__{p}" for t in REGIONS for p in REGIONS]
)


def combine_folds(folds: pd.DataFrame, eligible: list[str]) -> pd.DataFrame:
    """The eligible drivers' fold results (:func:`loso_fold`) as one table of :data:`RESULT_COLUMNS`.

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
    results = results.reindex(columns=list(RESULT_COLUMNS))
    always = [c for c in RESULT_COLUMNS if not c.startswith("accuracy") or c == "accuracy_all"]
    gaps = results[always].isna()
    if gaps.any().any():
        stale = sorted(results.driver[gaps.any(axis=1)].unique())
        raise ValueError(
            f"loso_folds for {', '.join(stale)} lack columns this version writes "
            f"({', '.join(gaps.columns[gaps.any()])}): written by an older gaze-pipeline; "
            "rematerialize those partitions"
        )
    return results


def empty_results() -> pd.DataFrame:
    """:func:`loso_fold`'s table without a row (a driver that is not eligible), with its column types:
    a column of nothing but nulls would not combine with the other drivers' in a hive read."""
    ints = {"repeat", "decisions", "kept_decisions"}

    def dtype(column: str) -> str:
        if column in ("driver", "features"):
            return "str"
        return "int64" if column in ints or column.startswith("confusion_") else "float64"

    return pd.DataFrame({c: pd.Series(dtype=dtype(c)) for c in RESULT_COLUMNS})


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
        Cores per forest (the results do not depend on it).
    done : DataFrame, optional
        This fold's results for its first repeats (each feature set's ``0 .. k-1``, as this function
        returned them, e.g. saved by a run that stopped): each set goes on from its repeat ``k``
        with the same draws, the stopping rule counts them, and the result includes them.

    Returns
    -------
    DataFrame
        One row per (repeat, feature set), columns :data:`RESULT_COLUMNS`: ``accuracy`` over kept
        decisions on the class-balanced test set, per-region accuracy, ``kept_share``; the rates
        in decisions per second over the driver's own (unbalanced) usable frames and over all frames
        of the video; ``accuracy_all`` over every decision, none dropped; ``accuracy_above_<t>``
        and ``kept_share_above_<t>`` at each threshold of :data:`CONFIDENCE_SWEEP`; confusion
        counts ``confusion_<true>__<predicted>`` of kept decisions. With the preset's stopping rule,
        each feature set's repeats until it is met for that set (so the sets may differ in repeats).
    """
    train, test = fold_data(features, held_out, eligible)
    sets = feature_sets or compared_features(preset.eyelids)
    rows = _done_rows(done, held_out, sets)
    grown = {name: sum(r["features"] == name for r in rows) for name in sets}
    for repeat in range(preset.repeats):
        # Each feature set repeats until its own mean is settled: a settled set gains nothing from
        # more forests, and a fold's cost is its unsettled sets'.
        stopped = settled(rows, preset.stop_se, preset.min_repeats) if preset.stop_se is not None else set()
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
            rows.append(_score(held_out, repeat, name, truth, balanced, natural.kept, frames_total, fps))
            grown[name] += 1
    order = list(sets)
    rows.sort(key=lambda r: (r["repeat"], order.index(r["features"])))  # as a run from repeat 0
    return pd.DataFrame(rows, columns=list(RESULT_COLUMNS))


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


def _score(driver, repeat, name, truth, d: Decisions, natural_kept, frames_total, fps) -> dict:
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
    for r in REGIONS:
        row[f"accuracy_{r}"] = accuracy(kept & (truth == r))
    # scikit-learn refuses an empty input: with nothing kept, every count is 0.
    counts = (
        confusion_matrix(truth[kept], d.region[kept], labels=list(REGIONS))
        if kept.any()
        else np.zeros((len(REGIONS), len(REGIONS)), int)
    )
    for (i, t), (j, p) in itertools.product(enumerate(REGIONS), repeat=2):
        row[f"confusion_{t}__{p}"] = int(counts[i, j])
    return row
