"""Step 3 of the pipeline: pupil detection inside the eye found by face alignment.

The paper's method (``method="cdf"``, after Asadifard & Shanbezadeh's CDF analysis) takes six steps:

1. crop the eye from its six landmarks;
2. remove the pixels outside the eye polygon;
3. rescale intensity so the 2nd percentile becomes 0 and the 98th becomes 1;
4. threshold by the intensity CDF: the darkest ``cdf_threshold`` share of the eye becomes the blob;
5. an opening, then 6. a closing, with disk-shaped windows;

searching the 3 x 3 x 3 grid of (CDF threshold, opening size, closing size) exhaustively for the
largest circle-shaped blob, whose centroid is the pupil. Two pruning rules flag failures: an eye whose
height is below 10 % of its width is closed; a best blob under 5 px is an alignment failure.

Every method keeps those steps and rules, so the pruning flags mean the same thing whichever
finds the centre; the methods differ in the centre they report:

- ``"cdf"``: the blob's centroid (the paper, as written);
- ``"disk"``: the darkest disk of the iris's size, by template matching;
- ``"isophote"``: Valenti & Gevers's isophote curvature centres (CVPR 2008);
- ``"timm"``: Timm & Barth's means of gradients over the whole eye, weighted by darkness (VISAPP 2011);
- ``"gradient"``: Timm & Barth's means of gradients searched only near the blob, on a finer patch;
- ``"vote"`` (the default, :data:`DEFAULT_METHOD`): the coordinate-wise median of the ``cdf``,
  ``disk``, ``isophote`` and ``timm`` centres, so one method's miss is outvoted.

The default was chosen by 5-fold cross-validation on human-clicked pupils of real photos
(benchmarks/pupil_cv.py): it is the only method whose gain over ``cdf`` at BioID e <= 0.05 exceeds
the fold-to-fold spread, within 1.5 ms per eye.

All work happens on an eye patch resampled to a fixed eye width (:data:`EYE_WIDTH_PX`, per method),
so the morphology windows mean the same thing for every face size; areas are reported in frame
pixels. The ``gradient`` method works on a finer patch, as it was designed.
"""

import math
import statistics
from dataclasses import dataclass
from functools import cached_property, lru_cache

import cv2
import numpy as np

#: Reason codes carried by a pupil that was not found.
REASONS = {
    "no_face": "no face was detected in the frame",
    "outside_frame": "the eye lies (partly) outside the frame",
    "closed": "eye height below 10% of its width: the eye is closed",
    "no_blob": "no circle-shaped blob of at least 5 px: face alignment likely missed the eye",
}

METHODS = ("vote", "cdf", "disk", "isophote", "timm", "gradient")
#: The method :func:`detect_pupil` uses unless told otherwise.
DEFAULT_METHOD = "vote"

#: The methods whose centres :func:`vote_of_centres` combines by default.
VOTERS = ("cdf", "disk", "isophote", "timm")
#: Width of the resampled eye patch per method, pixels (corner to corner).
EYE_WIDTH_PX = {"cdf": 40, "gradient": 100, "disk": 40, "isophote": 40, "timm": 40, "vote": 40}
#: Margin around the eye landmarks' bounding box in the patch, as a fraction of the eye width.
EYE_MARGIN = 0.15

#: The paper's search grid: 3 values each of the CDF threshold, opening and closing window sizes.
CDF_THRESHOLDS = (0.10, 0.15, 0.20)
OPENING_SIZES = (1, 3, 5)
CLOSING_SIZES = (1, 3, 5)


@dataclass(frozen=True)
class Pupil:
    """A pupil centre in frame pixels.

    Attributes
    ----------
    x, y : float
        Centre, pixels in the frame (NaN when not found).
    found : bool
    reason : str or None
        One of :data:`REASONS` when not found.
    openness : float
        Eye height over eye width (NaN when unknown).
    blob_area : float
        Area of the chosen blob, frame pixels (0 when none).
    params : tuple of (float, int, int) or None
        The (CDF threshold, opening, closing) that gave the chosen blob.
    """

    x: float
    y: float
    found: bool
    reason: str | None
    openness: float = float("nan")
    blob_area: float = 0.0
    params: tuple[float, int, int] | None = None

    @classmethod
    def missing(cls, reason: str, openness: float = float("nan"), blob_area: float = 0.0) -> "Pupil":
        return cls(float("nan"), float("nan"), False, reason, openness, blob_area)

    def as_dict(self) -> dict:
        return {
            "x": None if not self.found else round(self.x, 2),
            "y": None if not self.found else round(self.y, 2),
            "found": self.found,
            "reason": self.reason,
        }


def eye_openness(eye: np.ndarray) -> float:
    """Eye height over eye width from its six landmarks.

    Parameters
    ----------
    eye : ndarray of shape (6, 2)
        Landmarks in dlib order: outer corner, two upper lid points, inner corner, two lower lid points.

    Returns
    -------
    float
        Mean lid-to-lid distance divided by the corner-to-corner distance.
    """
    width = np.linalg.norm(eye[3] - eye[0])
    height = 0.5 * (np.linalg.norm(eye[1] - eye[5]) + np.linalg.norm(eye[2] - eye[4]))
    return float(height / width) if width > 0 else 0.0


@dataclass(frozen=True)
class EyePatch:
    """An eye resampled to a fixed width.

    Attributes
    ----------
    image : ndarray of shape (h, w), float32
        Grayscale values 0..255.
    mask : ndarray of shape (h, w), bool
        Inside the eye polygon.
    affine : ndarray of shape (2, 3)
        Maps frame pixels to patch pixels.
    scale : float
        Patch pixels per frame pixel.
    eye_width : int
        Corner-to-corner eye width in patch pixels.
    """

    image: np.ndarray
    mask: np.ndarray
    affine: np.ndarray
    scale: float
    eye_width: int

    @cached_property
    def rescaled(self) -> np.ndarray:
        """Steps 2 and 3 (:func:`rescale_intensity`), computed once."""
        return rescale_intensity(self.image, self.mask)

    @cached_property
    def outside(self) -> np.ndarray:
        """Outside the eye polygon, where the centre finders may not place a centre; computed once."""
        return ~self.mask

    def to_frame(self, x: float, y: float) -> tuple[float, float]:
        inverse = cv2.invertAffineTransform(self.affine)
        fx, fy = inverse @ np.array([x, y, 1.0])
        return float(fx), float(fy)


def crop_eye(image: np.ndarray, eye: np.ndarray, width_px: int = EYE_WIDTH_PX["cdf"]) -> EyePatch | None:
    """Step 1: cut the eye out of the frame, resampled so it is ``width_px`` wide corner to corner.

    Returns ``None`` when the eye's box leaves the frame.
    """
    width = np.linalg.norm(eye[3] - eye[0])
    if width < 2:
        return None
    lo = eye.min(axis=0) - EYE_MARGIN * width
    hi = eye.max(axis=0) + EYE_MARGIN * width
    h, w = image.shape[:2]
    if lo[0] < 0 or lo[1] < 0 or hi[0] > w - 1 or hi[1] > h - 1:
        return None
    scale = width_px / width
    size = np.ceil((hi - lo) * scale).astype(int) + 1
    affine = np.array([[scale, 0, -lo[0] * scale], [0, scale, -lo[1] * scale]])
    patch = cv2.warpAffine(image, affine, (int(size[0]), int(size[1])), flags=cv2.INTER_LINEAR)
    polygon = (eye - lo) * scale
    mask = np.zeros(patch.shape, np.uint8)
    cv2.fillPoly(mask, [np.round(polygon * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
    return EyePatch(patch.astype(np.float32), mask.view(bool), affine, scale, width_px)


def rescale_intensity(patch: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Steps 2 and 3: blank the pixels outside the polygon (to 1, bright) and map the 2nd/98th
    percentiles of the pixels inside to 0/1, clipped."""
    lo, hi = quantiles(patch[mask], (0.02, 0.98))
    out = np.clip((patch - lo) / max(hi - lo, 1e-6), 0, 1)
    out[~mask] = 1.0
    return out.astype(np.float32)


def quantiles(values: np.ndarray, q: tuple[float, ...]) -> tuple[np.float64, ...]:
    """``np.quantile(values, q)`` bit for bit (its default, linear interpolation), without the
    overhead that is most of its cost on an eye's few hundred pixels.

    Parameters
    ----------
    values : ndarray of shape (n,), float32
    q : tuple of float in [0, 1]

    Returns
    -------
    tuple of numpy.float64, one per ``q``
    """
    values = np.sort(values)
    last = len(values) - 1
    out = []
    for share in q:
        index = last * share
        below = min(math.floor(index), last)
        gamma = np.float64(index - below)
        lo, hi = values[below], values[min(below + 1, last)]
        # numpy's interpolation: from the nearer neighbour, the difference in the values' precision.
        step = hi - lo
        out.append(lo + step * gamma if gamma < 0.5 else hi - step * (1 - gamma))
    return tuple(out)


@lru_cache
def _kernel(size: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))


def cdf_steps(patch: EyePatch, cdf_threshold: float, opening: int, closing: int) -> dict[str, np.ndarray]:
    """The six intermediate images of the CDF method for one parameter set (for drawing).

    Returns
    -------
    dict of str to ndarray of shape (h, w), float32 in [0, 1]
        ``crop``, ``masked``, ``rescaled``, ``threshold``, ``opening``, ``closing``; the blob is 1.
    """
    crop = patch.image / 255.0
    masked = np.where(patch.mask, crop, 1.0)
    rescaled = rescale_intensity(patch.image, patch.mask)
    binary = _threshold(rescaled, patch.mask, cdf_threshold)
    opened = _morph(binary, cv2.MORPH_OPEN, opening)
    closed = _morph(opened, cv2.MORPH_CLOSE, closing)
    return {
        "crop": crop.astype(np.float32),
        "masked": masked.astype(np.float32),
        "rescaled": rescaled,
        "threshold": binary.astype(np.float32),
        "opening": opened.astype(np.float32),
        "closing": closed.astype(np.float32),
    }


def _threshold(rescaled: np.ndarray, mask: np.ndarray, cdf_threshold: float) -> np.ndarray:
    # The pupil is the dark end of the eye's intensity CDF.
    level = np.quantile(rescaled[mask], cdf_threshold)
    return ((rescaled <= level) & mask).astype(np.uint8)


@dataclass(frozen=True)
class CdfBlob:
    """The blob the CDF search chose on an eye patch (steps 3-6), in patch pixels.

    Attributes
    ----------
    area : int
        Pixels in the blob.
    cx, cy : float
        Its centroid, patch pixels.
    mask : ndarray of shape (h, w), bool
        The blob on the patch.
    params : tuple of (float, int, int)
        The (CDF threshold, opening, closing) of the grid that gave it.
    """

    area: int
    cx: float
    cy: float
    mask: np.ndarray
    params: tuple[float, int, int]


def search_cdf_blob(patch: EyePatch, max_aspect: float = 2.0) -> CdfBlob | None:
    """Steps 3-6 over the 27-combination grid: the largest circle-shaped blob, or ``None``.

    "Circle-shaped" is a bounding box whose sides differ by at most ``max_aspect`` times. Ties go to
    the first blob in the paper's search order (threshold, then opening, then closing).

    The 27 binary images are tiles of one image, so that each window size and the connected
    components run once over all of them: the eye polygon's box at the three thresholds side by
    side, opened at each size and stacked, then closed at each size and stacked. Each tile has a
    zero border as wide as the largest window, which keeps an opening or closing (two passes of
    half that radius) from reaching a neighbouring tile or the image edge, so every tile equals
    the image the paper's loop would make.
    """
    rescaled = patch.rescaled
    x0, y0, w, h = cv2.boundingRect(patch.mask.view(np.uint8))
    box = np.s_[y0 : y0 + h, x0 : x0 + w]
    inside, mask = rescaled[box], patch.mask[box]
    pad = max(OPENING_SIZES + CLOSING_SIZES)
    tile_h, tile_w = h + 2 * pad, w + 2 * pad
    n_o, n_c = len(OPENING_SIZES), len(CLOSING_SIZES)
    thresholds = np.zeros((tile_h, len(CDF_THRESHOLDS) * tile_w), np.uint8)
    # The pupil is the dark end of the eye's intensity CDF.
    for i, level in enumerate(quantiles(inside[mask], CDF_THRESHOLDS)):
        tile = thresholds[pad : pad + h, i * tile_w + pad : i * tile_w + pad + w]
        np.less_equal(inside, level, out=tile)
        tile &= mask
    opened = np.concatenate([_morph(thresholds, cv2.MORPH_OPEN, o) for o in OPENING_SIZES])
    closed = np.concatenate([_morph(opened, cv2.MORPH_CLOSE, c) for c in CLOSING_SIZES])
    # 16-bit labels (far fewer components than 65536 in a few thousand pixels) take OpenCV's
    # faster path: the same labels in a third of the time of 32-bit ones.
    _, labels, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8, ltype=cv2.CV_16U)
    left, top, bw, bh, area = stats[1:].T
    round_ = np.flatnonzero(np.maximum(bw, bh) <= max_aspect * np.minimum(bw, bh))
    if len(round_) == 0:
        return None
    # Tile row = closing index * n_o + opening index, tile column = threshold index.
    row, col = top[round_] // tile_h, left[round_] // tile_w
    order = (col * n_o + row % n_o) * n_c + row // n_o
    i = np.lexsort((round_, order, -area[round_]))[0]
    row, col, label = row[i], col[i], round_[i] + 1
    r0, c0 = row * tile_h + pad, col * tile_w + pad
    blob = np.zeros(patch.mask.shape, bool)
    blob[box] = labels[r0 : r0 + h, c0 : c0 + w] == label
    ys, xs = np.nonzero(blob)
    params = (CDF_THRESHOLDS[col], OPENING_SIZES[row % n_o], CLOSING_SIZES[row // n_o])
    return CdfBlob(len(xs), xs.sum() / len(xs), ys.sum() / len(ys), blob, params)


def _morph(binary: np.ndarray, op: int, size: int) -> np.ndarray:
    # A window of 1 leaves the image as it is.
    return cv2.morphologyEx(binary, op, _kernel(size)) if size > 1 else binary


def _strong_gradients(patch: EyePatch, stride: int = 1) -> tuple[np.ndarray, ...]:
    """Positions ``(xs, ys)`` and unit vectors ``(gxs, gys)`` of the strong image gradients inside
    the eye (Timm & Barth's threshold: magnitude above mean + 0.3 std), every ``stride``-th one."""
    smooth = cv2.GaussianBlur(patch.image, (0, 0), 1.0)
    gx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3)
    magnitude = np.hypot(gx, gy)
    # Eyelid edges lie on the polygon's border: keep gradients strictly inside it.
    inner = cv2.erode(patch.mask.view(np.uint8), _kernel(3)).view(bool)
    if np.count_nonzero(inner) < 10:
        inner = patch.mask
    mags = magnitude[inner]
    strong = inner & (magnitude > mags.mean() + 0.3 * mags.std())
    ys, xs = np.nonzero(strong)
    m, gx, gy = magnitude[strong], gx[strong], gy[strong]
    if stride > 1:
        ys, xs, m, gx, gy = ys[::stride], xs[::stride], m[::stride], gx[::stride], gy[::stride]
    return xs, ys, gx / m, gy / m


def _gradient_vote(cx: np.ndarray, cy: np.ndarray, gradients: tuple[np.ndarray, ...]) -> np.ndarray:
    """Timm & Barth's objective for candidate centres ``(cx, cy)``: the mean over the strong
    gradients ``g_i`` at ``x_i`` of ``max(0, d_i . g_i)^2``, ``d_i = (x_i - c) / |x_i - c|``."""
    xs, ys, gxs, gys = gradients
    # x_i - c = (dx, dy) with dx depending only on the candidate's column and dy on its row, so the
    # terms dx gx, dy gy, dx^2 and dy^2 are small (column or row, gradient) tables, gathered into
    # (candidate, gradient) arrays: the same float32 operations as on per-candidate dx and dy, with
    # fewer passes over those arrays, which are the method's whole cost.
    x0, y0 = cx.min(), cy.min()
    dx = xs.astype(np.float32) - np.arange(x0, cx.max() + 1, dtype=np.float32)[:, None]
    dy = ys.astype(np.float32) - np.arange(y0, cy.max() + 1, dtype=np.float32)[:, None]
    column, row = cx - x0, cy - y0
    dot = (dx * gxs)[column]
    dot += (dy * gys)[row]
    cv2.threshold(dot, 0, 0, cv2.THRESH_TOZERO, dst=dot)  # max(0, dot), faster than np.maximum's
    dot *= dot
    # A gradient at the candidate itself has a zero dot product: make it 0 / tiny, not 0 / 0. The
    # tiny term vanishes in the sum with any nonzero dy^2 (an integer), so it can sit in the table.
    dx2, dy2 = dx * dx, dy * dy
    dx2[dx2 == 0] = np.float32(1e-12)
    distance2 = dx2[column]
    distance2 += dy2[row]
    dot /= distance2
    return dot.sum(axis=1) / max(len(xs), 1)


def refine_by_gradients(patch: EyePatch, blob: CdfBlob, search_radius: float = 0.1) -> tuple[float, float]:
    """Timm & Barth's means-of-gradients centre, searched in the blob's neighbourhood.

    The centre maximises the vote of the strong gradients (:func:`_gradient_vote`): dark-to-bright
    edges all around it. Only outward gradients vote, so a glint's edges do not; no darkness weight,
    since the candidates already lie on the dark CDF blob.

    Parameters
    ----------
    patch : EyePatch
    blob : the CDF blob found on ``patch``.
    search_radius : float, default 0.1
        Candidates are the pixels within this fraction of the eye width of the blob.

    Returns
    -------
    (x, y) : patch pixels
    """
    # Every other strong gradient halves the cost and, measured, loses nothing.
    gradients = _strong_gradients(patch, stride=2)
    if len(gradients[0]) < 3:
        return blob.cx, blob.cy
    r = max(1, int(round(search_radius * patch.eye_width)))
    near = cv2.dilate(blob.mask.astype(np.uint8), _kernel(2 * r + 1)).astype(bool)
    cy, cx = np.nonzero(near & patch.mask)
    best = int(np.argmax(_gradient_vote(cx, cy, gradients)))
    return float(cx[best]), float(cy[best])


def means_of_gradients(patch: EyePatch, blob: CdfBlob, darkness_sigma: float = 0.05) -> tuple[float, float]:
    """Timm & Barth's eye centre over the whole eye: the gradient vote (:func:`_gradient_vote`)
    times the darkness of the candidate, ``255 - I*`` with ``I*`` the eye smoothed by a Gaussian of
    ``darkness_sigma`` eye widths.

    Returns
    -------
    (x, y) : patch pixels
    """
    gradients = _strong_gradients(patch)
    if len(gradients[0]) < 3:
        return blob.cx, blob.cy
    cy, cx = np.nonzero(patch.mask)
    dark = 255.0 - cv2.GaussianBlur(patch.image, (0, 0), darkness_sigma * patch.eye_width)[patch.mask]
    best = int(np.argmax(_gradient_vote(cx, cy, gradients) * dark))
    return float(cx[best]), float(cy[best])


def darkest_disk(patch: EyePatch, blob: CdfBlob, iris_radius: float = 0.2) -> tuple[float, float]:
    """The centre of the darkest disk of the iris's size inside the eye (template matching).

    The mean rescaled intensity (step 3, the skin outside the polygon bright) over a disk of
    ``iris_radius`` eye widths, smallest at the iris: lids covering part of it count as bright,
    so the disk still prefers the iris to the dark lashes along a lid.

    Returns
    -------
    (x, y) : patch pixels, to a fraction of a pixel by a parabola through the minimum's neighbours.
    """
    disk = _mean_disk(iris_radius * patch.eye_width)
    mean = cv2.filter2D(patch.rescaled, -1, disk, borderType=cv2.BORDER_REPLICATE)
    mean[patch.outside] = np.inf
    y, x = divmod(int(np.argmin(mean)), mean.shape[1])
    return x + _parabola_offset(mean[y, x - 1 : x + 2]), y + _parabola_offset(mean[y - 1 : y + 2, x])


@lru_cache
def _mean_disk(radius: float) -> np.ndarray:
    # The averaging window of a disk of ``radius`` pixels, made once per radius.
    n = int(np.ceil(radius))
    yy, xx = np.mgrid[-n : n + 1, -n : n + 1]
    disk = (xx * xx + yy * yy <= radius * radius).astype(np.float32)
    return disk / disk.sum()


def _parabola_offset(values: np.ndarray) -> float:
    # The vertex of the parabola through three neighbours, when all three are in the eye.
    if len(values) < 3 or not np.isfinite(values).all():
        return 0.0
    before, at, after = values
    curvature = before - 2 * at + after
    # Python's min and max: np.clip costs more than the rest of this on one number.
    return float(min(max(0.5 * (before - after) / curvature, -0.5), 0.5)) if curvature > 0 else 0.0


def isophote_centre(patch: EyePatch, blob: CdfBlob, sigma: float = 0.04) -> tuple[float, float]:
    """Valenti & Gevers's isophote centres: every pixel votes for the centre of the circle that its
    isophote (line of equal intensity) osculates, weighted by the curvedness; the most voted point.

    Only pixels whose isophote curves around a darker centre vote, and only for centres inside the
    eye. ``sigma`` is the Gaussian scale of the derivatives, in eye widths; the votes are smoothed
    at the same scale.

    Returns
    -------
    (x, y) : patch pixels
    """
    s = sigma * patch.eye_width
    smooth = cv2.GaussianBlur(patch.image, (0, 0), s)
    lx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
    ly = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
    lxx = cv2.Sobel(smooth, cv2.CV_32F, 2, 0, ksize=3, scale=1 / 4)
    lyy = cv2.Sobel(smooth, cv2.CV_32F, 0, 2, ksize=3, scale=1 / 4)
    lxy = cv2.Sobel(smooth, cv2.CV_32F, 1, 1, ksize=3, scale=1 / 4)
    # The displacement to the osculating circle's centre is -g |g|^2 / denominator; a positive
    # denominator means the centre is darker than the isophote.
    denominator = ly * ly * lxx - 2 * lx * lxy * ly + lx * lx * lyy
    voting = patch.mask & (denominator > 1e-6)
    ys, xs = np.nonzero(voting)
    lx, ly, lxx, lxy, lyy = lx[voting], ly[voting], lxx[voting], lxy[voting], lyy[voting]
    k = (lx**2 + ly**2) / denominator[voting]
    tx = np.round(xs - lx * k).astype(int)
    ty = np.round(ys - ly * k).astype(int)
    h, w = patch.mask.shape
    keep = (tx >= 0) & (tx < w) & (ty >= 0) & (ty < h)
    curvedness = np.sqrt(lxx**2 + 2 * lxy**2 + lyy**2)
    votes = np.bincount(ty[keep] * w + tx[keep], curvedness[keep], h * w).reshape(h, w).astype(np.float32)
    votes = cv2.GaussianBlur(votes, (0, 0), s)
    votes[patch.outside] = -1
    y, x = divmod(int(np.argmax(votes)), w)
    if votes[y, x] <= 0:
        return blob.cx, blob.cy
    return float(x), float(y)


def vote_of_centres(
    patch: EyePatch, blob: CdfBlob, voters: tuple[str, ...] = VOTERS, rule: str = "median"
) -> tuple[float, float]:
    """A vote of several methods' centres, each at its defaults: their coordinate-wise median
    (``rule="median"``), so one method's miss is outvoted, or their mean (``"mean"``).

    Returns
    -------
    (x, y) : patch pixels
    """
    xs, ys = zip(*(_CENTRES[m](patch, blob) for m in voters))
    if rule == "median":
        # statistics.median is np.median's arithmetic on a few numbers, without its overhead.
        return float(statistics.median(xs)), float(statistics.median(ys))
    return float(np.mean(xs)), float(np.mean(ys))


def _blob_centroid(patch: EyePatch, blob: CdfBlob) -> tuple[float, float]:
    return blob.cx, blob.cy


#: The centre found on the patch, given the CDF blob, per method.
_CENTRES = {
    "cdf": _blob_centroid,
    "gradient": refine_by_gradients,
    "disk": darkest_disk,
    "isophote": isophote_centre,
    "timm": means_of_gradients,
    "vote": vote_of_centres,
}


def detect_pupil(
    image: np.ndarray,
    eye: np.ndarray,
    *,
    method: str = DEFAULT_METHOD,
    closed_ratio: float = 0.10,
    min_blob_area: float = 5.0,
    **options,
) -> Pupil:
    """Find the pupil of one eye.

    Parameters
    ----------
    image : ndarray of shape (height, width), uint8
        Grayscale frame.
    eye : ndarray of shape (6, 2)
        The eye's six landmarks in frame pixels (36-41 for the person's right eye, 42-47 left).
    method : {"vote", "cdf", "disk", "isophote", "timm", "gradient"}, default "vote"
        ``"cdf"`` is the paper's method as written; the others report another centre after the same
        steps and pruning (see the module docstring).
    closed_ratio : float, default 0.10
        An eye whose height is below this fraction of its width is closed (paper: 10 %).
    min_blob_area : float, default 5.0
        A best blob smaller than this (frame pixels) means alignment missed the eye (paper: 5 px).
    **options
        Parameters of the method's centre finder, e.g. ``iris_radius`` of :func:`darkest_disk`.

    Returns
    -------
    Pupil

    Examples
    --------
    The astronaut photo that ships with scikit-image, its face found and aligned first:

    >>> import cv2, skimage.data
    >>> from gaze_pipeline.markup import RIGHT_EYE
    >>> from gaze_pipeline.vision import FaceDetector, LandmarkPredictor
    >>> image = cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2GRAY)
    >>> landmarks = LandmarkPredictor()(image, FaceDetector()(image))
    >>> pupil = detect_pupil(image, landmarks[RIGHT_EYE])
    >>> pupil.found, round(pupil.x), round(pupil.y)
    (True, 203, 100)
    >>> detect_pupil(image, landmarks[RIGHT_EYE], method="cdf").found
    True
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    openness = eye_openness(eye)
    if openness < closed_ratio:
        return Pupil.missing("closed", openness)
    patch = crop_eye(image, eye, EYE_WIDTH_PX[method])
    if patch is None:
        return Pupil.missing("outside_frame", openness)
    blob = search_cdf_blob(patch)
    area = 0.0 if blob is None else blob.area / patch.scale**2
    if blob is None or area < min_blob_area:
        return Pupil.missing("no_blob", openness, area)
    px, py = _CENTRES[method](patch, blob, **options)
    x, y = patch.to_frame(px, py)
    return Pupil(x, y, True, None, openness, area, blob.params)
