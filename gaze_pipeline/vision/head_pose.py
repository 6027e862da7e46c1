"""The geometric head pose the paper also tried (its "Face Alignment and Head Pose"): the 68
landmarks matched to a 3D model of the head by OpenCV's ``solvePnP``, giving yaw, pitch and roll
(:func:`head_pose`). It needs the camera, so it is computed from the pixel landmarks and the frame
size (:func:`head_pose_table`), not from the normalised features."""

from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from gaze_pipeline.features import HEAD_POSE_FEATURES
from gaze_pipeline.markup import LEFT_EYE, N_LANDMARKS, RIGHT_EYE
from gaze_pipeline.vision.face import landmark_model_path

#: Eye-centre distance of the generic head, mm (adult mean).
GENERIC_INTER_OCULAR_MM = 63.0

# Depth of each landmark toward the camera, mm, in front of the plane of the outer eye corners:
# generic adult proportions (the nose tip ~33 mm and the chin ~13 mm in front, the jaw's upper
# end ~35 mm behind), symmetric; set by hand, not measured on any driver or on the renderer's heads.
_DEPTH_MM = np.array(
    [-35, -32, -28, -22, -14, -5, 4, 10, 13, 10, 4, -5, -14, -22, -28, -32, -35]  # jaw 0-16
    + [2, 8, 12, 14, 15, 15, 14, 12, 8, 2]  # brows 17-26
    + [16, 20, 25, 33, 16, 20, 22, 20, 16]  # nose ridge 27-30, base 31-35
    + [0, 5, 6, 8, 6, 5, 8, 6, 5, 0, 5, 6]  # eyes 36-47 (outer corner, lids, inner corner)
    + [10, 17, 20, 21, 20, 17, 10, 17, 19, 19, 19, 17]  # outer lips 48-59
    + [11, 17, 18, 17, 11, 17, 17, 17],  # inner lips 60-67
    dtype=float,
)


def _dlib_mean_shape(path: str | Path) -> np.ndarray:
    """The mean shape (68, 2) stored at the head of a dlib ``shape_predictor`` file: the aligner's
    starting shape, the mean of its iBUG 300-W training faces in a unit face box.

    dlib writes a version number, then the shape as a column matrix (negated row and column
    counts) of floats, each an integer mantissa and a power-of-two exponent; integers take one
    byte of sign and length, then little-endian bytes.
    """
    data = Path(path).read_bytes()[: 64 * 1024]
    pos = 0

    def integer() -> int:
        nonlocal pos
        head = data[pos]
        size = head & 0x0F
        value = int.from_bytes(data[pos + 1 : pos + 1 + size], "little")
        pos += 1 + size
        return -value if head & 0x80 else value

    integer()  # format version
    rows, cols = -integer(), -integer()
    if (rows, cols) != (2 * N_LANDMARKS, 1):
        raise ValueError(f"{path}: not a 68-point dlib shape predictor (its mean shape is {rows} x {cols})")
    values = [integer() * 2.0 ** integer() for _ in range(rows)]
    return np.array(values).reshape(N_LANDMARKS, 2)


@lru_cache(maxsize=1)
def generic_head_model() -> np.ndarray:
    """A generic 3D head for the 68 landmarks, mm.

    x and y are the landmark aligner's own mean shape (the mean of dlib's iBUG 300-W training
    faces, read from the installed model file, so nothing is downloaded) scaled to a 63-mm eye
    distance; depths are the generic table ``_DEPTH_MM``. Neither comes from a driver's face nor
    from the renderer's head model, so on rendered drives the pose is not read back from the
    model that drew them. Axes: x to the image's right, y down, z into the head (away from a
    camera it faces), origin between the eye centres.

    Returns
    -------
    ndarray of shape (68, 3), float64
    """
    xy = _dlib_mean_shape(landmark_model_path())
    right, left = xy[RIGHT_EYE].mean(axis=0), xy[LEFT_EYE].mean(axis=0)
    xy = (xy - (right + left) / 2) * (GENERIC_INTER_OCULAR_MM / np.linalg.norm(left - right))
    model = np.column_stack([xy, -_DEPTH_MM])
    model.setflags(write=False)
    return model


def camera_matrix(frame_size: tuple[int, int]) -> np.ndarray:
    """A pinhole camera for a frame of ``(width, height)`` pixels: focal length the width (a ~53°
    horizontal field of view, typical of a dashboard camera), principal point the frame's centre,
    no distortion."""
    w, h = frame_size
    return np.array([[w, 0, w / 2], [0, w, h / 2], [0, 0, 1]], dtype=float)


def euler_angles(rotation: np.ndarray) -> np.ndarray:
    """Yaw, pitch and roll (degrees, the signs of :data:`HEAD_POSE_FEATURES`) of head rotations.

    ``rotation`` (..., 3, 3) maps head to camera coordinates; it is decomposed as
    ``R = R_y(yaw) R_x(-pitch) R_z(roll)`` about the camera's axes (x right, y down, z forward).
    """
    r = np.asarray(rotation, dtype=float)
    yaw = np.arctan2(r[..., 0, 2], r[..., 2, 2])
    pitch = np.arcsin(np.clip(r[..., 1, 2], -1, 1))
    roll = np.arctan2(r[..., 1, 0], r[..., 1, 1])
    return np.degrees(np.stack([yaw, pitch, roll], axis=-1))


def rotation_matrix(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """The rotation (3, 3) whose :func:`euler_angles` are ``yaw, pitch, roll`` (degrees)."""
    a, b, c = np.radians([yaw, -pitch, roll])
    ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return ry @ rx @ rz


def head_pose(
    landmarks: np.ndarray, frame_size: tuple[int, int], model: np.ndarray | None = None
) -> np.ndarray:
    """Geometric head pose: the rotation that best maps the 3D head onto the 68 landmarks.

    OpenCV's ``solvePnP`` (SQPnP, a globally optimal solver) through :func:`camera_matrix`, one
    frame at a time.

    Parameters
    ----------
    landmarks : ndarray of shape (n, 68, 2)
        Pixels; frames with any NaN get NaN.
    frame_size : (int, int)
        The video's width and height, pixels.
    model : ndarray of shape (68, 3), optional
        The head, mm; default :func:`generic_head_model`.

    Returns
    -------
    ndarray of shape (n, 3)
        Yaw, pitch, roll in degrees (:data:`HEAD_POSE_FEATURES`).
    """
    model = generic_head_model() if model is None else np.asarray(model, dtype=float)
    k = camera_matrix(frame_size)
    landmarks = np.ascontiguousarray(landmarks, dtype=float)  # solvePnP reads rows as contiguous
    out = np.full((len(landmarks), 3), np.nan)
    rotations = np.full((len(landmarks), 3, 3), np.nan)
    for i in np.flatnonzero(np.isfinite(landmarks).all(axis=(1, 2))):  # solvePnP takes one frame
        ok, rvec, _ = cv2.solvePnP(model, landmarks[i], k, None, flags=cv2.SOLVEPNP_SQPNP)
        if ok:
            rotations[i] = cv2.Rodrigues(rvec)[0]
    found = np.isfinite(rotations[:, 0, 0])
    out[found] = euler_angles(rotations[found])
    return out


def head_pose_table(landmarks: pd.DataFrame, frame_size: tuple[int, int]) -> pd.DataFrame:
    """:func:`head_pose` of a ``landmarks`` table (:mod:`gaze_pipeline.warehouse.schema`).

    Returns
    -------
    DataFrame
        ``frame``, ``timestamp_s`` and :data:`HEAD_POSE_FEATURES` (NaN without a face), one row per
        row of ``landmarks``, plus its ``driver`` column if it has one. Merge it into the
        ``features`` table on ``frame`` (and ``driver``) to offer the ``head_geometric`` feature set.
    """
    xs = [f"x{i}" for i in range(N_LANDMARKS)]
    ys = [f"y{i}" for i in range(N_LANDMARKS)]
    xy = np.stack([landmarks[xs].to_numpy(float), landmarks[ys].to_numpy(float)], axis=2)
    pose = head_pose(xy, frame_size)
    keys = [c for c in ("driver", "frame", "timestamp_s") if c in landmarks]
    out = landmarks[keys].reset_index(drop=True)
    for j, name in enumerate(HEAD_POSE_FEATURES):
        out[name] = pose[:, j]
    return out
