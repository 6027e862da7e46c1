"""The columns of every per-frame table, documented in one place.

Each table is keyed by ``frame`` (0-based index in the video) and carries ``timestamp_s``
(``frame / fps``). Pixel coordinates are x = column, y = row, origin at the frame's top-left.
In the warehouse each table also gains the hive partition column ``driver``.
"""

import numpy as np
import pandas as pd
import pyarrow as pa

from gaze_pipeline.markup import N_LANDMARKS
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme

_KEY = [
    ("frame", pa.int64(), "0-based frame index in the video"),
    ("timestamp_s", pa.float64(), "frame / fps, seconds from the start of the video"),
]

_LANDMARK_XY = [
    (f"{axis}{i}", pa.float64(), f"landmark {i} {axis}, pixels (NaN without a face)")
    for i in range(N_LANDMARKS)
    for axis in ("x", "y")
]

_PUPIL = [
    col
    for eye in ("right", "left")
    for col in (
        (
            f"{eye}_x",
            pa.float64(),
            f"{eye} pupil centre x, pixels (NaN when not found); right = person's right",
        ),
        (f"{eye}_y", pa.float64(), f"{eye} pupil centre y, pixels (NaN when not found)"),
        (f"{eye}_found", pa.bool_(), f"the {eye} pupil passed detection and pruning"),
        (
            f"{eye}_reason",
            pa.string(),
            f"why the {eye} pupil was not found: no_face, outside_frame, closed, no_blob",
        ),
        (f"{eye}_openness", pa.float64(), f"{eye} eye height / width (NaN without a face)"),
        (f"{eye}_blob_area", pa.float64(), f"area of the chosen {eye} pupil blob, frame pixels"),
    )
]

_NORMALISED_XY = [
    (f"{axis}{i}", pa.float64(), f"landmark {i} {axis}, eyes-and-nose box = unit square")
    for i in range(N_LANDMARKS)
    for axis in ("x", "y")
]

TABLES: dict[str, list[tuple[str, pa.DataType, str]]] = {
    "landmarks": _KEY
    + [
        ("face_found", pa.bool_(), "a face passed the HOG detector's score threshold"),
        ("face_left", pa.float64(), "detected face box, pixels"),
        ("face_top", pa.float64(), "detected face box, pixels"),
        ("face_right", pa.float64(), "detected face box, pixels"),
        ("face_bottom", pa.float64(), "detected face box, pixels"),
        ("face_score", pa.float64(), "HOG-SVM score of the face"),
    ]
    + _LANDMARK_XY,
    "pupils": _KEY + _PUPIL,
    "pruning_flags": _KEY
    + [
        ("face_found", pa.bool_(), "pruning step 1: a face was detected"),
        ("eye_closed", pa.bool_(), "an eye's height < 10% of its width"),
        ("alignment_failure", pa.bool_(), "an eye without a blob of >= 5 px: alignment likely missed it"),
        ("pupil_found", pa.bool_(), "pruning step 2: both pupils were found"),
        ("usable", pa.bool_(), "face_found and pupil_found: the frame goes on to classification"),
        ("label", pa.string(), "study glance label at this frame (null outside annotations)"),
    ],
    "features": _KEY
    + _NORMALISED_XY
    + [
        ("right_pupil_x", pa.float64(), "right pupil in its levelled eye box, 0 = outer corner side"),
        ("right_pupil_y", pa.float64(), "right pupil in its levelled eye box, 0 = top"),
        ("left_pupil_x", pa.float64(), "left pupil in its levelled eye box, 0 = outer corner side"),
        ("left_pupil_y", pa.float64(), "left pupil in its levelled eye box, 0 = top"),
        ("nose_tip_x", pa.float64(), "nose tip (landmark 30) in the unit square: the owlness head input"),
        ("nose_tip_y", pa.float64(), "nose tip (landmark 30) in the unit square"),
        ("label", pa.string(), "study glance label (one of the 11; null when unannotated)"),
        ("region", pa.string(), "the paper's gaze region (one of the 6; null when excluded)"),
    ],
}


def arrow_schema(table: str) -> pa.Schema:
    """The pyarrow schema of a per-frame table, with each column's description as field metadata."""
    return pa.schema(
        [pa.field(name, dtype, metadata={"description": doc}) for name, dtype, doc in TABLES[table]]
    )


def describe(table: str) -> dict[str, str]:
    """Column name to description."""
    return {name: doc for name, _, doc in TABLES[table]}


def table_problems(name: str, df: pd.DataFrame, scheme: CodingScheme = DEFAULT_SCHEME) -> list[str]:
    """What is wrong with a per-frame table: schema and dtypes, frame order, label vocabulary and
    regions (``scheme``'s, default the paper's), finite features. Empty when all is well."""
    problems = []
    expected = arrow_schema(name)
    if list(df.columns) != expected.names:
        problems.append(f"columns differ from gaze_pipeline.warehouse.schema.TABLES[{name!r}]")
    else:
        actual = pa.Schema.from_pandas(df, preserve_index=False)
        for f in expected:
            if not actual.field(f.name).type.equals(f.type) and not (
                pa.types.is_string(f.type) and pa.types.is_large_string(actual.field(f.name).type)
            ):
                problems.append(f"{f.name}: dtype {actual.field(f.name).type}, expected {f.type}")
    frames = df["frame"].to_numpy()
    if len(frames) > 1 and not np.all(np.diff(frames) > 0):
        problems.append("frame index is not strictly increasing")
    if "label" in df:
        bad = set(df["label"].dropna()) - set(scheme.labels)
        if bad:
            problems.append(f"labels outside the vocabulary: {sorted(bad)}")
    if "region" in df:
        bad = set(df["region"].dropna()) - set(scheme.regions)
        if bad:
            problems.append(f"regions outside scheme {scheme.name!r}'s {len(scheme.regions)}: {sorted(bad)}")
    if name == "features":
        numeric = df.drop(columns=["frame", "timestamp_s", "label", "region"])
        if not np.isfinite(numeric.to_numpy(dtype=float)).all():
            problems.append("non-finite values among the features")
    return problems
