import importlib
import os
import signal
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest
import skimage.data

REALDATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "realdata"
BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def bench():
    """A benchmark script as a module (they import ``_common`` from their own folder)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(BENCHMARKS))
        yield importlib.import_module


@pytest.fixture(scope="session")
def astronaut() -> np.ndarray:
    """The public-domain astronaut photo shipped with scikit-image, grayscale 512x512."""
    return cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2GRAY)


@pytest.fixture(scope="session")
def vision():
    from gaze_pipeline.vision.extract import VisionPath
    from gaze_pipeline.vision.face import FaceDetector

    return VisionPath(detector=FaceDetector(upsample=1, threshold=0.0), follow=False)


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


@pytest.fixture(scope="session")
def face_model():
    """The astronaut's face model for rendering, built once."""
    from gaze_pipeline.synth.face_model import build_face_model, source_photos

    name, gray = source_photos(None)[0]
    return build_face_model(gray, name)


def render_drives(root: Path, model, n: int, seconds: float, seed: int) -> Path:
    from gaze_pipeline.synth import plan_population, render_drive

    for spec in plan_population(n, seed, [model.name]):
        render_drive(spec, model, seconds, root)
    return root


@pytest.fixture(scope="session")
def rendered(tmp_path_factory, face_model) -> Path:
    """Two short rendered drives, made once per session."""
    return render_drives(tmp_path_factory.mktemp("rendered"), face_model, 2, 2.0, 4)


@pytest.fixture
def data(tmp_path, rendered, monkeypatch) -> Path:
    """A data root with copies of the rendered drives, used through GAZE_DATA_DIR."""
    import shutil

    shutil.copytree(rendered, tmp_path / "drives")
    monkeypatch.setenv("GAZE_DATA_DIR", str(tmp_path))
    return tmp_path


def stop_process_group(process: subprocess.Popen) -> None:
    """Stop a server started in its own process group: SIGTERM, then SIGKILL after 20 s."""
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


#: Fixtures that render drives or clips, materialize assets, start a server or a browser, or run the
#: vision path over the shared photos: a test using one is in the slow tier (``python -m pytest -m
#: "not slow"`` leaves it out).
SLOW_FIXTURES = {
    "photos",
    "face_model",
    "rendered",
    "data",
    "population",
    "leaving",
    "materialized",
    "cross_validated",
    "report",
    "redis_url",
    "workers",
    "postgres",
    "ui",
    "page",
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
