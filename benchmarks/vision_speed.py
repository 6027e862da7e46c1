"""Per-frame cost of each vision step on an 800x600 frame, and frames/s of the whole vision path
on a video next to the naive path (full-frame HOG on every frame), in the same run.

    python benchmarks/vision_speed.py [--video PATH] [--frames N]

Without ``--video`` it renders a 300-frame clip of the scikit-image astronaut, enlarged to a
driver camera's ~220-px face, drifting slowly across the frame.
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import skimage.data

from gaze_pipeline.extract import VisionPath, extract_video
from gaze_pipeline.face import LEFT_EYE, RIGHT_EYE, FaceDetector, LandmarkPredictor
from gaze_pipeline.features import extract_features
from gaze_pipeline.pupil import detect_pupil


def astronaut_clip(path: Path, n: int) -> Path:
    gray = cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2GRAY)
    head = cv2.resize(gray[0:280, 80:380], None, fx=2.0, fy=2.0, interpolation=cv2.INTER_CUBIC)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30, (800, 600), isColor=False)
    for i in range(n):
        canvas = np.full((600, 800), 90, np.uint8)
        x = int(100 + 60 * np.sin(i / 40))
        canvas[20 : 20 + head.shape[0], x : x + head.shape[1]] = head
        writer.write(canvas)
    writer.release()
    return path


def per_call_ms(fn, repeat: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(repeat):
        fn()
    return 1000 * (time.perf_counter() - start) / repeat


def step_costs(frame: np.ndarray, repeat: int = 50) -> dict[str, float]:
    full = FaceDetector(downscale=1.0, track=False)
    small = FaceDetector(downscale=0.5, track=False)
    tracked = FaceDetector()
    predictor = LandmarkPredictor()
    face = full(frame)
    if face is None:
        raise SystemExit("benchmark frame has no detectable face")
    tracked(frame)
    lm = predictor(frame, face)
    right, left = lm[RIGHT_EYE], lm[LEFT_EYE]
    pr = detect_pupil(frame, right)
    pl = detect_pupil(frame, left)
    return {
        "face detection, full frame (naive)": per_call_ms(lambda: full(frame), repeat),
        "face detection, 0.5x downscale": per_call_ms(lambda: small(frame), repeat),
        "face detection, tracked window": per_call_ms(lambda: tracked(frame), repeat),
        "face alignment (68 points)": per_call_ms(lambda: predictor(frame, face), repeat),
        "pupil detection, cdf, one eye": per_call_ms(
            lambda: detect_pupil(frame, right, method="cdf"), repeat
        ),
        "pupil detection, gradient, one eye": per_call_ms(lambda: detect_pupil(frame, right), repeat),
        "features": per_call_ms(
            lambda: extract_features(lm[None], np.array([[pr.x, pr.y]]), np.array([[pl.x, pl.y]])), repeat
        ),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--video", type=Path, help="a driver video (default: a rendered astronaut clip)")
    parser.add_argument("--frames", type=int, default=300, help="length of the rendered clip")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        video = args.video or astronaut_clip(Path(tmp) / "clip.mp4", args.frames)
        capture = cv2.VideoCapture(str(video))
        capture.set(cv2.CAP_PROP_POS_FRAMES, 10)
        ok, frame = capture.read()
        capture.release()
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        print(f"per-call cost on one {frame.shape[1]}x{frame.shape[0]} frame (ms, mean of 50)")
        for name, ms in step_costs(frame).items():
            print(f"  {name:<38} {ms:7.2f}")
        print(f"whole vision path over {video.name} (decode + steps 1-4, frames/s)")
        runs = {
            "naive: full-frame HOG every frame": VisionPath(
                detector=FaceDetector(downscale=1.0, track=False)
            ),
            "pipeline: downscaled + tracked": VisionPath(),
            "pipeline with method=cdf": VisionPath(method="cdf"),
        }
        for name, vision in runs.items():
            tables = extract_video(video, vision=vision, progress=False)
            found = tables.pruning_flags.face_found.mean()
            print(f"  {name:<38} {tables.frames_per_second:7.1f}   (face found {found:.1%})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
