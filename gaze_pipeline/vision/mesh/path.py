"""Steps 1-3 with the face mesh on one frame: the tracker, the 68 iBUG points, the visible irises."""

import cv2
import numpy as np

from gaze_pipeline.vision.extract import FrameResult
from gaze_pipeline.vision.eye_visibility import (
    MIN_LID_GAP,
    MIN_PERIOCULAR,
    eye_visibility,
    skin_level,
)
from gaze_pipeline.vision.mesh.fit import fit_iris
from gaze_pipeline.vision.mesh.tracker import MeshTracker
from gaze_pipeline.vision.mesh_markup import IBUG68_FROM_MESH
from gaze_pipeline.vision.pupil import Pupil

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
