"""Beyond the paper: from per-frame decisions to glances, and the glance metrics that analysts of
driver distraction report: :mod:`.segmentation` (runs of frames), :mod:`.hmm` (the temporal models),
:mod:`.matching` (glance-level scores) and :mod:`.metrics` (per drive and over a population).

A *glance* is a maximal run of consecutive video frames given the same gaze region; it spans the
half-open frame interval ``[start_frame, end_frame)``, so ``duration_s = (end_frame - start_frame)
/ fps``. Runs break at frames without a region and at frames the video does not have. Applied to
the annotation's region of every frame, the same segmentation gives the reference glances.

The paper keeps a decision only when its confidence ``p1 / p2`` exceeds 10: about one frame in
fourteen, so its decisions alone make glances of one frame (``"kept"`` below). Frames without a
confident decision, and frames without features (no face or no pupils), are filled by one of four
temporal models (:data:`METHODS`):

``"all"``
    every decision, none dropped (the forest's top class on every frame with features); no fill.
``"hold"``
    hysteresis: the last confident decision holds, through frames without features too, until a
    confident decision for another region; nothing before the first confident decision.
``"viterbi"``
    a hidden Markov model over the six regions, decoded with the Viterbi algorithm (the single
    likeliest sequence of regions). Transitions
    and how often each region's frames lack features come from the training drivers' annotated
    glances (:func:`estimate_prior`); a frame with features emits the forest's class
    probabilities, which are proportional to the likelihood because the forest trains on
    class-balanced frames; a frame without features emits "no features", which is likelier for
    regions the face turns away for. Each region's glances last at least the shortest 5% of the
    training drivers' glances of it (a row of states the chain passes through), so one wrong
    frame cannot make a glance. Emissions can be raised to an ``emission_weight`` below 1 to trust
    the chain more; leave-one-driver-out on a rendered 36-driver population chose 1 for every
    driver (``benchmarks/glance_metrics.py``).
``"posterior"``
    the same model decoded frame by frame (posterior decoding): each frame takes the region of
    highest probability given the whole drive, from the forward-backward algorithm
    (:func:`region_posteriors`). It maximises the expected number of frames right, where Viterbi
    maximises the probability of the whole sequence; so it does not give up a short glance
    between two others whenever one path through them is likelier than each of the rest. Same
    model, no parameter of its own (:data:`DEFAULT_METHOD`).

Analysts' metrics follow the NHTSA visual-manual guidelines' vocabulary: eyes-off-road time is
the total duration of glances to any region but the road (:data:`OFF_ROAD`), and a long glance
is an off-road glance of more than 2 s.
"""

from gaze_pipeline.glances.hmm import (
    DEFAULT_METHOD,
    FLAG_COLUMNS,
    METHODS,
    FrameObservations,
    TemporalPrior,
    confident_codes,
    drive_glances,
    estimate_prior,
    every_decision_codes,
    hold_codes,
    method_codes,
    observations_from_decisions,
    posterior_codes,
    predicted_glances,
    region_posteriors,
    timeline,
    viterbi_codes,
)
from gaze_pipeline.glances.matching import SCORE_COLUMNS, glance_confusion, glance_scores, match_glances
from gaze_pipeline.glances.metrics import (
    EYES_OFF_ROAD_COLUMNS,
    LONG_GLANCE_S,
    OFF_ROAD,
    describe_eyes_off_road,
    drive_glance_tables,
    drive_metrics,
    eyes_off_road_table,
    metrics_side_by_side,
    population_summary,
)
from gaze_pipeline.glances.segmentation import (
    GLANCE_COLUMNS,
    NO_REGION,
    annotated_codes,
    label_codes,
    reference_glances,
    region_codes,
    segment,
)

__all__ = [
    "DEFAULT_METHOD",
    "EYES_OFF_ROAD_COLUMNS",
    "FLAG_COLUMNS",
    "FrameObservations",
    "GLANCE_COLUMNS",
    "LONG_GLANCE_S",
    "METHODS",
    "NO_REGION",
    "OFF_ROAD",
    "SCORE_COLUMNS",
    "TemporalPrior",
    "annotated_codes",
    "confident_codes",
    "describe_eyes_off_road",
    "drive_glance_tables",
    "drive_glances",
    "drive_metrics",
    "estimate_prior",
    "every_decision_codes",
    "eyes_off_road_table",
    "glance_confusion",
    "glance_scores",
    "hold_codes",
    "label_codes",
    "match_glances",
    "method_codes",
    "metrics_side_by_side",
    "observations_from_decisions",
    "population_summary",
    "posterior_codes",
    "predicted_glances",
    "reference_glances",
    "region_codes",
    "region_posteriors",
    "segment",
    "timeline",
    "viterbi_codes",
]
