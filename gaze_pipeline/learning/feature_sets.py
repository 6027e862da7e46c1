"""The feature sets the protocol compares: head pose alone and head + eye pose (the paper), the
lids counted with either, and the geometric head pose (yaw, pitch, roll) beside the landmarks."""

import pandas as pd

from gaze_pipeline.features import (
    EYE_FEATURES,
    EYELID_FEATURES,
    EYELIDS,
    HEAD_FEATURES,
    HEAD_POSE_FEATURES,
    NORMALISATIONS,
    centre_on_median,
)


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
        does not carry the angles: merge :func:`~gaze_pipeline.vision.head_pose.head_pose_table` into it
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


def normalise(
    features: pd.DataFrame, normalisation: str = "paper", first_s: float | None = None
) -> pd.DataFrame:
    """The ``features`` table (with its ``driver`` column) under one of
    :data:`~gaze_pipeline.features.NORMALISATIONS`.

    ``"paper"`` returns ``features`` itself. ``"driver_median"`` returns a copy whose compared
    feature columns (landmarks, pupils, and head angles where present) are centred on each driver's
    median over all its rows: every usable frame of its drive, labelled or not; with ``first_s``,
    over its frames of the first ``first_s`` seconds only (``timestamp_s < first_s``), as a system
    that decides while the drive goes on must. Apply it once: a second centring moves values by
    rounding error (about 1e-16).
    """
    if normalisation not in NORMALISATIONS:
        raise ValueError(f"normalisation must be one of {NORMALISATIONS}, not {normalisation!r}")
    if normalisation == "paper" or features.empty:
        return features
    columns = [c for c in (*HEAD_FEATURES, *EYE_FEATURES, *HEAD_POSE_FEATURES) if c in features]
    out = features.copy(deep=False)  # the other columns are shared, not copied
    reference = None if first_s is None else features.timestamp_s.to_numpy() < first_s
    out[columns] = centre_on_median(
        features[columns].to_numpy(), features.driver.astype(str).to_numpy(), reference
    )
    return out
