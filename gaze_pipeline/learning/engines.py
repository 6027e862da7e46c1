"""The forest engines: scikit-learn's random forest (the paper's), Intel oneDAL's (exact or with
histogram bins) and Yggdrasil Decision Forests, grown a chunk of trees at a time."""

from dataclasses import replace

import numpy as np
from sklearn.ensemble import RandomForestClassifier

from gaze_pipeline.learning.presets import TREE_CHUNK, Preset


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
