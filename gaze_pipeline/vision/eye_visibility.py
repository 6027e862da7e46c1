"""Step 3's first test on the face-mesh path: can the eye be seen at all?

An iris model always answers, so before its iris centre is taken for a pupil the eye is tested: lids
closed by the paper's rule, or no iris darker than the white of the eye around it (dark lenses, a
turned eye).
"""

from dataclasses import dataclass

import cv2
import numpy as np

from gaze_pipeline.vision.pupil import eye_openness


@dataclass(frozen=True)
class Iris:
    """One eye from the iris model.

    Attributes
    ----------
    centre : ndarray of shape (2,), frame pixels
    radius : float
        Mean distance of the four iris-edge points from the centre, frame pixels.
    contour : ndarray of shape (71, 2), frame pixels
        The model's eye-contour points (the first 16 are the lids).
    """

    centre: np.ndarray
    radius: float
    contour: np.ndarray


@dataclass(frozen=True)
class EyeVisibility:
    """Whether an eye can be seen, and why not.

    Attributes
    ----------
    openness : float
        Lid-to-lid height over corner-to-corner width (the paper's closed-eye measure).
    contrast : float
        Mean grey level of the white of the eye (inside the lids, outside the iris) minus that of
        the iris, over the mean of the two (0 when it cannot be measured).
    reason : str or None
        ``"closed"``, ``"not_visible"``, or None when the eye can be seen.
    """

    openness: float
    contrast: float
    reason: str | None


def eye_visibility(
    gray: np.ndarray,
    six: np.ndarray,
    lids: np.ndarray,
    iris: Iris,
    *,
    closed_ratio: float = 0.10,
    min_contrast: float = 0.10,
) -> EyeVisibility:
    """Step 3's first test on the mesh path: is there an eye to find a pupil in?

    Parameters
    ----------
    gray : ndarray of shape (height, width), uint8
    six : ndarray of shape (6, 2)
        The eye's six lid points in iBUG order (:data:`RIGHT_EYE_SIX`, :data:`LEFT_EYE_SIX`).
    lids : ndarray of shape (16, 2)
        The eye's lid contour (:data:`RIGHT_EYE_CONTOUR`, :data:`LEFT_EYE_CONTOUR`).
    iris : Iris
    closed_ratio : float, default 0.10
        The paper's rule: an eye whose height is below this share of its width is closed.
    min_contrast : float, default 0.10
        An open eye shows an iris darker than the white around it. Behind dark lenses the lids
        enclose one dark, even patch (with specks of reflection), and a turned eye shows no white:
        below this relative contrast the eye is ``"not_visible"``. Chosen on visible eyes only (the
        shared annotated photos, ``benchmarks/eye_visibility.py``) and checked on video nobody
        chose it on.
    """
    openness = eye_openness(six)
    if openness < closed_ratio:
        return EyeVisibility(openness, 0.0, "closed")
    contrast = sclera_iris_contrast(gray, lids, iris)
    return EyeVisibility(openness, contrast, None if contrast >= min_contrast else "not_visible")


def sclera_iris_contrast(gray: np.ndarray, lids: np.ndarray, iris: Iris) -> float:
    """(white - iris) / (white + iris) * 2 in mean grey level, inside the lid contour; 0 where either
    part has no pixel.

    Parameters
    ----------
    gray : ndarray of shape (height, width), uint8
    lids : ndarray of shape (16, 2), frame pixels
    iris : Iris
    """
    x0, y0 = np.floor(lids.min(axis=0)).astype(int) - 1
    x1, y1 = np.ceil(lids.max(axis=0)).astype(int) + 2
    h, w = gray.shape[:2]
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if x1 - x0 < 3 or y1 - y0 < 2:
        return 0.0
    patch = gray[y0:y1, x0:x1]
    inside = np.zeros(patch.shape, np.uint8)
    cv2.fillPoly(inside, [np.round(lids - (x0, y0)).astype(np.int32)], 1)
    yy, xx = np.mgrid[y0:y1, x0:x1]
    r2 = (xx - iris.centre[0]) ** 2 + (yy - iris.centre[1]) ** 2
    in_iris = (r2 <= (0.8 * iris.radius) ** 2) & (inside > 0)
    # The sclera: inside the lids, clear of the iris's edge.
    in_white = (r2 >= (1.2 * iris.radius) ** 2) & (inside > 0)
    if in_iris.sum() < 2 or in_white.sum() < 2:
        return 0.0
    white, dark = float(patch[in_white].mean()), float(patch[in_iris].mean())
    return 2 * (white - dark) / max(white + dark, 1.0)
