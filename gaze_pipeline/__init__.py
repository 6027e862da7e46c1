"""gaze-pipeline: driver gaze classification from monocular video, after Fridman et al.,
"Owl and Lizard: Patterns of Head Pose and Eye Pose in Driver Gaze Classification".

The modules follow the paper's pipeline: :mod:`video` (frames), :mod:`face` (1. face detection,
2. face alignment), :mod:`pupil` (3. pupil detection and pruning), :mod:`features` (4. feature
extraction and normalisation), :mod:`extract` (steps 1-4 over a video). This package never
imports Dagster; the asset definitions live in the top-level ``assets`` package.
"""

import os

# FFmpeg's own messages ("moov atom not found", "error while decoding MB ...") name no file; the
# VideoError raised for the same fault names the file and the frame. Keep FFmpeg quiet unless the
# user asks for its log by setting the variable.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

__version__ = "0.1.0"
