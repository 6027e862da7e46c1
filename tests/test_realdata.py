"""Scores on real photos annotated by people (skipped without ../shared/realdata)."""

import importlib.util
from pathlib import Path

import cv2
import numpy as np

from gaze_pipeline.face import FaceDetector, LandmarkPredictor

from .conftest import requires_realdata

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "pupil_realdata.py"


def _benchmark():
    spec = importlib.util.spec_from_file_location("pupil_realdata", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_pupil_localisation_on_pexels():
    data = requires_realdata("pexels_pupils_dev")
    errors = _benchmark().evaluate(data)
    assert len(errors["gradient"]) == 44
    share = {k: np.mean(v <= 0.05) for k, v in errors.items()}
    assert share["gradient"] >= 0.75
    assert share["cdf"] > share["centroid"]


def _read_pts(path: Path) -> np.ndarray:
    lines = path.read_text().splitlines()
    start = lines.index("{") + 1
    return np.array([[float(v) for v in ln.split()] for ln in lines[start : start + 68]]) - 1.0


def test_landmarks_on_human_annotated_faces():
    folder = requires_realdata("faces68")
    detector = FaceDetector(downscale=1.0, upsample=1, threshold=0.0, track=False)
    predictor = LandmarkPredictor()
    errors = []
    for pts in sorted(folder.glob("*/*.pts")):
        image = cv2.imread(
            str(next(p for p in pts.parent.glob(pts.stem + ".*") if p.suffix != ".pts")), cv2.IMREAD_GRAYSCALE
        )
        truth = _read_pts(pts)
        face = detector(image)
        if face is None:
            continue
        found = predictor(image, face)
        iod = np.linalg.norm(truth[36:42].mean(0) - truth[42:48].mean(0))
        errors.append(np.linalg.norm(found - truth, axis=1).mean() / iod)
    assert len(errors) >= 8
    assert np.median(errors) < 0.08
