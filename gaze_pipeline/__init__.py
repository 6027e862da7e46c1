"""gaze-pipeline: driver gaze classification from monocular video, after Fridman et al.,
"Owl and Lizard: Patterns of Head Pose and Eye Pose in Driver Gaze Classification".

The subpackages and modules follow the paper's pipeline: :mod:`.vision` (frames, 1. face detection,
2. face alignment, 3. pupil detection and pruning, steps 1-4 over a video), :mod:`.features`
(4. feature extraction and normalisation), :mod:`.learning` (5. classification, 6. decision
pruning, leave-one-driver-out), :mod:`.evaluation` (owlness and the paper's groups); beside them
:mod:`.annotations` (glance labels, the six regions) and :mod:`.glances` (glances and their
metrics), :mod:`.warehouse`
(storage), :mod:`.report`, :mod:`.synth` (sample drives), :mod:`.errors` and
:mod:`.markup` (the 68-point markup). This package never imports Dagster; the asset definitions
live in the top-level ``assets`` package.
"""

import os

# FFmpeg's own messages ("moov atom not found", "error while decoding MB ...") name no file; the
# VideoError raised for the same fault names the file and the frame. Keep FFmpeg quiet unless the
# user asks for its log by setting the variable.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

__version__ = "0.1.0"
