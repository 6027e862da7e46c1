"""Step 1 of the face mesh: BlazeFace short range, decoded against its anchors."""

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from gaze_pipeline.vision.mesh.models import _model, _tensor
from gaze_pipeline.vision.mesh.regions import Roi


@lru_cache(maxsize=1)
def ssd_anchors() -> np.ndarray:
    """Centres of BlazeFace short range's 896 anchors, in units of the 128-px input.

    ``SsdAnchorsCalculator`` with 4 layers of strides 8, 16, 16, 16 and fixed anchor size: layers of
    one stride share a grid, 2 anchors a cell on the 16 x 16 grid and 6 on the 8 x 8 grid.

    Returns
    -------
    ndarray of shape (896, 2), (x, y) in [0, 1]
    """
    centres = []
    for grid, per_cell in ((16, 2), (8, 6)):
        y, x = np.mgrid[0:grid, 0:grid]
        cell = np.stack([(x.ravel() + 0.5) / grid, (y.ravel() + 0.5) / grid], axis=1)
        centres.append(np.repeat(cell, per_cell, axis=0))
    return np.concatenate(centres)


def _iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    lo = np.maximum(box[:2], boxes[:, :2])
    hi = np.minimum(box[2:], boxes[:, 2:])
    inter = np.prod(np.clip(hi - lo, 0, None), axis=1)
    area = lambda b: np.prod(b[..., 2:] - b[..., :2], axis=-1)  # noqa: E731
    return inter / np.maximum(area(box) + area(boxes) - inter, 1e-9)


@dataclass(frozen=True)
class Detection:
    """A BlazeFace face in frame pixels.

    Attributes
    ----------
    box : ndarray of shape (4,)
        left, top, right, bottom.
    keypoints : ndarray of shape (6, 2)
        Person's right eye, left eye, nose tip, mouth, right and left tragion.
    score : float
        Sigmoid of the classifier's logit.
    """

    box: np.ndarray
    keypoints: np.ndarray
    score: float

    @property
    def width(self) -> float:
        return float(self.box[2] - self.box[0])


def detect_faces(
    image: np.ndarray, min_score: float = 0.5, suppression_iou: float = 0.3, region: Roi | None = None
) -> list[Detection]:
    """Step 1: BlazeFace short range over a frame (letterboxed) or over one square ``region`` of it.

    Parameters
    ----------
    image : ndarray of shape (height, width, 3) or (height, width), uint8
        RGB, or grayscale (fed to the model as three equal channels).
    min_score : float, default 0.5
        MediaPipe's ``min_detection_confidence``.
    suppression_iou : float, default 0.3
        Boxes overlapping by more are one face, averaged by score (MediaPipe's weighted NMS).
    region : Roi, optional
        Where to look; the whole frame, padded to a square, by default.

    Returns
    -------
    list of Detection, highest score first
    """
    model = _model("detector")
    size = model.size
    if region is None:
        h, w = image.shape[:2]
        region = Roi(w / 2 - 0.5, h / 2 - 0.5, float(max(h, w)))
    if region.side > 2 * size and region.ux == 1.0:
        # Downscaling by area keeps small faces that a bilinear warp would alias away.
        big = region.crop(image, int(region.side))
        crop = cv2.resize(big, (size, size), interpolation=cv2.INTER_AREA)
    else:
        crop = region.crop(image, size)
    regressors, logits = model(_tensor(crop, 127.5, -1.0))
    scores = 1.0 / (1.0 + np.exp(-np.clip(logits[:, 0].astype(np.float64), -100, 100)))
    keep = np.flatnonzero(scores >= min_score)
    if not len(keep):
        return []
    raw, scores = regressors[keep], scores[keep]
    anchors = ssd_anchors()[keep] * size
    centre = raw[:, :2] + anchors
    half = raw[:, 2:4] / 2
    boxes = np.hstack([centre - half, centre + half])
    keypoints = raw[:, 4:16].reshape(-1, 6, 2) + anchors[:, None, :]
    found = []
    order = np.argsort(-scores)
    while len(order):
        group = order[_iou(boxes[order[0]], boxes[order]) > suppression_iou]
        weights = scores[group][:, None]
        box = (boxes[group] * weights).sum(0) / weights.sum()
        kps = (keypoints[group] * weights[:, :, None]).sum(0) / weights.sum()
        corners = region.to_frame(box.reshape(2, 2), size)
        found.append(Detection(corners.ravel(), region.to_frame(kps, size), float(scores[order[0]])))
        order = np.setdiff1d(order, group, assume_unique=True)
        order = order[np.argsort(-scores[order])]
    return found
