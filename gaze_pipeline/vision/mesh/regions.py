"""Regions of interest: the rotated squares the models' crops show, as MediaPipe's graphs make them."""

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Roi:
    """A square region of a frame, rotated: what a model's crop shows.

    Attributes
    ----------
    cx, cy : float
        Centre, frame pixels.
    side : float
        Side, frame pixels.
    ux, uy : float
        Unit vector of the crop's x axis in the frame (1, 0 when level); its y axis is (-uy, ux).
    """

    cx: float
    cy: float
    side: float
    ux: float = 1.0
    uy: float = 0.0

    def _affine(self, size: int) -> np.ndarray:
        """2 x 3 map from crop pixels (of a ``size`` crop) to frame pixels."""
        k = self.side / size
        a = k * np.array([[self.ux, -self.uy], [self.uy, self.ux]])
        offset = np.array([self.cx, self.cy]) + a @ np.full(2, 0.5 - size / 2)
        return np.hstack([a, offset[:, None]])

    def crop(self, image: np.ndarray, size: int, flip: bool = False) -> np.ndarray:
        """The region resampled to ``size`` x ``size`` (border replicated, as MediaPipe crops),
        mirrored left-right with ``flip``; a grayscale ``image`` gives a grayscale crop."""
        crop = cv2.warpAffine(
            image,
            self._affine(size),
            (size, size),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REPLICATE,
        )
        return crop[:, ::-1] if flip else crop

    def to_frame(self, points: np.ndarray, size: int, flip: bool = False) -> np.ndarray:
        """Model outputs in crop units (0 to ``size``, as the models give them) to frame pixels.

        Parameters
        ----------
        points : ndarray of shape (n, 2)
        """
        xy = np.array(points, dtype=np.float64)
        if flip:
            xy[:, 0] = size - xy[:, 0]
        affine = self._affine(size)
        return (xy - 0.5) @ affine[:, :2].T + affine[:, 2]


def _rotated_square(points: np.ndarray, start: np.ndarray, end: np.ndarray, scale: float) -> Roi:
    """MediaPipe's ``DetectionsToRects`` + ``RectTransformation(square_long)``: the points' axis-aligned
    box, its long side times ``scale``, rotated so ``start -> end`` is level."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    d = end - start
    norm = float(np.hypot(*d)) or 1.0
    return Roi(*((lo + hi) / 2), scale * float((hi - lo).max()), d[0] / norm, d[1] / norm)


def roi_from_landmarks(mesh: np.ndarray) -> Roi:
    """The next frame's face crop from this frame's 468 points: their box, 1.5 times its long side,
    levelled on the line from vertex 33 to vertex 133 (``face_landmark_landmarks_to_roi.pbtxt``)."""
    return _rotated_square(mesh, mesh[33], mesh[133], 1.5)


def roi_from_detection(box: np.ndarray, keypoints: np.ndarray) -> Roi:
    """The face crop from a detection: its box, 1.5 times its long side, levelled on the eye keypoints
    (``face_detection_front_detection_to_roi.pbtxt``)."""
    return _rotated_square(box.reshape(2, 2), keypoints[0], keypoints[1], 1.5)


def roi_of_eye(corner_a: np.ndarray, corner_b: np.ndarray) -> Roi:
    """An eye's crop from its two corners, 2.3 times their box's long side
    (``iris_landmark_landmarks_to_roi.pbtxt``)."""
    return _rotated_square(np.stack([corner_a, corner_b]), corner_a, corner_b, 2.3)
