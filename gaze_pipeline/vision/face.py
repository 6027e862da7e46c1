"""Steps 1 and 2 of the pipeline: face detection and face alignment.

Face detection is dlib's HOG + linear SVM frontal detector (paper, "Face Detection"), tuned for a
low false-accept rate: one face per frame (the largest) and a score threshold. dlib's detector
slides an 80 x 80 window over an image pyramid, so it finds faces from about 80 px up; the cost
grows with the pixels searched.

Face alignment is dlib's cascade-of-regressors 68-point predictor (Kazemi & Sullivan), run on the
full-resolution frame. Landmark indices follow the iBUG 300-W markup (0-based):
jaw 0-16, brows 17-26, nose 27-35, person's right eye 36-41, left eye 42-47, mouth 48-67.

On video, :class:`~gaze_pipeline.vision.tracker.FaceTracker` spends detection where it is needed
(see its docstring): it confirms the face it follows with the detector on a small window scaled
from it, falls back to the naive whole-frame search on the frame it loses it, and while it is lost
watches where the driver's head was, with whole-frame searches on a budget.
"""

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import dlib
import numpy as np

from gaze_pipeline.errors import ModelNotFoundError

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
        return CnnFaceDetector(threshold=self.cnn_threshold, downscale=1.0).search(image)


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
