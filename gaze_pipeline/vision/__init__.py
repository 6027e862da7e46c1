"""Steps 0-3 of the pipeline on images and video: frames (:mod:`.video`), 1. face detection and
2. face alignment (:mod:`.face`; on video :mod:`.tracker`), 3. pupil detection and pruning
(:mod:`.pupil`), steps 1-4 over a whole video (:mod:`.extract`), the geometric head pose the paper
also tried (:mod:`.head_pose`) and pictures of it all (:mod:`.draw`). Beside the paper's dlib front
end, steps 1-3 on MediaPipe's face mesh (:mod:`.mesh`, :mod:`.mesh_markup`, :mod:`.eye_visibility`).

It reads no renderer and no classifier.
"""

from gaze_pipeline.vision.draw import contact_sheet, draw_landmarks, draw_pupil_figure
from gaze_pipeline.vision.extract import (
    DEFAULT_FRONT_END,
    FRONT_ENDS,
    FrameResult,
    VisionPath,
    VisionTables,
    build_features,
    build_tables,
    extract_video,
    read_tables,
    vision_path,
    vision_settings,
    write_tables,
)
from gaze_pipeline.vision.face import (
    HOG_WINDOW_PX,
    CnnFaceDetector,
    FaceBox,
    FaceDetector,
    LandmarkPredictor,
    StillFaceDetector,
    landmark_model_path,
)
from gaze_pipeline.vision.head_pose import head_pose, head_pose_table
from gaze_pipeline.vision.mesh import MeshPath, MeshTracker
from gaze_pipeline.vision.pupil import DEFAULT_METHOD, METHODS, REASONS, Pupil, detect_pupil
from gaze_pipeline.vision.tracker import FaceTracker
from gaze_pipeline.vision.video import Frame, VideoInfo, probe_video, read_frames, read_image

__all__ = [
    "DEFAULT_FRONT_END",
    "DEFAULT_METHOD",
    "FRONT_ENDS",
    "HOG_WINDOW_PX",
    "METHODS",
    "REASONS",
    "CnnFaceDetector",
    "FaceBox",
    "FaceDetector",
    "FaceTracker",
    "Frame",
    "FrameResult",
    "LandmarkPredictor",
    "MeshPath",
    "MeshTracker",
    "Pupil",
    "StillFaceDetector",
    "VideoInfo",
    "VisionPath",
    "VisionTables",
    "build_features",
    "build_tables",
    "contact_sheet",
    "detect_pupil",
    "draw_landmarks",
    "draw_pupil_figure",
    "extract_video",
    "head_pose",
    "head_pose_table",
    "landmark_model_path",
    "probe_video",
    "read_frames",
    "read_image",
    "read_tables",
    "vision_path",
    "vision_settings",
    "write_tables",
]
