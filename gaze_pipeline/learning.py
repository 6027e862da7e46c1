"""Steps 5 and 6 of the pipeline: classification and decision pruning (paper, "Classification and
Decision Pruning"), and the leave-one-driver-out protocol of its "Results".

A random forest (scikit-learn, depth 25, 2000 trees in the paper) gives class probabilities as the
mean of its trees'; the decision is the top class and its confidence the ratio of the top two
probabilities; decisions with a confidence of at most the threshold (10) are dropped. For each
held-out driver the forest trains on every other eligible driver with the classes balanced by
random sub-sampling, and is tested on the held-out driver with the classes balanced by
super-sampling; the protocol repeats with fresh randomness, for head features alone and for head
and eye features.
"""

import zlib
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from sklearn.ensemble import RandomForestClassifier

from .features import EYE_FEATURES, EYELID_FEATURES, EYELIDS, HEAD_FEATURES
from .glances import REGIONS


def compared_features(eyelids: str = "head") -> dict[str, list[str]]:
    """The two feature sets the protocol compares, ``head`` and ``head_eye``.

    Parameters
    ----------
    eyelids : {"head", "eye"}, default "head"
        Which pose the eye-contour landmarks 36-47 count toward. ``"head"`` is the paper's split:
        head pose is all 68 landmarks. ``"eye"`` leaves head pose the 56 other landmarks, so the
        increase from eye pose includes what the lids say about where the eyes point. Head + eye is
        all 68 landmarks and both pupils either way.
    """
    if eyelids not in EYELIDS:
        raise ValueError(f"eyelids must be one of {EYELIDS}, not {eyelids!r}")
    head = [f for f in HEAD_FEATURES if eyelids == "head" or f not in EYELID_FEATURES]
    return {"head": head, "head_eye": list(HEAD_FEATURES) + list(EYE_FEATURES)}


#: The paper's feature sets.
FEATURE_SETS = compared_features("head")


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
    """

    n_estimators: int
    max_depth: int = 25
    repeats: int = 100
    confidence_threshold: float = 10.0
    seed: int = 0
    eyelids: str = "head"

    def __post_init__(self) -> None:
        compared_features(self.eyelids)  # validates

    def as_dict(self) -> dict:
        return asdict(self)


PRESETS = {
    "paper": Preset(n_estimators=2000, max_depth=25, repeats=100, confidence_threshold=10.0),
    # Minutes on 2 cores for the demo's population; the same protocol, smaller forests, fewer repeats.
    "quick": Preset(n_estimators=60, max_depth=25, repeats=3, confidence_threshold=10.0),
}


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


def decide(forest: RandomForestClassifier, X: np.ndarray, threshold: float) -> Decisions:
    """Step 6: the top class, its confidence, and whether it survives the confidence threshold."""
    proba = forest.predict_proba(X)
    confidence = confidence_ratio(proba)
    return Decisions(forest.classes_[np.argmax(proba, axis=1)], confidence, confidence > threshold)


def train_forest(X: np.ndarray, y: np.ndarray, preset: Preset, random_state: int, n_jobs: int = 1):
    """Step 5: a random forest of the preset's size; probabilities are the mean of the trees'."""
    forest = RandomForestClassifier(
        n_estimators=preset.n_estimators, max_depth=preset.max_depth, random_state=random_state, n_jobs=n_jobs
    )
    return forest.fit(X, y)


def train_on_drivers(
    features: pd.DataFrame, drivers: list[str], preset: Preset, salt: int, feature_set: str = "head_eye"
) -> tuple[RandomForestClassifier, int]:
    """A forest on the given drivers' labelled frames, classes balanced by random sub-sampling.

    Returns the forest and the number of training frames; ``salt`` separates the random draws of
    different uses of the same preset.
    """
    data = features[features.driver.astype(str).isin(drivers) & features.region.notna()]
    if data.empty:
        raise ValueError(f"no labelled frames for drivers {drivers}")
    rng = np.random.default_rng([preset.seed, salt])
    idx = balance_by_subsampling(data.region.to_numpy(), rng)
    columns = compared_features(preset.eyelids)[feature_set]
    forest = train_forest(
        data[columns].to_numpy()[idx], data.region.to_numpy()[idx], preset, int(preset.seed)
    )
    return forest, len(idx)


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


def loso_fold(
    features: pd.DataFrame,
    held_out: str,
    eligible: list[str],
    preset: Preset,
    frames_total: int,
    fps: float = 30.0,
    n_jobs: int = 1,
    feature_sets: dict[str, list[str]] | None = None,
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

    Returns
    -------
    DataFrame
        One row per (repeat, feature set), columns :data:`RESULT_COLUMNS`: ``accuracy`` over kept
        decisions on the class-balanced test set, per-region accuracy, ``kept_share``; the rates
        in decisions per second over the driver's own (unbalanced) usable frames and over all frames
        of the video; ``accuracy_all`` over every decision, none dropped; ``accuracy_above_<t>``
        and ``kept_share_above_<t>`` at each threshold of :data:`CONFIDENCE_SWEEP`; confusion
        counts ``confusion_<true>__<predicted>`` of kept decisions.
    """
    if held_out not in eligible:
        raise ValueError(f"driver {held_out} is not eligible for evaluation")
    data = features[features.region.notna()]
    train = data[data.driver.isin([d for d in eligible if d != held_out])]
    test = data[data.driver == held_out]
    if train.empty:
        raise ValueError("no other eligible driver to train on")
    rows = []
    for repeat in range(preset.repeats):
        rng = _seed(preset, held_out, repeat)
        train_idx = balance_by_subsampling(train.region.to_numpy(), rng)
        test_idx = balance_by_supersampling(test.region.to_numpy(), rng)
        forest_seed = int(rng.integers(2**31 - 1))
        for name, columns in (feature_sets or compared_features(preset.eyelids)).items():
            forest = train_forest(
                train[columns].to_numpy()[train_idx],
                train.region.to_numpy()[train_idx],
                preset,
                forest_seed,
                n_jobs,
            )
            X_test = test[columns].to_numpy()
            natural = decide(forest, X_test, preset.confidence_threshold)
            balanced = Decisions(
                natural.region[test_idx], natural.confidence[test_idx], natural.kept[test_idx]
            )
            truth = test.region.to_numpy()[test_idx]
            rows.append(_score(held_out, repeat, name, truth, balanced, natural.kept, frames_total, fps))
    return pd.DataFrame(rows, columns=list(RESULT_COLUMNS))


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
        k = kept & (truth == r)
        row[f"accuracy_{r}"] = accuracy(k)
        for p in REGIONS:
            row[f"confusion_{r}__{p}"] = int((k & (d.region == p)).sum())
    return row
