"""Steps 1 and 2 of the pipeline: face detection and face alignment.

Face detection is dlib's HOG + linear SVM frontal detector (paper, "Face Detection"), tuned for a
low false-accept rate: one face per frame (the largest) and a score threshold. dlib's detector
slides an 80 x 80 window over an image pyramid, so it finds faces from about 80 px up; the cost
grows with the pixels searched.

Face alignment is dlib's cascade-of-regressors 68-point predictor (Kazemi & Sullivan), run on the
full-resolution frame. Landmark indices follow the iBUG 300-W markup (0-based):
jaw 0-16, brows 17-26, nose 27-35, person's right eye 36-41, left eye 42-47, mouth 48-67.

On video, :class:`FaceTracker` spends detection where it is needed (see its docstring): it follows
the face by its landmarks and confirms it with the detector on a small window scaled from the face
it follows, and searches the whole frame, coarse to fine, only when the face is lost.
"""

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import dlib
import numpy as np

N_LANDMARKS = 68
RIGHT_EYE = slice(36, 42)
LEFT_EYE = slice(42, 48)
NOSE_TIP = 30

#: Side of dlib's HOG detection window, pixels: smaller faces are not found.
HOG_WINDOW_PX = 80


class ModelNotFoundError(FileNotFoundError):
    """A model file from face-recognition-models is missing."""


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
    threshold : float, default 0.2
        Minimum HOG-SVM score. dlib accepts at 0; a margin above it lowers the false-accept rate,
        which the paper prefers to a low false-reject rate.
    downscale : float, default 1.0
        Scale at which a call on a whole image searches (0.5 is ~4x faster but misses faces
        below ``2 * HOG_WINDOW_PX``).
    upsample : int, default 0
        dlib's pyramid upsampling for whole-image calls; 1 finds faces half as large at ~3x the cost.
    """

    def __init__(self, *, threshold: float = 0.2, downscale: float = 1.0, upsample: int = 0) -> None:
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
    """Steps 1 and 2 on video: find the face, fit its 68 landmarks, and follow it.

    The naive path runs the detector over the whole frame on every frame (~35 ms at 800 x 600).
    The tracker spends detection where the face can be:

    1. **Following.** The detector confirms the face on the previous frame's box grown by
       ``margin``, resized so the face is ``face_px`` wide whatever its size in the frame (~0.5 ms),
       and gives the box the landmarks are fitted in, as on a fresh detection. Every frame is
       confirmed: fitting the frames between confirmations in a box carried by the landmarks alone
       (OpenFace's way) saved under 0.6 ms a frame on a rendered drive and kept faces through
       frames the detector rejects (glare), against the paper's preference for a low false-accept
       rate.
    2. **A miss.** The detector looks again in a wider window around the face (``search_margin``)
       at a scale where faces down to two thirds of its width are still above the detector's
       window.
    3. **The whole frame, on a budget.** On every ``full_search_every``-th frame without a face (and
       on the first frame of a video), the detector searches the whole frame as the naive path does
       (at ``detector.downscale``, full resolution by default); only then is there "no face". The
       searches go coarse to fine: the followed face at ``face_px``, then ``search_px``, then the
       whole frame at full resolution.
    4. **Where the picture changed, in between.** On the other frames without a face, the frame is
       compared, cell by cell (16-px cells, mean grey level), with the frame where the face was lost
       or the last whole-frame search. Where cells changed by more than ``change_level``, a face may
       be coming in: the detector searches their bounding box, grown by half a face. A change over
       more than half the frame is the light (a bridge, glare ending): a face it hid is where it
       was, so the detector searches the wider window around the last face seen. A still scene
       costs nothing until the budget comes round.

    A face missing for a frame or two costs two window searches and a thumbnail; a long stretch
    without a face about ``1 / full_search_every`` of the naive path, plus the changed regions.

    Parameters
    ----------
    detector : FaceDetector, optional
        Its threshold applies to every search (default 0.2), its ``downscale`` and ``upsample`` to
        the whole-frame search.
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
        A face that appears away from the last one without changing the picture around it (the
        light coming back) is found within this many frames. Measured against 3 with 1 s at 10: as
        many faces found on a rendered drive and a face leaving the frame twice, with 4 whole-frame
        searches instead of 15 and 13 instead of 27.
    change_level : float, default 8.0
        Grey levels (0-255) by which a cell's mean must change to count as changed: well above the
        noise of a 16 x 16 mean, well below a face against a background.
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
    ) -> None:
        if full_search_every < 1:
            raise ValueError(f"full_search_every must be >= 1, got {full_search_every}")
        self.detector = detector or FaceDetector()
        self.predictor = predictor or LandmarkPredictor()
        self.face_px = face_px
        self.margin = margin
        self.search_px = search_px
        self.search_margin = search_margin
        self.max_upscale = max_upscale
        self.full_search_every = full_search_every
        self.change_level = change_level
        self.reset()

    def reset(self) -> None:
        """Forget the followed face (call between videos)."""
        self._last_seen: FaceBox | None = None
        self._reference: np.ndarray | None = None  # thumbnail compared with while lost
        self._misses = 0  # consecutive frames without a face

    def _window(self, image: np.ndarray, box: FaceBox, margin: float, px: float) -> FaceBox | None:
        scale = float(min(self.max_upscale, px / box.width))
        return self.detector.search(image, box.grown(margin, image.shape), scale)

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
        missing = self._misses + 1
        thumb = _thumbnail(image)
        if missing % self.full_search_every == 0 or (last is None and missing == 1):
            self._reference = thumb
            return self.detector(image)
        if self._reference is None or self._reference.shape != thumb.shape:  # just lost
            self._reference = thumb
            return None
        changed = np.abs(thumb - self._reference) > self.change_level
        if not changed.any():
            return None  # a still scene: nothing new until the budget comes round
        if changed.mean() > 0.5:
            # The light changed (a bridge, glare): a face it hid is where it was.
            return None if last is None else self._window(image, last, self.search_margin, self.search_px)
        scale = 1.0 if last is None else float(min(1.0, self.search_px / last.width))
        return self.detector.search(image, self._changed_region(changed, image.shape), scale)

    def __call__(self, image: np.ndarray) -> tuple[FaceBox | None, np.ndarray | None]:
        """Find and align the face in the next frame of a video.

        Parameters
        ----------
        image : ndarray of shape (height, width), uint8

        Returns
        -------
        face : FaceBox or None
        landmarks : ndarray of shape (68, 2) or None, pixels
        """
        face = self._detect(image)
        if face is None:
            self._misses += 1
            return None, None
        landmarks = self.predictor(image, face)
        self._last_seen = face
        self._misses = 0
        self._reference = None
        return face, landmarks
