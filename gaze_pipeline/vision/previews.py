"""The pictures of the vision pass that are stored (the warehouse's ``_preview.png``, the thumbnail in
Dagster's event log), under the project's previews policy.

A drive is video of a research participant's face: whatever is stored outlives the drive's own folder
(backups, a shared Postgres instance). The policy says what a stored picture may hold:

``landmarks`` (the default)
    the face box, the 68 landmarks, both pupils and the head's axes drawn on a plain canvas: not one
    pixel of the video.
``face``
    the same drawing over the video frame: face pixels are stored (opt-in; the metadata says so).
``none``
    no picture at all.
"""

import os

import cv2
import numpy as np

from gaze_pipeline.errors import GazePipelineError
from gaze_pipeline.vision.draw import draw_landmarks
from gaze_pipeline.vision.extract import FrameResult
from gaze_pipeline.vision.head_pose import head_pose, rotation_matrix

POLICIES = ("face", "landmarks", "none")
DEFAULT_POLICY = "landmarks"
#: The environment variable that sets the policy for the code location, the demo and ``dev``.
POLICY_VARIABLE = "GAZE_PREVIEWS"
#: The plain canvas of a ``landmarks`` preview (BGR): a dark blue at least 24 levels from any grey, so
#: no pixel of a monochrome driver camera's frame can pass for it (tests/test_privacy.py).
CANVAS = (70, 38, 22)
_AXES = ((0, 0, 230), (60, 200, 60), (230, 120, 0))  # BGR: x red, y green, z (facing) blue
AXIS_MM = 60.0

#: What the metadata says of each policy, word for word in the UI.
STORED = {
    "face": "face: the pictures hold face pixels of the video (the previews policy is 'face', opt-in)",
    "landmarks": "landmarks: drawings on a plain canvas; no pixel of the video is stored",
    "none": "none: no picture of the drive is stored",
}


class PolicyError(GazePipelineError, ValueError):
    """A previews policy that does not exist."""


def check_policy(value: str, where: str = POLICY_VARIABLE) -> str:
    """``value`` if it is one of :data:`POLICIES`, else PolicyError naming ``where`` and the choices."""
    if value not in POLICIES:
        raise PolicyError(
            f"{where}={value!r} is not a previews policy; use one of {', '.join(POLICIES)} "
            f"(default {DEFAULT_POLICY}: landmarks drawn on a plain canvas, no face pixels)"
        )
    return value


def preview_policy() -> str:
    """The project's policy: ``$GAZE_PREVIEWS`` if set (checked), else :data:`DEFAULT_POLICY`."""
    return check_policy(os.environ.get(POLICY_VARIABLE) or DEFAULT_POLICY)


def draw_head_axes(out: np.ndarray, result: FrameResult, frame_size: tuple[int, int], scale: float) -> None:
    """Draw the head's x, y and z axes (:func:`~gaze_pipeline.vision.head_pose.head_pose`, AXIS_MM
    long) from the nose tip (landmark 30) onto ``out``, in place; ``scale`` maps frame pixels to
    ``out``'s."""
    if result.landmarks is None:
        return
    landmarks = np.asarray(result.landmarks, dtype=float)
    yaw, pitch, roll = head_pose(landmarks[None], frame_size)[0]
    if not np.isfinite([yaw, pitch, roll]).all():
        return
    rotation = rotation_matrix(yaw, pitch, roll)
    nose = landmarks[30]
    # Drawn at the face's own scale: the landmarks span a face about 150 mm wide.
    px_per_mm = max(np.ptp(landmarks[:, 0]), 1.0) / 150.0
    for axis, colour in zip(np.eye(3) * AXIS_MM, _AXES):
        tip = nose + (rotation @ axis)[:2] * px_per_mm
        start = tuple(int(round(v * scale)) for v in nose)
        end = tuple(int(round(v * scale)) for v in tip)
        cv2.arrowedLine(out, start, end, colour, 2, cv2.LINE_AA, tipLength=0.2)


def preview_tile(
    image: np.ndarray, result: FrameResult, policy: str, size: tuple[int, int] = (400, 300)
) -> np.ndarray | None:
    """One frame's stored picture under ``policy``.

    Parameters
    ----------
    image : ndarray of shape (h, w) or (h, w, 3), uint8
        The video frame ``result`` was found in.
    result : FrameResult
    policy : {"face", "landmarks", "none"}
    size : (int, int), default (400, 300)
        The tile's width and height, pixels.

    Returns
    -------
    ndarray of shape (size[1], size[0], 3), uint8 BGR, or None
        ``face``: the frame with the landmarks, pupils and head axes drawn; ``landmarks``: the same
        drawing on the plain :data:`CANVAS`, with no pixel of ``image``; ``none``: None.
    """
    check_policy(policy, "policy")
    if policy == "none":
        return None
    h, w = image.shape[:2]
    if policy == "face":
        base = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    else:
        base = np.empty((size[1], size[0], 3), np.uint8)
        base[:] = CANVAS  # the frame itself never reaches the picture
    out = draw_landmarks(base, result, scale=size[0] / w)
    draw_head_axes(out, result, (w, h), size[0] / w)
    return out
