"""Glances from per-frame regions: a glance is a maximal run of consecutive frames given the same
region, over the half-open frame interval ``[start_frame, end_frame)``; runs break at frames
without a region and at frames the video does not have. Applied to the annotation's region of
every frame, the same segmentation gives the reference glances."""

import numpy as np
import pandas as pd

from gaze_pipeline.annotations import REGIONS, Glances, region_of

GLANCE_COLUMNS = ("region", "start_frame", "end_frame", "start_s", "end_s", "duration_s")
"""Columns of a glance table: ``region`` (one of the coding scheme's regions, by default
:data:`~gaze_pipeline.annotations.REGIONS`),
``start_frame`` and ``end_frame`` (0-based, half-open), ``start_s = start_frame / fps``,
``end_s = end_frame / fps`` and ``duration_s = end_s - start_s``, one row per glance in time
order."""

NO_REGION = -1


def region_codes(regions: np.ndarray, names: tuple[str, ...] = REGIONS) -> np.ndarray:
    """Region names (``None`` or NaN for no region) to indices into ``names`` (-1 for none).

    Parameters
    ----------
    regions : ndarray of shape (n,), object
    names : tuple of str, default the paper's 6 regions
        The coding scheme's regions, in order.

    Raises
    ------
    ValueError
        On a name that is not one of ``names``.
    """
    lookup = {r: i for i, r in enumerate(names)}
    out = np.full(len(regions), NO_REGION, dtype=np.int64)
    for i, r in enumerate(regions):  # object arrays of strings: no vectorised lookup in numpy
        if isinstance(r, str):
            if r not in lookup:
                raise ValueError(f"frame {i}: region {r!r} is not one of {', '.join(names)}")
            out[i] = lookup[r]
    return out


def segment(
    codes: np.ndarray, fps: float, frame: np.ndarray | None = None, regions: tuple[str, ...] = REGIONS
) -> pd.DataFrame:
    """Cut a per-frame region sequence into glances.

    Parameters
    ----------
    codes : ndarray of shape (n,), int
        Region index per frame (into ``regions``), -1 where the frame has no region.
    fps : float
        The video's frame rate.
    frame : ndarray of shape (n,), int, optional
        The frame index of each element, strictly increasing; default ``0 .. n-1``. A run breaks
        where consecutive indices are not adjacent: a glance never spans frames the video lacks.
    regions : tuple of str, default the paper's 6
        The coding scheme's regions, which the codes index.

    Returns
    -------
    DataFrame
        Columns :data:`GLANCE_COLUMNS`.

    Examples
    --------
    Three frames of road (region 0), two of the rearview mirror (3), one without a region, road:

    >>> glances = segment(np.array([0, 0, 0, 3, 3, -1, 0]), fps=30.0)
    >>> glances.region.tolist(), glances.start_frame.tolist(), glances.end_frame.tolist()
    (['road', 'rearview_mirror', 'road'], [0, 3, 6], [3, 5, 7])
    """
    codes = np.asarray(codes, dtype=np.int64)
    frame = np.arange(len(codes)) if frame is None else np.asarray(frame, dtype=np.int64)
    if len(frame) != len(codes):
        raise ValueError(f"{len(codes)} region codes for {len(frame)} frames")
    if len(frame) > 1 and not np.all(np.diff(frame) > 0):
        raise ValueError("frame indices must be strictly increasing")
    if not len(codes):
        empty = np.array([], np.int64)
        return _glance_table(empty, empty, empty, fps, regions)
    new_run = np.ones(len(codes), dtype=bool)
    new_run[1:] = (codes[1:] != codes[:-1]) | (np.diff(frame) != 1)
    starts = np.flatnonzero(new_run)
    ends = np.append(starts[1:], len(codes)) - 1  # last element of each run
    keep = codes[starts] != NO_REGION
    starts, ends = starts[keep], ends[keep]
    return _glance_table(codes[starts], frame[starts], frame[ends] + 1, fps, regions)


def _glance_table(
    code: np.ndarray, start: np.ndarray, end: np.ndarray, fps: float, regions: tuple[str, ...]
) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "region": np.array(regions, dtype=object)[code] if len(code) else np.array([], dtype=object),
            "start_frame": start.astype(np.int64),
            "end_frame": end.astype(np.int64),
            "start_s": start / fps,
            "end_s": end / fps,
            "duration_s": (end - start) / fps,
        },
        columns=list(GLANCE_COLUMNS),
    )


def label_codes(
    labels: np.ndarray, region_of_label: dict[str, str] | None = None, regions: tuple[str, ...] = REGIONS
) -> np.ndarray:
    """Region codes of study labels per frame (e.g. ``pruning_flags.label``); -1 for no label and
    for labels without a region (uncodable, other). ``region_of_label`` and ``regions`` are the
    coding scheme's (default the paper's)."""
    return region_codes(region_of(np.asarray(labels, dtype=object), region_of_label), regions)


def annotated_codes(
    glances: Glances, frames_total: int, fps: float, region_of_label: dict[str, str] | None = None
) -> np.ndarray:
    """The annotation's region of every frame of the video (-1 outside every interval and for labels
    without a region), for frames ``0 .. frames_total-1`` at ``frame / fps``: intervals past the
    video's end are cut at its last frame."""
    return label_codes(glances.label_at(np.arange(frames_total) / fps), region_of_label)


def reference_glances(
    glances: Glances, frames_total: int, fps: float, region_of_label: dict[str, str] | None = None
) -> pd.DataFrame:
    """The annotated glances of a drive, segmented like the predictions (columns
    :data:`GLANCE_COLUMNS`); adjacent intervals whose labels map to one region (left and
    left_blindspot) are one glance."""
    return segment(annotated_codes(glances, frames_total, fps, region_of_label), fps)
