"""Step 4 of the pipeline: feature extraction and normalisation, without calibration.

Head pose is proxied by the 68 landmarks linearly mapped so the bounding box of the eye and nose
landmarks (27-47) of the current frame is the unit square; eye pose by each pupil expressed in its
eye's box after rotating the eye so its two corners lie on a horizontal line (paper, "Feature
Extraction and Normalization"). Both are invariant to translating and scaling the whole face.

The geometric alternative the paper also tried (yaw, pitch and roll by ``solvePnP``) is
:mod:`gaze_pipeline.vision.head_pose`; its column names are :data:`HEAD_POSE_FEATURES`.
"""

import numpy as np

from gaze_pipeline.markup import LEFT_EYE, N_LANDMARKS, NOSE_TIP, RIGHT_EYE

#: Landmarks whose bounding box is the unit square: nose 27-35 and both eyes 36-47.
NORMALISING_LANDMARKS = slice(27, 48)
#: Corner landmarks (outer, inner) of each eye, in the order of the 6 eye landmarks.
EYE_CORNERS = (0, 3)

HEAD_FEATURES = tuple(f"{axis}{i}" for i in range(N_LANDMARKS) for axis in ("x", "y"))
#: The eye-contour landmarks 36-47. The paper counts them with the head pose, but the lids follow the
#: eyes up and down (lid-globe synergy), so they also carry eye pose.
EYELID_FEATURES = tuple(f"{axis}{i}" for i in range(RIGHT_EYE.start, LEFT_EYE.stop) for axis in ("x", "y"))
#: The poses the eyelid landmarks can count toward (see ``learning.compared_features``).
EYELIDS = ("head", "eye")
#: Eye pose: both pupils, two measurements of one gaze (the paper does not say which eyes; its
#: owlness uses the right pupil, :func:`owlness` too).
EYE_FEATURES = ("right_pupil_x", "right_pupil_y", "left_pupil_x", "left_pupil_y")


def normalize_landmarks(landmarks: np.ndarray) -> np.ndarray:
    """Map landmarks so the eyes-and-nose bounding box becomes the unit square.

    Parameters
    ----------
    landmarks : ndarray of shape (..., 68, 2)
        Pixels; leading axes are frames.

    Returns
    -------
    ndarray of shape (..., 68, 2)
        Unitless; the eye and nose landmarks lie in [0, 1]^2.
    """
    box = landmarks[..., NORMALISING_LANDMARKS, :]
    lo = box.min(axis=-2, keepdims=True)
    hi = box.max(axis=-2, keepdims=True)
    return (landmarks - lo) / (hi - lo)


def normalize_pupil(pupil: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """Express a pupil in its eye's bounding box after levelling the eye corners.

    Parameters
    ----------
    pupil : ndarray of shape (..., 2)
        Pupil centre, pixels (NaN where not found).
    eye : ndarray of shape (..., 6, 2)
        The eye's six landmarks, pixels.

    Returns
    -------
    ndarray of shape (..., 2)
        (0, 0) is the levelled eye box's top-left, (1, 1) its bottom-right; NaN where the pupil is.
    """
    outer = eye[..., EYE_CORNERS[0], :]
    axis = eye[..., EYE_CORNERS[1], :] - outer
    angle = -np.arctan2(axis[..., 1], axis[..., 0])
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]

    def level(p: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
        # Rotate by -angle about the outer corner, so the corners lie on a horizontal line.
        x, y = p[..., 0], p[..., 1]
        return np.stack([c * x - s * y, s * x + c * y], axis=-1)

    levelled_eye = level(eye - outer[..., None, :], c, s)
    lo = levelled_eye.min(axis=-2)
    hi = levelled_eye.max(axis=-2)
    # An eye with no height (fully closed landmarks) has no box to normalise in.
    span = np.where(hi - lo > 0, hi - lo, np.nan)
    return (level(pupil - outer, c[..., 0], s[..., 0]) - lo) / span


def extract_features(landmarks: np.ndarray, right_pupil: np.ndarray, left_pupil: np.ndarray) -> dict:
    """All per-frame features of step 4, vectorised over frames.

    Parameters
    ----------
    landmarks : ndarray of shape (n, 68, 2), pixels
    right_pupil, left_pupil : ndarray of shape (n, 2), pixels (NaN where not found)

    Returns
    -------
    dict of str to ndarray of shape (n,)
        ``x0, y0 ... x67, y67`` (head), ``right_pupil_x/y`` and ``left_pupil_x/y`` (eye), and
        ``nose_tip_x/y`` (the owlness input; equal to ``x30, y30``).
    """
    head = normalize_landmarks(landmarks)
    right = normalize_pupil(right_pupil, landmarks[:, RIGHT_EYE, :])
    left = normalize_pupil(left_pupil, landmarks[:, LEFT_EYE, :])
    out = {}
    for i in range(N_LANDMARKS):
        out[f"x{i}"] = head[:, i, 0]
        out[f"y{i}"] = head[:, i, 1]
    out["right_pupil_x"], out["right_pupil_y"] = right[:, 0], right[:, 1]
    out["left_pupil_x"], out["left_pupil_y"] = left[:, 0], left[:, 1]
    out["nose_tip_x"], out["nose_tip_y"] = head[:, NOSE_TIP, 0], head[:, NOSE_TIP, 1]
    return out


def owlness(nose_tip: np.ndarray, right_pupil: np.ndarray) -> float:
    """The paper's owlness metric (equation 1), averaged over frames.

    ``M = d_h / (d_h + d_p)`` per frame, with ``d_h`` and ``d_p`` the distances of the nose tip and
    the right pupil from their mean positions; 1 means gaze shifts move only the head (owl), 0 only
    the eyes (lizard).

    Parameters
    ----------
    nose_tip : ndarray of shape (n, 2)
        Nose tip in the eyes-and-nose unit square (``nose_tip_x, nose_tip_y``).
    right_pupil : ndarray of shape (n, 2)
        Right pupil in its levelled eye box (``right_pupil_x, right_pupil_y``).

    Returns
    -------
    float
        NaN when no frame moved at all.

    Examples
    --------
    >>> still, moving = np.zeros((4, 2)), np.array([[0, 0], [1, 0], [0, 0], [1, 0]], float)
    >>> owlness(moving, still)  # only the head moves: an owl
    1.0
    >>> owlness(still, moving)  # only the eyes move: a lizard
    0.0
    """
    d_h = np.linalg.norm(nose_tip - np.nanmean(nose_tip, axis=0), axis=1)
    d_p = np.linalg.norm(right_pupil - np.nanmean(right_pupil, axis=0), axis=1)
    total = d_h + d_p
    moved = total > 0
    return float(np.nanmean(d_h[moved] / total[moved])) if moved.any() else float("nan")


#: Geometric head pose (:func:`gaze_pipeline.vision.head_pose.head_pose`): degrees, yaw + = toward
#: the person's right, pitch + = up, roll + = clockwise in the image; 0, 0, 0 faces the camera.
HEAD_POSE_FEATURES = ("head_yaw", "head_pitch", "head_roll")


#: How features are made comparable across drivers: ``"paper"`` (the box normalisation above, the
#: paper's, nothing more) or ``"driver_median"`` (beyond the paper: then each feature minus the
#: driver's own median over the drive's usable frames; no label and no calibration step).
NORMALISATIONS = ("paper", "driver_median")

#: The evaluation's default (the library's functions default to the paper's): on drivers rendered
#: from distinct faces (benchmarks/identities.py, quick preset, seeds 0 and 1: 14 and 16 drivers;
#: docs/results/2026-12-16-identities.md) it raised every-decision head + eye accuracy from 42.1 /
#: 43.0% to 73.8 / 75.8%, and the kept share from 4.2 / 0.6% to 19.5 / 22.1%.
DEFAULT_NORMALISATION = "driver_median"


def centre_on_median(
    values: np.ndarray, groups: np.ndarray, reference: np.ndarray | None = None
) -> np.ndarray:
    """Each column minus its median over the rows of the same group (a driver's drive).

    A face's own geometry and where the camera sits shift every frame's landmarks and pupils of a
    driver alike; the driver's median frame carries that shift, and mostly the road glance, which
    most frames of a drive are. NaN values are left out of the medians and stay NaN.

    Parameters
    ----------
    values : ndarray of shape (n, k)
        Features, one row per frame.
    groups : ndarray of shape (n,)
        Each row's driver.
    reference : ndarray of shape (n,), bool, optional
        The rows the medians are taken over (e.g. a drive's first minutes, for a system that must
        decide before the drive ends); default every row. Every row is centred.

    Returns
    -------
    ndarray of shape (n, k)

    Raises
    ------
    ValueError
        If a group has no reference row.
    """
    values = np.asarray(values, dtype=np.float64)
    out = np.empty_like(values)
    groups = np.asarray(groups)
    reference = np.ones(len(values), bool) if reference is None else np.asarray(reference, bool)
    for g in np.unique(groups):
        rows = groups == g
        if not (rows & reference).any():
            raise ValueError(f"driver {g}: no frame to take the median over (no usable frame in the window)")
        with np.errstate(all="ignore"):
            out[rows] = values[rows] - np.nanmedian(values[rows & reference], axis=0)
    return out
