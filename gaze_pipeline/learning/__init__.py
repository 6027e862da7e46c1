"""Steps 5 and 6 of the pipeline: classification and decision pruning (paper, "Classification and
Decision Pruning"), and the leave-one-driver-out protocol of its "Results".

A random forest (scikit-learn, depth 25, 2000 trees in the paper) gives class probabilities as the
mean of its trees'; the decision is the top class and its confidence the ratio of the top two
probabilities; decisions with a confidence of at most the threshold (10) are dropped. For each
held-out driver the forest trains on every other eligible driver with the classes balanced by
random sub-sampling, and is tested on the held-out driver with the classes balanced by
super-sampling; the protocol repeats with fresh randomness, for head features alone and for head
and eye features.

Modules: :mod:`.feature_sets`, :mod:`.presets`, :mod:`.engines`, :mod:`.scoring` (decision pruning
and the scores of a repeat), :mod:`.loso` (the protocol), :mod:`.stopping` (the repeat-stopping
rules) and :mod:`.forest_store` (the deployable forest on disk). What it costs at the paper's size,
and what the faster paths change: ``benchmarks/protocol_cost.py``, docs/protocol.md and the cost
runs in docs/results/. A fold grows its forest a chunk of trees at a time, adds the chunk's votes on
the held-out driver and drops the trees, so memory stays flat whatever the forest size; with
scikit-learn the votes are bit for bit those of one forest grown at once.
"""

from gaze_pipeline.learning.engines import YdfForest, forest_votes, onedal_forest, train_forest
from gaze_pipeline.learning.feature_sets import FEATURE_SETS, compared_features, normalise
from gaze_pipeline.learning.forest_store import load_forest, read_header, round_down_float32, save_forest
from gaze_pipeline.learning.loso import (
    DEPLOYED_SALT,
    HELD_OUT_SALT,
    RESULT_COLUMNS,
    balance_by_subsampling,
    balance_by_supersampling,
    combine_folds,
    decision_table,
    decisions_for_driver,
    empty_results,
    first_repeats,
    fold_data,
    fold_key,
    grows_into,
    loso_fold,
    repeat_draws,
    result_columns,
    train_on_drivers,
    votes_on_drivers,
)
from gaze_pipeline.learning.presets import ENGINES, PRESETS, TABLE_STOP, TREE_CHUNK, Preset
from gaze_pipeline.learning.scoring import (
    CONFIDENCE_SWEEP,
    Decisions,
    confidence_ratio,
    decide,
    decide_proba,
    frame_rate,
    score_repeat,
)
from gaze_pipeline.learning.stopping import (
    between_driver_spread,
    driver_means,
    fold_bounds,
    fold_standard_errors,
    projected_repeats,
    settled,
    standard_errors,
    stopped_sets,
    table_bounds,
    table_precision,
    table_settled,
)

__all__ = [
    "CONFIDENCE_SWEEP",
    "DEPLOYED_SALT",
    "HELD_OUT_SALT",
    "Decisions",
    "ENGINES",
    "FEATURE_SETS",
    "PRESETS",
    "Preset",
    "RESULT_COLUMNS",
    "TABLE_STOP",
    "TREE_CHUNK",
    "YdfForest",
    "balance_by_subsampling",
    "balance_by_supersampling",
    "between_driver_spread",
    "combine_folds",
    "compared_features",
    "confidence_ratio",
    "decide",
    "decide_proba",
    "decision_table",
    "decisions_for_driver",
    "driver_means",
    "empty_results",
    "fold_bounds",
    "fold_data",
    "fold_standard_errors",
    "forest_votes",
    "frame_rate",
    "load_forest",
    "first_repeats",
    "fold_key",
    "grows_into",
    "loso_fold",
    "normalise",
    "onedal_forest",
    "projected_repeats",
    "read_header",
    "repeat_draws",
    "result_columns",
    "round_down_float32",
    "save_forest",
    "score_repeat",
    "settled",
    "standard_errors",
    "stopped_sets",
    "table_bounds",
    "table_precision",
    "table_settled",
    "train_forest",
    "train_on_drivers",
    "votes_on_drivers",
]
