"""Steps 1 and 2 of the pipeline: face detection and face alignment.

Face detection is dlib's HOG + linear SVM frontal detector (paper, "Face Detection"), tuned for a
low false-accept rate: one face per frame (the largest) and a score threshold. dlib's detector
slides an 80 x 80 window over an image pyramid, so it finds faces from about 80 px up; the cost
grows with the pixels searched.

Face alignment is dlib's cascade-of-regressors 68-point predictor (Kazemi & Sullivan), run on the
full-resolution frame. Landmark indices follow the iBUG 300-W markup (0-based):
jaw 0-16, brows 17-26, nose 27-35, person's right eye 36-41, left eye 42-47, mouth 48-67.

On video, :class:`FaceTracker` spends detection where it is needed (see its docstring): it confirms
the face it follows with the detector on a small window scaled from it, falls back to the naive
whole-frame search on the frame it loses it, and while it is lost watches where the driver's head
was, with whole-frame searches on a budget.
"""

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import dlib
import numpy as np

from .errors import ModelNotFoundError

N_LANDMARKS = 68
RIGHT_EYE = slice(36, 42)
LEFT_EYE = slice(42, 48)
NOSE_TIP = 30

#: Side of dlib's HOG detection window, pixels: smaller faces are not found.
HOG_WINDOW_PX = 80


@dataclass(frozen=True)
class FaceBox:
    """A detected face in full-resolution pixel coordinates.

    Attributes
    ----------
    left, top, right, bottom : float
        The detector's box, pixels.
    score : float
        The detector's score (HOG-SVM margin; dlib's default acceptance is 0; the CNN's confidence
        for :class:`StillFaceDetector`'s fallback).
    """

    left: float
    top: float
    right: float
    bottom: float
    score: float

    @property
    def width(self) -> float:
        return self.right - self.left

    @property
    def height(self) -> float:
        return self.bottom - self.top

    def as_list(self) -> list[float]:
        return [self.left, self.top, self.right, self.bottom]

    def grown(self, margin: float, shape: tuple[int, ...]) -> tuple[int, int, int, int]:
        """The box grown by ``margin`` times its size on every side, clipped to an image of
        ``shape``: integer ``(x0, y0, x1, y1)``."""
        h, w = shape[:2]
        x0 = int(max(0, self.left - margin * self.width))
        y0 = int(max(0, self.top - margin * self.height))
        x1 = int(min(w, np.ceil(self.right + margin * self.width)))
        y1 = int(min(h, np.ceil(self.bottom + margin * self.height)))
        return x0, y0, x1, y1


def _model_path(location: str, what: str) -> Path:
    hint = "install it with: pip install face-recognition-models==0.3.0"
    try:
        import face_recognition_models
    except ImportError as err:
        raise ModelNotFoundError(f"the {what} needs face-recognition-models; {hint}") from err
    path = Path(getattr(face_recognition_models, location)())
    if not path.is_file():
        raise ModelNotFoundError(f"{path}: {what} file missing; {hint}")
    return path


def landmark_model_path() -> Path:
    """Path of ``shape_predictor_68_face_landmarks.dat`` from the ``face-recognition-models`` package.

    Raises
    ------
    ModelNotFoundError
        If the package or its model file is absent, with the command that installs it.
    """
    return _model_path("pose_predictor_model_location", "68-point landmark model")


def cnn_face_model_path() -> Path:
    """Path of dlib's CNN face detector ``mmod_human_face_detector.dat`` (face-recognition-models)."""
    return _model_path("cnn_face_detector_model_location", "CNN face detector")


@lru_cache(maxsize=4)
def _shape_predictor(path: str) -> dlib.shape_predictor:
    # Loading the 99 MB model takes ~0.5 s: do it once per process.
    return dlib.shape_predictor(path)


@lru_cache(maxsize=1)
def _hog_detector() -> dlib.fhog_object_detector:
    return dlib.get_frontal_face_detector()


@lru_cache(maxsize=1)
def _cnn_detector() -> "dlib.cnn_face_detection_model_v1":
    return dlib.cnn_face_detection_model_v1(str(cnn_face_model_path()))


def _resized(image: np.ndarray, scale: float) -> np.ndarray:
    if scale == 1:
        return image
    interpolation = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    return cv2.resize(image, None, fx=scale, fy=scale, interpolation=interpolation)


class FaceDetector:
    """dlib's HOG face detector: the largest face in an image, or in a region of it at a scale.

    Parameters
    ----------
    threshold : float, default 0.0
        Minimum HOG-SVM score; dlib's own acceptance. A margin of 0.2 above it lost 7 % of the frames
        where full-frame dlib finds the driver on real night video (``benchmarks/real_video.py``,
        P1042791: scores of turned and dim faces hover at 0-0.4) and accepted nothing dlib at 0 does
        not find on the driver.
    downscale : float, default 1.0
        Scale at which a call on a whole image searches (0.5 is ~4x faster but misses faces
        below ``2 * HOG_WINDOW_PX``).
    upsample : int, default 0
        dlib's pyramid upsampling for whole-image calls; 1 finds faces half as large at ~3x the cost.
    """

    def __init__(self, *, threshold: float = 0.0, downscale: float = 1.0, upsample: int = 0) -> None:
        if not 0 < downscale <= 1:
            raise ValueError(f"downscale must be in (0, 1], got {downscale}")
        self.threshold = threshold
        self.downscale = downscale
        self.upsample = upsample
        self._hog = _hog_detector()  # built here, not on the first frame (~0.4 s)

    def search(
        self,
        image: np.ndarray,
        region: tuple[int, int, int, int] | None = None,
        scale: float = 1.0,
        upsample: int = 0,
    ) -> FaceBox | None:
        """The largest face in ``image[y0:y1, x0:x1]`` resized by ``scale``, in frame pixels.

        Parameters
        ----------
        image : ndarray of shape (height, width), uint8
        region : (x0, y0, x1, y1), optional
            Integer pixel bounds; the whole image by default.
        scale : float, default 1.0
            Resize factor before detection: faces narrower than ``HOG_WINDOW_PX / scale`` are missed.
        upsample : int, default 0
            dlib's pyramid upsampling.
        """
        x0, y0, x1, y1 = region or (0, 0, image.shape[1], image.shape[0])
        if x1 - x0 < 1 or y1 - y0 < 1:
            return None
        small = _resized(image[y0:y1, x0:x1], scale)
        rects, scores, _ = self._hog.run(small, upsample, self.threshold)
        if not rects:
            return None
        best = max(range(len(rects)), key=lambda i: rects[i].area())
        rect = rects[best]
        return FaceBox(
            left=x0 + rect.left() / scale,
            top=y0 + rect.top() / scale,
            right=x0 + (rect.right() + 1) / scale,
            bottom=y0 + (rect.bottom() + 1) / scale,
            score=float(scores[best]),
        )

    def __call__(self, image: np.ndarray) -> FaceBox | None:
        """The largest face in a whole grayscale image (``downscale``, ``upsample``), or ``None``."""
        return self.search(image, scale=self.downscale, upsample=self.upsample)


class StillFaceDetector:
    """Face detection for still photos: HOG, then optionally dlib's CNN (MMOD) detector where HOG
    finds nothing.

    Measured on the 44 annotated dev photos (``benchmarks/pupil_cv.py``'s source): HOG at upsample 1
    misses 3; the CNN finds one of them (confidence 0.01, pupils 9-12 % of the inter-pupil distance
    off, so no gain at e <= 0.05) at ~2 s a photo on 2 cores. So it is off by default.

    Parameters
    ----------
    hog : FaceDetector, optional
        Defaults to full resolution, upsample 1, threshold 0 (faces down to ~40 px).
    cnn_fallback : bool, default False
    cnn_threshold : float, default 0.0
        Minimum MMOD confidence of a CNN face (dlib accepts at 0).
    """

    def __init__(
        self, hog: FaceDetector | None = None, *, cnn_fallback: bool = False, cnn_threshold: float = 0.0
    ) -> None:
        self.hog = hog or FaceDetector(threshold=0.0, upsample=1)
        self.cnn_fallback = cnn_fallback
        self.cnn_threshold = cnn_threshold

    def __call__(self, image: np.ndarray) -> FaceBox | None:
        """The largest face in a grayscale photo, or ``None``."""
        face = self.hog(image)
        if face is not None or not self.cnn_fallback:
            return face
        found = [d for d in _cnn_detector()(image, 0) if d.confidence >= self.cnn_threshold]
        if not found:
            return None
        best = max(found, key=lambda d: d.rect.area())
        r = best.rect
        return FaceBox(r.left(), r.top(), r.right() + 1, r.bottom() + 1, float(best.confidence))


class CnnFaceDetector:
    """dlib's CNN (MMOD) face detector, from face-recognition-models: faces turned past the ~30-40
    degrees of yaw where HOG gives up, at 15-50 times HOG's cost.

    Measured on the shared real driver clips (``benchmarks/real_video.py --profile-every``): on a
    640 x 480 frame at half size, ~450 ms on 2 cores, against ~30 ms for full-frame HOG.

    Parameters
    ----------
    threshold : float, default 0.0
        Minimum MMOD confidence (dlib accepts at 0).
    downscale : float, default 0.5
        Scale of a whole-image search: the detector finds faces from about 80 px, so 0.5 keeps
        faces from ~160 px, a driver's at a dashboard or mirror camera.
    """

    def __init__(self, *, threshold: float = 0.0, downscale: float = 0.5) -> None:
        if not 0 < downscale <= 1:
            raise ValueError(f"downscale must be in (0, 1], got {downscale}")
        self.threshold = threshold
        self.downscale = downscale
        self._cnn = _cnn_detector()

    def search(
        self, image: np.ndarray, region: tuple[int, int, int, int] | None = None, scale: float | None = None
    ) -> FaceBox | None:
        """The largest face in ``image[y0:y1, x0:x1]`` resized by ``scale`` (default ``downscale``),
        in frame pixels, as :meth:`FaceDetector.search`."""
        scale = self.downscale if scale is None else scale
        x0, y0, x1, y1 = region or (0, 0, image.shape[1], image.shape[0])
        if x1 - x0 < 1 or y1 - y0 < 1:
            return None
        found = [
            d for d in self._cnn(_resized(image[y0:y1, x0:x1], scale), 0) if d.confidence >= self.threshold
        ]
        if not found:
            return None
        best = max(found, key=lambda d: d.rect.area())
        r = best.rect
        return FaceBox(
            left=x0 + r.left() / scale,
            top=y0 + r.top() / scale,
            right=x0 + (r.right() + 1) / scale,
            bottom=y0 + (r.bottom() + 1) / scale,
            score=float(best.confidence),
        )


class LandmarkPredictor:
    """dlib's 68-point face alignment, loaded once.

    Parameters
    ----------
    model_path : str or Path, optional
        Defaults to the model shipped by ``face-recognition-models``.
    """

    def __init__(self, model_path: str | Path | None = None) -> None:
        path = Path(model_path) if model_path is not None else landmark_model_path()
        if not path.is_file():
            raise ModelNotFoundError(f"{path}: 68-point landmark model file missing")
        self._predict = _shape_predictor(str(path))

    def __call__(self, image: np.ndarray, face: FaceBox) -> np.ndarray:
        """Fit the 68 landmarks inside a detected face.

        Parameters
        ----------
        image : ndarray of shape (height, width), uint8
            The full-resolution grayscale frame.
        face : FaceBox

        Returns
        -------
        ndarray of shape (68, 2), float64
            Landmark (x, y) in pixels.
        """
        rect = dlib.rectangle(int(face.left), int(face.top), int(face.right) - 1, int(face.bottom) - 1)
        shape = self._predict(image, rect)
        return np.array([(p.x, p.y) for p in shape.parts()], dtype=np.float64)


#: Cell of the thumbnail the tracker compares frames with while it has lost the face, pixels.
_CELL_PX = 16


def _thumbnail(image: np.ndarray) -> np.ndarray:
    """Mean grey level per ``_CELL_PX`` square cell, float32 of shape (height // 16, width // 16)."""
    h, w = image.shape[:2]
    cells = (max(1, w // _CELL_PX), max(1, h // _CELL_PX))
    return cv2.resize(image, cells, interpolation=cv2.INTER_AREA).astype(np.float32)


class FaceTracker:
    """Steps 1 and 2 on video: find the driver's face, fit its 68 landmarks, and follow it.

    The naive path runs the detector over the whole frame on every frame (~35 ms at 640 x 480). The
    tracker spends detection where the face can be, and every face it reports is one the detector
    accepted on that frame (the paper's low false-accept rate):

    1. **Following.** The detector confirms the face on the previous frame's box grown by
       ``margin``, resized so the face is ``face_px`` wide whatever its size in the frame (~0.5 ms),
       and gives the box the landmarks are fitted in, as on a fresh detection. Where that misses,
       it looks in a wider window (``search_margin``) with the face ``search_px`` wide: room for a
       fast head turn.
    2. **A miss while following.** The detector searches the whole frame, as the naive path does.
       HOG's score for one face swings by +-0.3 with the scale and the position of its cell grid
       (measured on real night video, ``benchmarks/real_video.py``), so a face the windows reject
       can pass on the naive path's pyramid: this search makes every frame the naive path finds
       one the tracker finds, at the naive cost on the first frame of each loss only.
    3. **Lost, on every frame.** The driver's head stays where the seat puts it: the detector
       searches the wide window around the last face seen at ``face_px`` and at ``search_px`` (two
       scales, for the same reason as in 2), so a head turning back toward the camera is found on
       the frame it becomes detectable (~2 ms).
    4. **The whole frame, on a budget.** On every ``full_search_every``-th frame without a face (and
       on the first frame of a video) the detector searches the whole frame (at
       ``detector.downscale``, full resolution by default); only then is there "no face".
    5. **Where the picture changed, in between.** On the other frames without a face, the frame is
       compared, cell by cell (16-px cells, mean grey level), with the frame where the face was lost
       or the last whole-frame search. Where cells changed by more than ``change_level``, a face may
       be coming in: the detector searches their bounding box, grown by half a face. A change over
       more than half the frame is the light (a bridge, glare ending), which 3 already covers.

    **The driver, never a passenger.** Each search keeps its largest face. Once the tracker has
    followed a face, a face found away from it (by 4 or 5) that is narrower than ``passenger_ratio``
    times the last face seen is someone else, a passenger behind the driver, and is not reported;
    the driver's own face, back in view, is found by 3.

    Parameters
    ----------
    detector : FaceDetector, optional
        Its threshold applies to every search (default 0, dlib's), its ``downscale`` and ``upsample``
        to the whole-frame searches.
    predictor : LandmarkPredictor, optional
    face_px : float, default 90
        Width of the followed face at the scale it is confirmed at: above the 80-px HOG window
        with room for a 10 % shrink between frames.
    margin : float, default 0.15
        Confirmation window: the previous frame's box grown by this fraction of its size on every side.
    search_px : float, default 120
        Width the face gets in the wider window (faces down to 2/3 of it are found).
    search_margin : float, default 0.5
        The wider window, as ``margin``: room for a head moving half its width between frames.
    max_upscale : float, default 2.0
        A face narrower than ``face_px`` is enlarged up to this factor in the window searches, so the
        tracker keeps a face a little below the detector's window once it has found it.
    full_search_every : int, default 10
        Whole-frame searches while there is no face: one frame in this many (3 a second at 30 fps).
        A face that appears away from the last one without changing the picture around it is found
        within this many frames.
    change_level : float, default 8.0
        Grey levels (0-255) by which a cell's mean must change to count as changed: well above the
        noise of a 16 x 16 mean, well below a face against a background.
    passenger_ratio : float, default 0.67
        A face found away from the followed one and narrower than this fraction of it is not the
        driver. A driver's face changes width by a few percent as the head moves in the seat; a
        passenger in the back row sits half as far again from the camera or more.
    profile : CnnFaceDetector, optional
        Beyond the paper: where HOG finds no face, dlib's CNN detector looks on every
        ``profile_every``-th such frame, in the wide window around the last face seen with that
        face ``profile_px`` wide (or over the whole frame at its ``downscale`` when there is none),
        for a face turned past HOG's reach. Off by default: it finds the three-quarter profile HOG
        never finds, at a cost measured in ``benchmarks/real_video.py --profile-every``.
    profile_every : int, default 10
    profile_px : float, default 100
    """

    def __init__(
        self,
        detector: FaceDetector | None = None,
        predictor: LandmarkPredictor | None = None,
        *,
        face_px: float = 90.0,
        margin: float = 0.15,
        search_px: float = 120.0,
        search_margin: float = 0.5,
        max_upscale: float = 2.0,
        full_search_every: int = 10,
        change_level: float = 8.0,
        passenger_ratio: float = 0.67,
        profile: CnnFaceDetector | None = None,
        profile_every: int = 10,
        profile_px: float = 100.0,
    ) -> None:
        if profile_every < 1:
            raise ValueError(f"profile_every must be >= 1, got {profile_every}")
        if full_search_every < 1:
            raise ValueError(f"full_search_every must be >= 1, got {full_search_every}")
        if not 0 <= passenger_ratio < 1:
            raise ValueError(f"passenger_ratio must be in [0, 1), got {passenger_ratio}")
        self.detector = detector or FaceDetector()
        self.predictor = predictor or LandmarkPredictor()
        self.face_px = face_px
        self.margin = margin
        self.search_px = search_px
        self.search_margin = search_margin
        self.max_upscale = max_upscale
        self.full_search_every = full_search_every
        self.change_level = change_level
        self.passenger_ratio = passenger_ratio
        self.profile = profile
        self.profile_every = profile_every
        self.profile_px = profile_px
        self.reset()

    def reset(self) -> None:
        """Forget the followed face (call between videos)."""
        self._last_seen: FaceBox | None = None
        self._reference: np.ndarray | None = None  # thumbnail compared with while lost
        self._misses = 0  # consecutive frames without a face

    def _window(self, image: np.ndarray, box: FaceBox, margin: float, px: float) -> FaceBox | None:
        scale = float(min(self.max_upscale, px / box.width))
        return self.detector.search(image, box.grown(margin, image.shape), scale)

    def _near_last(self, image: np.ndarray) -> FaceBox | None:
        """The wide window around the last face seen, at both window scales."""
        last = self._last_seen
        return self._window(image, last, self.search_margin, self.face_px) or self._window(
            image, last, self.search_margin, self.search_px
        )

    def _driver(self, face: FaceBox | None) -> FaceBox | None:
        """``face`` unless it is a passenger: narrower than ``passenger_ratio`` times the last face
        seen and away from it."""
        last = self._last_seen
        if face is None or last is None or face.width >= self.passenger_ratio * last.width:
            return face
        # Away from it: the centre outside the wide window around it.
        dx = abs((face.left + face.right) - (last.left + last.right)) / 2
        dy = abs((face.top + face.bottom) - (last.top + last.bottom)) / 2
        reach = 0.5 + self.search_margin
        return face if dx <= reach * last.width and dy <= reach * last.height else None

    def _changed_region(self, changed: np.ndarray, shape: tuple[int, ...]) -> tuple[int, int, int, int]:
        rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
        pad = 0.5 * (self._last_seen.width if self._last_seen is not None else 2 * HOG_WINDOW_PX)
        h, w = shape[:2]
        return (
            int(max(0, cols[0] * _CELL_PX - pad)),
            int(max(0, rows[0] * _CELL_PX - pad)),
            int(min(w, (cols[-1] + 1) * _CELL_PX + pad)),
            int(min(h, (rows[-1] + 1) * _CELL_PX + pad)),
        )

    def _detect(self, image: np.ndarray) -> FaceBox | None:
        last = self._last_seen
        if last is not None and self._misses == 0:  # following
            face = self._window(image, last, self.margin, self.face_px) or self._window(
                image, last, self.search_margin, self.search_px
            )
            if face is not None:
                return face
            self._reference = _thumbnail(image)
            return self._driver(self.detector(image))  # the naive search, once per loss
        if last is not None:
            face = self._near_last(image)
            if face is not None:
                return face
        missing = self._misses + 1
        thumb = _thumbnail(image)
        if missing % self.full_search_every == 0 or (last is None and missing == 1):
            self._reference = thumb
            return self._driver(self.detector(image))
        if self._reference is None or self._reference.shape != thumb.shape:  # just lost
            self._reference = thumb
            return None
        changed = np.abs(thumb - self._reference) > self.change_level
        if not changed.any() or changed.mean() > 0.5:
            # A still scene has nothing new until the budget comes round; a change over most of the
            # frame is the light, and a face it hid is where it was, which the window covers.
            return None
        scale = 1.0 if last is None else float(min(1.0, self.search_px / last.width))
        return self._driver(self.detector.search(image, self._changed_region(changed, image.shape), scale))

    def _profile_search(self, image: np.ndarray) -> FaceBox | None:
        """The CNN's face on every ``profile_every``-th frame without a HOG face."""
        if (self._misses + 1) % self.profile_every:
            return None
        last = self._last_seen
        if last is None:
            return self.profile.search(image)
        region = last.grown(self.search_margin, image.shape)
        return self.profile.search(image, region, float(min(1.0, self.profile_px / last.width)))

    def __call__(self, image: np.ndarray) -> tuple[FaceBox | None, np.ndarray | None]:
        """Find and align the driver's face in the next frame of a video.

        Parameters
        ----------
        image : ndarray of shape (height, width), uint8

        Returns
        -------
        face : FaceBox or None
        landmarks : ndarray of shape (68, 2) or None, pixels
        """
        face = self._detect(image)
        if face is None and self.profile is not None:
            face = self._profile_search(image)
        if face is None:
            self._misses += 1
            return None, None
        landmarks = self.predictor(image, face)
        self._last_seen = face
        self._misses = 0
        self._reference = None
        return face, landmarks
