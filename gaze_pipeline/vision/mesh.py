"""Steps 1-3 beside the paper's: MediaPipe's face mesh, tracked from frame to frame (``vision="mesh"``).

The paper finds the face with dlib's HOG detector, which gives up past 30-40 degrees of yaw: the
mirror, window and shoulder glances. This front end runs the three models of MediaPipe's legacy
Face Mesh (Apache-2.0, taken from the official ``mediapipe==0.10.21`` wheel, see
``mesh_models/NOTICE``) through Google's LiteRT runtime, wired as MediaPipe's own graphs wire them
(``face_landmark_front_cpu.pbtxt`` and the subgraphs it names):

1. **Face detection.** BlazeFace short range (128 x 128 input, 896 SSD anchors, 6 keypoints) on the
   whole frame, letterboxed; boxes decoded against the anchors and merged by weighted non-maximum
   suppression (:func:`detect_faces`). It runs only when tracking is lost.
2. **Face alignment.** The 468-point landmark model on a 192 x 192 crop of the face's region of
   interest: a square 1.5 times the face's extent, rotated so the eye line is level
   (:func:`roi_from_landmarks`); it also gives a face-presence score. On video the previous frame's
   points give the next frame's crop, so a head turning away stays followed as long as the model
   says a face is there; below ``presence_threshold`` the face is lost and the detector looks again.
3. **Pupils.** The iris landmark model on a 64 x 64 crop of each eye, 2.3 times its corner-to-corner
   width, rotated to the eye line (the model knows a left eye; the other eye's crop is mirrored).
   Its iris centre is the pupil. An iris model always answers, so an eye is first tested for being
   visible (:mod:`gaze_pipeline.vision.eye_visibility`): lids closed by the paper's rule (height
   below 10 % of width, from the mesh's lid points), an iris that its own lids do not hold where an
   eye's do (a lens, a turned eye), or lids' skin as dark as a sunglass lens. An eye that is not
   visible has no pupil, so the frame keeps its head features and the paper's pruning drops its eye
   features.

The 68 points of the paper's features are taken from the mesh by
:data:`gaze_pipeline.vision.mesh_markup.IBUG68_FROM_MESH`.

Frames may be grayscale (the project's frames are) or RGB; a grayscale frame is fed to the models as
three equal channels.
"""

import hashlib
import os
import sys
import tempfile
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from gaze_pipeline.errors import ModelNotFoundError
from gaze_pipeline.vision.extract import FrameResult
from gaze_pipeline.vision.eye_visibility import (
    MIN_LID_GAP,
    MIN_PERIOCULAR,
    Iris,
    eye_visibility,
    skin_level,
)
from gaze_pipeline.vision.face import FaceBox
from gaze_pipeline.vision.mesh_markup import IBUG68_FROM_MESH
from gaze_pipeline.vision.pupil import Pupil

MODEL_DIR = Path(__file__).with_name("mesh_models")
#: The three model files and their roles.
MODEL_FILES = {
    "detector": "face_detection_short_range.tflite",
    "landmarks": "face_landmark.tflite",
    "iris": "iris_landmark.tflite",
}
_RESTORE = (
    "restore it: in a clone, git checkout -- gaze_pipeline/vision/mesh_models/ "
    "(or python tools/extract_mesh_models.py); else reinstall gaze-pipeline"
)

#: Mesh vertices of each eye's corners (outer, inner for the person's right eye at image left;
#: inner, outer for the left eye): MediaPipe's iris graph crops each eye from these.
RIGHT_EYE_CORNERS = (33, 133)
LEFT_EYE_CORNERS = (362, 263)
#: Each eye's 16 lid-contour vertices of the canonical mesh (MediaPipe's FACEMESH_LEFT_EYE /
#: FACEMESH_RIGHT_EYE connections), in order around the eye.
RIGHT_EYE_CONTOUR = (33, 7, 163, 144, 145, 153, 154, 155, 133, 173, 157, 158, 159, 160, 161, 246)
LEFT_EYE_CONTOUR = (263, 249, 390, 373, 374, 380, 381, 382, 362, 398, 384, 385, 386, 387, 388, 466)
#: The six lid points per eye in the iBUG order the paper's openness rule reads (corner, two upper,
#: corner, two lower, left to right in the image): the 68-point map's eye points.
RIGHT_EYE_SIX = tuple(int(i) for i in IBUG68_FROM_MESH[36:42])
LEFT_EYE_SIX = tuple(int(i) for i in IBUG68_FROM_MESH[42:48])

N_MESH = 468


def mesh_model_path(role: str) -> Path:
    """Path of one of the committed face-mesh models, checked against ``mesh_models/SHA256SUMS``.

    Parameters
    ----------
    role : {"detector", "landmarks", "iris"}

    Raises
    ------
    ModelNotFoundError
        If the file is missing or its sha256 is not the one recorded; the message names the file and
        says how to restore it.
    """
    path = MODEL_DIR / MODEL_FILES[role]
    expected = _recorded_sums().get(path.name)
    if not path.is_file():
        raise ModelNotFoundError(f"{path}: face-mesh {role} model missing; {_RESTORE}")
    if expected is None or _sha256(path) != expected:
        raise ModelNotFoundError(f"{path}: face-mesh {role} model corrupt (sha256 differs); {_RESTORE}")
    return path


@lru_cache(maxsize=1)
def _recorded_sums() -> dict[str, str]:
    sums = MODEL_DIR / "SHA256SUMS"
    if not sums.is_file():
        raise ModelNotFoundError(f"{sums}: face-mesh model checksums missing; {_RESTORE}")
    return {name: digest for digest, name in (line.split() for line in sums.read_text().splitlines() if line)}


@lru_cache(maxsize=8)
def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class _Model:
    """One LiteRT interpreter, loaded once per process and role (about 10 ms each)."""

    def __init__(self, role: str) -> None:
        from ai_edge_litert.interpreter import Interpreter  # imported here: only this front end needs it

        path = mesh_model_path(role)
        try:
            with _stderr_to(tempfile.TemporaryFile()):
                # LiteRT's C++ prints "INFO: Created TensorFlow Lite XNNPACK delegate" on every load.
                self._it = Interpreter(model_path=str(path), num_threads=1)
                self._it.allocate_tensors()
        except (RuntimeError, ValueError) as err:
            raise ModelNotFoundError(
                f"{path}: face-mesh {role} model does not load ({err}); {_RESTORE}"
            ) from err
        self._input = self._it.get_input_details()[0]["index"]
        self._outputs = [d["index"] for d in self._it.get_output_details()]
        self.size = int(self._it.get_input_details()[0]["shape"][1])

    def __call__(self, tensor: np.ndarray) -> list[np.ndarray]:
        self._it.set_tensor(self._input, tensor[None])
        self._it.invoke()
        return [self._it.get_tensor(i)[0] for i in self._outputs]


@contextmanager
def _stderr_to(sink) -> None:
    """File descriptor 2 (where C++ libraries log) into ``sink`` for the block."""
    sys.stderr.flush()
    saved = os.dup(2)
    os.dup2(sink.fileno(), 2)
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        sink.close()


@lru_cache(maxsize=3)
def _model(role: str) -> _Model:
    return _Model(role)


# -- regions of interest ------------------------------------------------------------------------------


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


def _tensor(crop: np.ndarray, scale: float, offset: float = 0.0) -> np.ndarray:
    """A crop as the models take it: float32, ``crop / scale + offset``, three channels (a
    grayscale crop repeated, as an RGB frame of a gray scene)."""
    tensor = crop.astype(np.float32) * np.float32(1 / scale) + np.float32(offset)
    return np.repeat(tensor[:, :, None], 3, axis=2) if tensor.ndim == 2 else tensor


# -- step 1: face detection ---------------------------------------------------------------------------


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


# -- step 2: the 468 points ---------------------------------------------------------------------------


def fit_mesh(image: np.ndarray, roi: Roi) -> tuple[np.ndarray, float]:
    """Step 2: the 468-point face landmark model on the crop ``roi``.

    Parameters
    ----------
    image : ndarray of shape (height, width, 3) or (height, width), uint8
        RGB, or grayscale (fed to the model as three equal channels).
    roi : Roi

    Returns
    -------
    mesh : ndarray of shape (468, 2), frame pixels
    presence : float
        The model's face-presence score, a sigmoid in [0, 1].
    """
    model = _model("landmarks")
    points, flag = model(_tensor(roi.crop(image, model.size), 255.0))
    presence = float(1.0 / (1.0 + np.exp(-np.clip(flag.ravel()[0], -100, 100))))
    return roi.to_frame(points.reshape(N_MESH, 3)[:, :2], model.size), presence


# -- step 3: the eyes ---------------------------------------------------------------------------------


def fit_iris(image: np.ndarray, corner_a: np.ndarray, corner_b: np.ndarray, mirrored: bool) -> Iris:
    """The iris landmark model on one eye, cropped from its corners.

    Parameters
    ----------
    image : ndarray of shape (height, width, 3) or (height, width), uint8
        RGB, or grayscale (fed to the model as three equal channels).
    corner_a, corner_b : ndarray of shape (2,)
        The eye's corners, left then right in the image.
    mirrored : bool
        Mirror the crop (the person's left eye: the model knows the other one).
    """
    model = _model("iris")
    roi = roi_of_eye(corner_a, corner_b)
    contour, iris = model(_tensor(roi.crop(image, model.size, flip=mirrored), 255.0))
    points = roi.to_frame(
        np.vstack([iris.reshape(5, 3), contour.reshape(71, 3)])[:, :2], model.size, mirrored
    )
    iris, contour = points[:5], points[5:]
    radius = float(np.linalg.norm(iris[1:] - iris[0], axis=1).mean())
    return Iris(iris[0], radius, contour)


# -- the tracker --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MeshFace:
    """The mesh on one frame.

    Attributes
    ----------
    box : FaceBox
        The 468 points' extent; its score is the face-presence score.
    mesh : ndarray of shape (468, 2), frame pixels
    presence : float
    """

    box: FaceBox
    mesh: np.ndarray
    presence: float


def _squares_across(shape: tuple[int, ...]) -> list[Roi]:
    """Overlapping squares of a wide frame's height that cover its width (none for a frame about as
    wide as high). Letterboxed whole into the detector's 128 px, a 16:9 frame shrinks a face 1.8 times
    more than its height's square does: a driver far from a wide camera falls under the detector's
    reach (the night clip's first frames scored 0.34-0.48 whole, against its 0.5)."""
    h, w = shape[:2]
    if w < 1.25 * h:
        return []
    n = int(np.ceil(w / h)) + 1
    return [Roi(x, h / 2 - 0.5, float(h)) for x in np.linspace(h / 2 - 0.5, w - h / 2 - 0.5, n)]


#: Frames over which the driver's face size is remembered (its median), 1 s at 30 fps.
SIZE_MEMORY = 30


def face_size(face: MeshFace) -> float:
    """The longer side of the mesh's box, pixels: a head turning away narrows the box and a head
    bowing shortens it, seldom both; a face farther from the camera (a passenger) is smaller in both."""
    return float(max(face.box.width, face.box.height))


class MeshTracker:
    """Steps 1 and 2 on video with the face mesh: find the driver's face and follow it.

    As MediaPipe's Face Mesh in tracking mode: while the landmark model says a face is present
    (``presence_threshold``), the points of one frame give the crop of the next, and the detector
    does not run. When the face is lost, the detector looks on the same frame, over the whole frame,
    around the last face seen, and over squares of a wide frame's height (the short-range detector
    letterboxes the frame to 128 px, where a driver far from a wide camera is small).

    **The driver, never a passenger**, by the HOG tracker's rule
    (:class:`~gaze_pipeline.vision.tracker.FaceTracker`), with sizes measured on the meshes
    (:func:`face_size`): the largest face is taken; once a face has been seen, a face smaller than
    ``passenger_ratio`` times the driver's (the median over the last :data:`SIZE_MEMORY` frames
    with a face) is someone else and is not taken up, until ``passenger_memory`` frames without a
    face have passed. The same holds while following: the crop follows the driver's face out of the
    frame and can slide onto a passenger behind it, whose smaller mesh ends the track. And while
    following, every ``recheck_every``-th frame the detector looks for a face larger than the
    followed one by ``1 / passenger_ratio``: the driver, where the tracker took up a passenger at
    the start.

    Parameters
    ----------
    presence_threshold : float, default 0.5
        MediaPipe's ``min_tracking_confidence``.
    min_detection_score : float, default 0.5
        MediaPipe's ``min_detection_confidence``.
    passenger_ratio : float, default 0.67
    passenger_memory : int, default 300
    recheck_every : int, default 90
    """

    def __init__(
        self,
        *,
        presence_threshold: float = 0.5,
        min_detection_score: float = 0.5,
        passenger_ratio: float = 0.67,
        passenger_memory: int = 300,
        recheck_every: int = 90,
    ) -> None:
        if not 0 < presence_threshold < 1 or not 0 < min_detection_score < 1:
            raise ValueError("presence_threshold and min_detection_score must be in (0, 1)")
        if not 0 <= passenger_ratio < 1:
            raise ValueError(f"passenger_ratio must be in [0, 1), got {passenger_ratio}")
        if recheck_every < 1 or passenger_memory < 1:
            raise ValueError("recheck_every and passenger_memory must be >= 1")
        for role in MODEL_FILES:  # load (and check) every model now, not on the first frame
            _model(role)
        self.presence_threshold = presence_threshold
        self.min_detection_score = min_detection_score
        self.passenger_ratio = passenger_ratio
        self.passenger_memory = passenger_memory
        self.recheck_every = recheck_every
        self.reset()

    def reset(self) -> None:
        """Forget the followed face (call between videos)."""
        self._roi: Roi | None = None  # the next frame's crop while following
        self._sizes: deque[float] = deque(maxlen=SIZE_MEMORY)  # the last faces' sizes, pixels
        self._last_roi: Roi | None = None
        self._misses = 0
        self._followed = 0

    def _is_driver(self, face: MeshFace) -> bool:
        """Not a passenger: no smaller than ``passenger_ratio`` times the driver's face seen last
        (the median :func:`face_size` of its last :data:`SIZE_MEMORY` frames), within
        ``passenger_memory`` frames of it."""
        if not self._sizes or self._misses >= self.passenger_memory:
            return True
        return face_size(face) >= self.passenger_ratio * float(np.median(self._sizes))

    def _take_up(self, rgb: np.ndarray) -> MeshFace | None:
        """The widest face that the detector finds and the landmark model confirms and that may be
        the driver: over the whole frame, then around the last face seen, then (a wide frame) over
        squares of its height across it."""
        regions = [None]
        if self._last_roi is not None:
            last = self._last_roi
            regions.append(Roi(last.cx, last.cy, 2.0 * last.side))
        regions += _squares_across(rgb.shape)
        for region in regions:
            faces = [self._fit(rgb, roi_from_detection(d.box, d.keypoints)) for d in
                     detect_faces(rgb, self.min_detection_score, region=region)]  # fmt: skip
            faces = [f for f in faces if f is not None and self._is_driver(f)]
            if faces:
                return max(faces, key=face_size)
        return None

    def _recheck(self, rgb: np.ndarray) -> MeshFace | None:
        """On every ``recheck_every``-th followed frame, a face wider than the followed one by
        ``1 / passenger_ratio``: the driver, where the tracker took up a passenger."""
        self._followed += 1
        if self._followed < self.recheck_every:
            return None
        self._followed = 0
        faces = [self._fit(rgb, roi_from_detection(d.box, d.keypoints)) for d in
                 detect_faces(rgb, self.min_detection_score)]  # fmt: skip
        size = float(np.median(self._sizes))
        wider = [f for f in faces if f is not None and self.passenger_ratio * face_size(f) > size]
        return max(wider, key=face_size) if wider else None

    def __call__(self, rgb: np.ndarray) -> MeshFace | None:
        """The driver's mesh on the next frame of a video, or None.

        Parameters
        ----------
        rgb : ndarray of shape (height, width, 3) or (height, width), uint8
            RGB, or grayscale.
        """
        face = None
        if self._roi is not None:
            face = self._recheck(rgb) or self._fit(rgb, self._roi)
            if face is not None and not self._is_driver(face):
                face = None  # the crop slid onto a smaller face as the driver's left it: lost
        if face is None:
            face = self._take_up(rgb)
        if face is None:
            self._roi = None
            self._misses += 1
            return None
        self._roi = roi_from_landmarks(face.mesh)
        self._last_roi = self._roi
        self._sizes.append(face_size(face))
        self._misses = 0
        return face

    def _fit(self, rgb: np.ndarray, roi: Roi) -> MeshFace | None:
        mesh, presence = fit_mesh(rgb, roi)
        if presence < self.presence_threshold:
            return None
        lo, hi = mesh.min(axis=0), mesh.max(axis=0)
        return MeshFace(FaceBox(lo[0], lo[1], hi[0], hi[1], presence), mesh, presence)


class MeshPath:
    """Steps 1-3 with the face mesh on one image at a time: a :class:`MeshTracker`, the 68 iBUG
    points of the mesh, and each eye's iris centre where the eye can be seen.

    A drop-in for :class:`~gaze_pipeline.vision.extract.VisionPath`: the same ``reset()`` and call,
    the same :class:`~gaze_pipeline.vision.extract.FrameResult`, so :func:`extract_video` and every
    table after it are unchanged.

    Parameters
    ----------
    tracker : MeshTracker, optional
    follow : bool, default True
        Treat the images as a video; ``False`` detects afresh on every image (stills).
    closed_ratio, min_lid_gap, min_periocular : float
        :func:`~gaze_pipeline.vision.eye_visibility.eye_visibility`'s.
    """

    #: The pupil method this front end reports (recorded with the tables and the model).
    method = "iris"

    def __init__(
        self,
        tracker: MeshTracker | None = None,
        *,
        follow: bool = True,
        closed_ratio: float = 0.10,
        min_lid_gap: float = MIN_LID_GAP,
        min_periocular: float = MIN_PERIOCULAR,
    ) -> None:
        self.tracker = tracker or MeshTracker()
        self.follow = follow
        self.visibility = {
            "closed_ratio": closed_ratio, "min_lid_gap": min_lid_gap, "min_periocular": min_periocular,
        }  # fmt: skip

    def reset(self) -> None:
        """Forget the followed face (call between videos)."""
        self.tracker.reset()

    def _pupil(self, gray, rgb, mesh, corners, six, mirrored, skin) -> Pupil:
        iris = fit_iris(rgb, mesh[corners[0]], mesh[corners[1]], mirrored)
        seen = eye_visibility(gray, mesh[list(six)], iris, skin=skin, **self.visibility)
        if seen.reason is not None:
            return Pupil.missing(seen.reason, seen.openness)
        area = float(np.pi * iris.radius**2)
        return Pupil(float(iris.centre[0]), float(iris.centre[1]), True, None, seen.openness, area)

    def __call__(self, image: np.ndarray):
        """Steps 1-3 on one frame.

        Parameters
        ----------
        image : ndarray of shape (height, width) or (height, width, 3), uint8
            Grayscale, or RGB.

        Returns
        -------
        FrameResult
        """
        gray, rgb = _gray_and_rgb(image)
        if not self.follow:
            self.tracker.reset()
        face = self.tracker(rgb)
        if face is None:
            missing = Pupil.missing("no_face")
            return FrameResult(None, None, missing, missing)
        mesh = face.mesh
        skin = skin_level(gray, mesh)
        right = self._pupil(gray, rgb, mesh, RIGHT_EYE_CORNERS, RIGHT_EYE_SIX, False, skin)
        left = self._pupil(gray, rgb, mesh, LEFT_EYE_CORNERS, LEFT_EYE_SIX, True, skin)
        return FrameResult(face.box, mesh[IBUG68_FROM_MESH], right, left)


#: Frames smaller than this on a side are refused: the detector's 128-px letterbox and the 192-px
#: landmark crop would be mostly padding, and no face the models can read fits in them.
MIN_FRAME_PX = 32


def _gray_and_rgb(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if image.ndim in (2, 3) and min(image.shape[:2]) < MIN_FRAME_PX:
        h, w = image.shape[:2]
        raise ValueError(
            f"a {w} x {h} px frame is too small for the face mesh (at least {MIN_FRAME_PX} px a side); "
            "give the video at its recorded size"
        )
    if image.ndim == 2:
        return image, image  # the models' crops repeat a grayscale crop's channel (_tensor)
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), image
    raise ValueError(f"a frame must be (height, width) or (height, width, 3), got shape {image.shape}")
