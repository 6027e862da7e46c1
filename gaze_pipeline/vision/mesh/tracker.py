"""Steps 1 and 2 on video with the face mesh: the driver's face found, then followed."""

from collections import deque
from dataclasses import dataclass

import numpy as np

from gaze_pipeline.vision.face import FaceBox
from gaze_pipeline.vision.mesh.detect import detect_faces
from gaze_pipeline.vision.mesh.fit import fit_mesh
from gaze_pipeline.vision.mesh.models import MODEL_FILES, _model
from gaze_pipeline.vision.mesh.regions import Roi, roi_from_detection, roi_from_landmarks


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
            faces = [f for f in self._detected(rgb, region) if self._is_driver(f)]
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
        size = float(np.median(self._sizes))
        wider = [f for f in self._detected(rgb) if self.passenger_ratio * face_size(f) > size]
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

    def _detected(self, rgb: np.ndarray, region: Roi | None = None) -> list[MeshFace]:
        """The faces the detector finds in ``region`` (the whole frame by default) that the landmark
        model confirms."""
        faces = [self._fit(rgb, roi_from_detection(d.box, d.keypoints)) for d in
                 detect_faces(rgb, self.min_detection_score, region=region)]  # fmt: skip
        return [f for f in faces if f is not None]

    def _fit(self, rgb: np.ndarray, roi: Roi) -> MeshFace | None:
        mesh, presence = fit_mesh(rgb, roi)
        if presence < self.presence_threshold:
            return None
        lo, hi = mesh.min(axis=0), mesh.max(axis=0)
        return MeshFace(FaceBox(lo[0], lo[1], hi[0], hi[1], presence), mesh, presence)
