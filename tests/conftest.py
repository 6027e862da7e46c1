from pathlib import Path

import cv2
import numpy as np
import pytest
import skimage.data

REALDATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "realdata"


@pytest.fixture(scope="session")
def astronaut() -> np.ndarray:
    """The public-domain astronaut photo shipped with scikit-image, grayscale 512x512."""
    return cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2GRAY)


@pytest.fixture(scope="session")
def vision():
    from gaze_pipeline.extract import VisionPath
    from gaze_pipeline.face import FaceDetector

    return VisionPath(detector=FaceDetector(downscale=1.0, upsample=1, threshold=0.0, track=False))


def write_video(path: Path, frames: list[np.ndarray], fps: float = 30.0, fourcc: str = "mp4v") -> Path:
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h), isColor=False)
    assert writer.isOpened(), f"cannot write {path} with {fourcc}"
    for f in frames:
        writer.write(f)
    writer.release()
    return path


@pytest.fixture(scope="session")
def astronaut_frames(astronaut) -> list[np.ndarray]:
    """12 frames of 800x600 with the astronaut's head (enlarged to a driver camera's ~200-px face)
    sliding 3 px per frame, like a slow head."""
    head = cv2.resize(astronaut[0:280, 80:380], None, fx=2.0, fy=2.0, interpolation=cv2.INTER_CUBIC)
    frames = []
    for i in range(12):
        canvas = np.full((600, 800), 90, np.uint8)
        x, y = 100 + 3 * i, 20
        canvas[y : y + head.shape[0], x : x + head.shape[1]] = head
        frames.append(canvas)
    return frames


def requires_realdata(sub: str) -> Path:
    path = REALDATA / sub
    if not path.is_dir():
        pytest.skip(f"{path} is absent: the real annotated photos come with ../shared/realdata")
    return path
