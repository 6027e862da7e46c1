"""The evaluation presets (the paper's forests and repeats, with or without the stopping rule, and a
quick one) and the forest engines they can run on."""

from dataclasses import asdict, dataclass

from gaze_pipeline.features import NORMALISATIONS
from gaze_pipeline.learning.feature_sets import compared_features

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
    normalisation : {"paper", "driver_median"}
        How features are made comparable across drivers
        (:data:`~gaze_pipeline.features.NORMALISATIONS`); ``"paper"`` is the paper's method exactly.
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
    normalisation: str = "paper"

    def __post_init__(self) -> None:
        compared_features(self.eyelids)  # validates
        if self.normalisation not in NORMALISATIONS:
            raise ValueError(f"normalisation must be one of {NORMALISATIONS}, not {self.normalisation!r}")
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
