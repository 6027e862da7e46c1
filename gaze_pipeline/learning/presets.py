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
    stop_spread : float, optional
        ``table_stop``'s rule (:data:`TABLE_STOP`): each feature set of a fold stops repeating once
        the standard error of the fold's mean of each score in the paper's table (kept accuracy,
        kept share, every-decision accuracy) is at most this fraction of that figure's spread
        between drivers (folds already grown and this one), after at least ``min_repeats`` and at
        most ``repeats``; ``stop_se`` is its bound while the spread is unknown. ``None``: not this
        rule.
    min_folds : int
        Drivers (the fold's own included) that must define a figure's spread before ``stop_spread``
        uses it.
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
    stop_spread: float | None = None
    min_folds: int = 5

    def __post_init__(self) -> None:
        compared_features(self.eyelids)  # validates
        if self.normalisation not in NORMALISATIONS:
            raise ValueError(f"normalisation must be one of {NORMALISATIONS}, not {self.normalisation!r}")
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, not {self.engine!r}")
        for name in ("n_estimators", "max_depth", "repeats"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, not {getattr(self, name)}")
        for name in ("stop_se", "stop_spread"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"the stopping rule's {name} must be > 0, not {value}")
        if self.stop_spread is not None and self.stop_se is None:
            raise ValueError(
                "the stopping rule's stop_spread needs stop_se (its bound while the spread is unknown)"
            )
        if self.stop_se is not None:
            if self.min_repeats < 2:
                raise ValueError(
                    f"the stopping rule's min_repeats must be at least 2 (a standard error needs two), "
                    f"not {self.min_repeats}"
                )
            if self.min_repeats > self.repeats:
                raise ValueError(
                    f"the stopping rule's min_repeats ({self.min_repeats}) is above repeats "
                    f"({self.repeats}), its maximum"
                )
        if self.stop_spread is not None and self.min_folds < 2:
            raise ValueError(
                "the stopping rule's min_folds must be at least 2 (a spread needs two drivers), "
                f"not {self.min_folds}"
            )

    def as_dict(self) -> dict:
        return asdict(self)


TABLE_STOP = Preset(
    n_estimators=2000,
    max_depth=25,
    repeats=100,
    confidence_threshold=10.0,
    stop_se=0.005,
    min_repeats=5,
    stop_spread=0.2,
    min_folds=5,
)
"""``table_stop``: the paper's forests and threshold; a fold's repeats stop when the table is precise
enough (issue 48).

Each headline figure of the paper's table is a mean over the N drivers of a per-driver mean over
repeats, ``F = (1/N) sum_d m_d`` (:func:`~gaze_pipeline.evaluation.overall`): kept accuracy, kept
share and every-decision accuracy per feature set, and, from the per-driver increase (head + eye
minus head), the owl and lizard groups' mean increases and r(owlness, increase). Two things make F
uncertain. The drivers: another N drivers give another F, with a standard error ``sigma / sqrt N``,
sigma the figure's spread (sd) between drivers; no repeat reduces it. The forests: driver d's mean
over its n_d repeats carries a standard error ``se_d = s_d / sqrt n_d`` (s_d: the sd of its
repeats), so F carries ``sqrt(sum_d se_d**2) / N`` from the forests' randomness. Requiring every
fold's ``se_d <= c * sigma`` bounds the forests' part by ``c * sigma / sqrt N``: a fraction c of the
drivers' part, whatever N, and fold by fold, so a fold can stop without waiting for the others.
The two add as variances, so the figure's whole standard error is at most ``sqrt(1 + c**2)`` times
the drivers' alone: with ``c = 0.2`` (``stop_spread``) the forests add at most 2% to it, and a
figure's forests' part is a fifth of the uncertainty its table states anyway. The same c for every
figure: no figure is worth more repeats than another for its own sake.

A feature set's repeats enter its kept accuracy, kept share and every-decision accuracy, and the
two accuracies enter the increase too. An increase's standard error in a fold is
``sqrt(se_head**2 + se_head_eye**2)``, so bounding each set's by ``c * sigma_increase / sqrt 2``
bounds the increase's by ``c * sigma_increase``; a group's mean increase is a mean over its drivers
like F, and r(owlness, increase) moves by the noise in the increases, which is then a fraction c of
their spread. So each score of a set repeats until its fold standard error is at most c times the
smallest spread among the figures it enters (:func:`~gaze_pipeline.learning.stopping.table_bounds`).

sigma comes from the folds already grown and this fold's means so far (folds run one at a time;
through Dagster, from the ``loso_folds`` partitions grown with the same preset, drivers and
features). Until 5 drivers (``min_folds``) define it, an sd over fewer drivers is known to worse
than a third of itself, and a set stops as ``paper_stop``'s does (standard error of its kept
accuracy under half a point, ``stop_se``). At least 5 repeats (``min_repeats``), as ``paper_stop``:
an sd from fewer has fewer than 4 degrees of freedom. At most the paper's 100 (``repeats``). A kept
accuracy that no repeat defines (the driver kept no decision) is in no kept figure and does not
hold its set back. Each set's repeats are the first ones of ``paper``'s, draw for draw, as with
``paper_stop``; where a set stops depends on the folds grown before it, and the repeats used are in
the results. So the hours depend on the folds' order: a fold far from the others, grown before the
population's other outliers, sees a small spread and runs on the floor. Replayed on the paper-size
record (10.4 h in its order, 13.7 h median over random orders, every figure within half a point):
docs/results/2026-12-24-stopping-rule.md.
"""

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
    # The paper's forests and threshold; each feature set of each fold repeats until the forests'
    # randomness is a fifth of each table figure's spread between drivers (5 to 100 repeats).
    "table_stop": TABLE_STOP,
}
