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

3. **A dark lens.** Between the lids and the iris model's third ring around the eye lies the
   skin of the lids. In shadow under the brow it is darker than the nose tip, but not by much: at
   least 0.39 of it on 99.5 % of the eyes of each clear-glasses clip and 0.26 on 99 % of the
   photos' (one photo under hard top light has 0.10). Behind sunglasses it is the lens, and
   category 3 and 4 lenses pass at most 18 % of the light. Lids' skin darker than
   ``min_periocular`` times the nose tip's is a lens: ``"not_visible"``. This catches the dark
   lens through which a faint eye still shows, which the iris model reads as an eye.

Why not the contrast of iris against sclera: reflective lenses mirror the car interior, so the
"white" of an eye behind them often holds bright reflections, while a seen eye behind spectacles
shows glare on the iris or is dim at night; on the shared clips the two overlap over most of their
range (``benchmarks/eye_visibility.py`` prints it), and the two tests above separate them better.

Limits, measured in ``benchmarks/eye_visibility.py`` on lenses painted over both eyes of the
photos: dark lenses, 11 % of the photos keep both eyes; a lens that mirrors a bright scene is not
dark, and the iris model reads it as an eye often: 48 % keep both. dash_11's lenses, reflective but
dim (lids' skin at 0.27 of the nose tip or more), are caught by the lid gap alone.
"""

import math
from dataclasses import dataclass

import numpy as np

from gaze_pipeline.vision.pupil import eye_openness

#: Default of ``min_lid_gap``: the 1st percentile of the lid gap of visible eyes (the shared
#: annotated photos and the three clear-glasses clips, each set weighted alike), in iris radii;
#: chosen leave-one-set-out it ranges 0.29-0.43 (``benchmarks/eye_visibility.py`` prints both).
MIN_LID_GAP = 0.38

#: Default of ``min_periocular``: lids' skin darker than this share of the nose tip's is a lens
#: (sunglasses of categories 3 and 4 pass 3-18 % of the light; visible eyes' 1st percentile: 0.26
#: on the photos, 0.40-0.51 on the clear-glasses clips, ``benchmarks/eye_visibility.py``).
MIN_PERIOCULAR = 0.20

#: Mesh vertex of the nose tip: skin that the mesh sees at every pose it follows, never behind a lens.
NOSE_TIP = 1

#: Indices of the lower lid in the iris model's 71 contour points: corner to corner (MediaPipe's
#: ``update_face_landmarks_calculator.cc``: 9 lower-lid points, then 7 upper-lid points).
LOWER_LID = slice(0, 9)
#: The lids (16 points: lower lid corner to corner, then the upper lid), and the model's third ring
#: around the eye (points 32-40 below, 41-47 above), point by point outward of them.
LIDS = slice(0, 16)
RING = slice(32, 48)
#: Where the lids' skin is read: a third and two thirds of the way from each lid point to its ring
#: point.
SKIN_STEPS = np.array([1 / 3, 2 / 3])[:, None, None]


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
    periocular : float
        Median grey level of the lids' skin over the nose tip's (:func:`periocular_ratio`); NaN
        when not measured (closed, or not visible by the lid gap already).
    reason : str or None
        ``"closed"``, ``"not_visible"``, or None when the eye can be seen.
    """

    openness: float
    lid_gap: float
    periocular: float
    reason: str | None


def eye_visibility(
    gray: np.ndarray,
    six: np.ndarray,
    iris: Iris,
    *,
    skin: float,
    closed_ratio: float = 0.10,
    min_lid_gap: float = MIN_LID_GAP,
    min_periocular: float = MIN_PERIOCULAR,
) -> EyeVisibility:
    """Step 3's first test on the mesh path: is there an eye to find a pupil in?

    Parameters
    ----------
    gray : ndarray of shape (height, width), uint8
        The frame.
    six : ndarray of shape (6, 2), frame pixels
        The eye's six mesh lid points in iBUG order (``RIGHT_EYE_SIX``, ``LEFT_EYE_SIX`` of
        :mod:`gaze_pipeline.vision.mesh`): corner, two upper, corner, two lower, left to right.
    iris : Iris
        The iris model on this eye.
    skin : float
        The face's skin grey level, :func:`skin_level` of the frame (once per frame, for both eyes).
    closed_ratio : float, default 0.10
        The paper's rule: an eye whose height is below this share of its width is closed.
    min_lid_gap : float, default :data:`MIN_LID_GAP`
        An iris centre less than this many iris radii above the iris model's own lower lid is not
        an iris that can be seen (the module's docstring says why). Chosen on visible eyes only and
        checked on the sunglasses clip nobody chose it on.
    min_periocular : float, default :data:`MIN_PERIOCULAR`
        Lids' skin darker than this share of ``skin`` is a dark lens.

    Returns
    -------
    EyeVisibility

    Examples
    --------
    A level eye 30 px wide on an even grey, its iris (radius 5 px) resting on the lower lid, then
    sunk below it, then behind a lens as dark as a tenth of the skin:

    >>> import numpy as np
    >>> six = np.array([[0, 0], [10, -4], [20, -4], [30, 0], [20, 4], [10, 4]], float) + 20
    >>> x = np.linspace(0, 30, 9)
    >>> bulge = 4 * np.sin(x * np.pi / 30)
    >>> lids = np.r_[np.c_[x, bulge], np.c_[x, -bulge][1:-1]]  # lower lid, then upper
    >>> ring = 2 * lids - (15, 0)
    >>> contour = np.vstack([lids, np.zeros((16, 2)), ring, np.zeros((23, 2))]) + 20
    >>> gray = np.full((70, 70), 120, np.uint8)
    >>> seen = eye_visibility(gray, six, Iris(np.array([35.0, 19.0]), 5.0, contour), skin=120)
    >>> seen.reason, round(seen.lid_gap, 2), seen.periocular
    (None, 1.0, 1.0)
    >>> eye_visibility(gray, six, Iris(np.array([35.0, 23.5]), 5.0, contour), skin=120).lid_gap
    0.1
    >>> eye_visibility(gray // 10, six, Iris(np.array([35.0, 19.0]), 5.0, contour), skin=120).reason
    'not_visible'
    """
    openness = eye_openness(six)
    nan = float("nan")
    if openness < closed_ratio:
        return EyeVisibility(openness, nan, nan, "closed")
    gap = lid_gap(six[0], six[3], iris)
    if not gap >= min_lid_gap:  # NaN too: an iris beyond the corners
        return EyeVisibility(openness, gap, nan, "not_visible")
    periocular = periocular_ratio(gray, iris, skin)
    dark = periocular < min_periocular  # False for NaN: nothing to tell by
    return EyeVisibility(openness, gap, periocular, "not_visible" if dark else None)


def skin_level(gray: np.ndarray, mesh: np.ndarray) -> float:
    """The face's skin grey level: the median of a square around the nose tip (:data:`NOSE_TIP`),
    its side 0.3 times the width of the person's right eye.

    Parameters
    ----------
    gray : ndarray of shape (height, width), uint8
    mesh : ndarray of shape (468, 2), frame pixels
        The face mesh's points.

    Returns
    -------
    float
        NaN when the square lies outside the frame.
    """
    half = max(1, int(0.15 * math.hypot(*(mesh[133] - mesh[33]))))
    x, y = np.round(mesh[NOSE_TIP]).astype(int)
    patch = gray[max(y - half, 0) : y + half + 1, max(x - half, 0) : x + half + 1]
    return float(np.median(patch)) if patch.size else float("nan")


def periocular_ratio(gray: np.ndarray, iris: Iris, skin: float) -> float:
    """Median grey level of the lids' skin over ``skin``: 32 pixels between the iris model's lids
    (:data:`LIDS`) and its third ring around the eye (:data:`RING`), at :data:`SKIN_STEPS`.

    Parameters
    ----------
    gray : ndarray of shape (height, width), uint8
    iris : Iris
    skin : float
        :func:`skin_level`.

    Returns
    -------
    float
        NaN when no such pixel lies in the frame or ``skin`` is not known (the test then passes: it
        cannot tell).
    """
    lids, ring = iris.contour[LIDS], iris.contour[RING]
    x, y = np.round(lids + SKIN_STEPS * (ring - lids)).reshape(-1, 2).astype(int).T
    h, w = gray.shape[:2]
    inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    if not inside.any() or not skin > 0:
        return float("nan")
    return float(np.median(gray[y[inside], x[inside]])) / skin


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
