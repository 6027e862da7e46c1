"""Step 3's first test on the face-mesh path: can the eye be seen at all?

An iris model always answers, so before its iris centre is taken for a pupil the eye is tested:

1. **Closed lids**, by the paper's rule on the mesh's six lid points (height below 10 % of width).
2. **An iris held by its lids.** The iris model gives, from the same 64 x 64 crop, the iris (centre
   and radius) and the eye's contour, lids included. On an eye that can be seen the two agree as
   anatomy has them: the lower lid rests at the lower edge of the iris, so the iris centre lies
   about one iris radius above the lower lid (the visible eyes of the shared photos and
   clear-glasses clips: median 0.85-1.0 radius). Where the crop holds no eye to see (a reflective
   or dark lens), the model's outputs stop agreeing: behind the sunglasses of the shared clip
   ``dash_11`` it puts the iris centre on its own lower lid or below it (median 0.13 radius).
   An iris whose centre is less than ``min_lid_gap`` radii above the lower lid is
   ``"not_visible"``.

Why not the contrast of iris against sclera: reflective lenses mirror the car interior, so the
"white" of an eye behind them often holds bright reflections, while a seen eye behind spectacles
shows glare on the iris or is dim at night; on the shared clips the two overlap over most of their
range (``benchmarks/eye_visibility.py`` prints it), and the geometric test separates them better.

Limits, measured in ``benchmarks/eye_visibility.py``: the test reads the iris model's own
consistency, not the pixels, so a lens the model still reads as an eye (a uniform dark or painted
lens, where a faint eye shows through or none at all) passes it.
"""

import math
from dataclasses import dataclass

import numpy as np

from gaze_pipeline.vision.pupil import eye_openness

#: Default of ``min_lid_gap``: the 1st percentile of the lid gap of visible eyes (the shared
#: annotated photos and the three clear-glasses clips, each set weighted alike), in iris radii;
#: chosen leave-one-set-out it ranges 0.29-0.43 (``benchmarks/eye_visibility.py`` prints both).
MIN_LID_GAP = 0.38

#: Indices of the lower lid in the iris model's 71 contour points: corner to corner (MediaPipe's
#: ``update_face_landmarks_calculator.cc``: 9 lower-lid points, then 7 upper-lid points).
LOWER_LID = slice(0, 9)


@dataclass(frozen=True)
class Iris:
    """One eye from the iris model.

    Attributes
    ----------
    centre : ndarray of shape (2,), frame pixels
    radius : float
        Mean distance of the four iris-edge points from the centre, frame pixels.
    contour : ndarray of shape (71, 2), frame pixels
        The model's eye-contour points: lower lid (9, corner to corner), upper lid (7, corners
        excluded), then rings around the eye and the brow.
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
        Lid-to-lid height over corner-to-corner width from the mesh's six lid points (the paper's
        closed-eye measure).
    lid_gap : float
        How far the iris centre lies above the iris model's lower lid, in iris radii, measured
        across the eye line (:func:`lid_gap`); NaN when the eye is closed and it was not measured,
        or when the iris centre lies beyond the eye's corners.
    reason : str or None
        ``"closed"``, ``"not_visible"``, or None when the eye can be seen.
    """

    openness: float
    lid_gap: float
    reason: str | None


def eye_visibility(
    six: np.ndarray,
    iris: Iris,
    *,
    closed_ratio: float = 0.10,
    min_lid_gap: float = MIN_LID_GAP,
) -> EyeVisibility:
    """Step 3's first test on the mesh path: is there an eye to find a pupil in?

    Parameters
    ----------
    six : ndarray of shape (6, 2), frame pixels
        The eye's six mesh lid points in iBUG order (``RIGHT_EYE_SIX``, ``LEFT_EYE_SIX`` of
        :mod:`gaze_pipeline.vision.mesh`): corner, two upper, corner, two lower, left to right.
    iris : Iris
        The iris model on this eye.
    closed_ratio : float, default 0.10
        The paper's rule: an eye whose height is below this share of its width is closed.
    min_lid_gap : float, default :data:`MIN_LID_GAP`
        An iris centre less than this many iris radii above the iris model's own lower lid is not
        an iris that can be seen (the module's docstring says why). Chosen on visible eyes only and
        checked on the sunglasses clip nobody chose it on.

    Returns
    -------
    EyeVisibility

    Examples
    --------
    A level eye 30 px wide, its iris (radius 5 px) resting on the lower lid, then sunk below it:

    >>> import numpy as np
    >>> six = np.array([[0, 0], [10, -4], [20, -4], [30, 0], [20, 4], [10, 4]], float)
    >>> lower = np.column_stack([np.linspace(0, 30, 9), 4 * np.sin(np.linspace(0, np.pi, 9))])
    >>> contour = np.vstack([lower, np.zeros((62, 2))])
    >>> eye_visibility(six, Iris(np.array([15.0, -1.0]), 5.0, contour)).reason is None
    True
    >>> eye_visibility(six, Iris(np.array([15.0, 3.5]), 5.0, contour)).reason
    'not_visible'
    """
    openness = eye_openness(six)
    if openness < closed_ratio:
        return EyeVisibility(openness, float("nan"), "closed")
    gap = lid_gap(six[0], six[3], iris)
    seen = bool(gap >= min_lid_gap)  # False for NaN: an iris beyond the corners
    return EyeVisibility(openness, gap, None if seen else "not_visible")


def lid_gap(corner_a: np.ndarray, corner_b: np.ndarray, iris: Iris) -> float:
    """Height of the iris centre above the iris model's lower lid, in iris radii.

    The lower lid (:data:`LOWER_LID` of ``iris.contour``) is read at the iris centre's place along
    the eye line, by linear interpolation between its points; the height is measured across the
    eye line, positive when the lid lies below the centre.

    Parameters
    ----------
    corner_a, corner_b : ndarray of shape (2,), frame pixels
        The eye's corners (the mesh's), left then right in the image: they give the eye line.
    iris : Iris

    Returns
    -------
    float
        About 1 on a seen eye looking ahead; NaN when the eye line or the radius is degenerate, or
        when the iris centre lies beyond the lower lid's ends.
    """
    ux, uy = float(corner_b[0] - corner_a[0]), float(corner_b[1] - corner_a[1])
    width = math.hypot(ux, uy)
    if width <= 0 or not iris.radius > 0:
        return float("nan")
    ux, uy = ux / width, uy / width
    lid = iris.contour[LOWER_LID] - iris.centre
    along = lid @ (ux, uy)
    across = lid @ (-uy, ux)  # the eye line turned 90 degrees: downward in the image
    order = np.argsort(along)
    along, across = along[order], across[order]
    if not along[0] <= 0.0 <= along[-1]:
        return float("nan")
    return float(np.interp(0.0, along, across)) / iris.radius
