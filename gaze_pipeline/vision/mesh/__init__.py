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

from gaze_pipeline.vision.mesh.detect import Detection, detect_faces, ssd_anchors
from gaze_pipeline.vision.mesh.fit import N_MESH, fit_iris, fit_mesh
from gaze_pipeline.vision.mesh.models import MODEL_FILES, mesh_model_path
from gaze_pipeline.vision.mesh.path import (
    LEFT_EYE_CONTOUR,
    LEFT_EYE_CORNERS,
    LEFT_EYE_SIX,
    MIN_FRAME_PX,
    RIGHT_EYE_CONTOUR,
    RIGHT_EYE_CORNERS,
    RIGHT_EYE_SIX,
    MeshPath,
)
from gaze_pipeline.vision.mesh.regions import Roi, roi_from_detection, roi_from_landmarks, roi_of_eye
from gaze_pipeline.vision.mesh.tracker import SIZE_MEMORY, MeshFace, MeshTracker, face_size

__all__ = [
    "LEFT_EYE_CONTOUR",
    "LEFT_EYE_CORNERS",
    "LEFT_EYE_SIX",
    "MIN_FRAME_PX",
    "MODEL_FILES",
    "N_MESH",
    "RIGHT_EYE_CONTOUR",
    "RIGHT_EYE_CORNERS",
    "RIGHT_EYE_SIX",
    "SIZE_MEMORY",
    "Detection",
    "MeshFace",
    "MeshPath",
    "MeshTracker",
    "Roi",
    "detect_faces",
    "face_size",
    "fit_iris",
    "fit_mesh",
    "mesh_model_path",
    "roi_from_detection",
    "roi_from_landmarks",
    "roi_of_eye",
    "ssd_anchors",
]
