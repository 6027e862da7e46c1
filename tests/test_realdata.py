"""Scores on real photos annotated by people (skipped without ../shared/realdata)."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from gaze_pipeline.vision.face import FaceDetector, LandmarkPredictor
from gaze_pipeline.vision.pupil import DEFAULT_METHOD

from .conftest import requires_realdata


@pytest.fixture(scope="module")
def harness(bench):
    """benchmarks/pupil_cv.py and benchmarks/pupil_realdata.py as modules."""
    return bench("pupil_cv"), bench("pupil_realdata")


@pytest.fixture(scope="module")
def photos(harness):
    return harness[0].load_photos(requires_realdata("pexels_pupils_dev"))


@pytest.fixture(scope="module")
def cross_validated(harness, photos):
    return harness[0].evaluate(photos)


def test_cv_scores_every_candidate_on_held_out_folds(harness, photos, cross_validated):
    cv = harness[0]
    assert len(photos) == 44
    for result in cross_validated.values():
        assert result.fold_shares.shape == (5, len(cv.LEVELS))
        assert np.all((result.fold_shares >= 0) & (result.fold_shares <= 1))
        # A larger error level never scores fewer photos.
        assert np.all(np.diff(result.fold_shares, axis=1) >= 0)
    mean = {name: r.fold_shares[:, 0].mean() for name, r in cross_validated.items()}
    assert mean["centroid"] < mean["cdf"]


def test_default_method_beats_the_paper_in_cross_validation(harness, cross_validated):
    cv = harness[0]
    paper = cross_validated["cdf"]
    default = cross_validated[DEFAULT_METHOD]
    # The rule the default was chosen by (without the cost, which a busy machine inflates).
    assert cv.choose_default(cross_validated, max_cost_ms=np.inf) == DEFAULT_METHOD
    assert cv.beats(default, paper)[0]
    assert default.fold_shares[:, 0].mean() >= paper.fold_shares[:, 0].mean() - 0.02


def test_dev_score_of_every_candidate(harness, photos):
    errors = harness[1].evaluate(photos)
    assert set(errors) == set(harness[0].CANDIDATES)
    share = {k: np.mean(v <= 0.05) for k, v in errors.items()}
    assert share["cdf"] > share["centroid"]
    # The faces not found are misses at every level, for every method: dlib's for the methods on
    # its landmarks, the mesh's own for the iris (it finds its faces itself).
    missed = sum(p.landmarks is None for p in photos)
    assert all(np.sum(np.isinf(v)) == missed for k, v in errors.items() if k != "iris")
    assert np.sum(np.isinf(errors["iris"])) == sum(p.iris is None for p in photos)


def test_tuning_sees_only_the_training_folds(harness):
    cv = harness[0]
    splits = cv.folds(10, 5, seed=0)
    errors = np.full((2, 10), 0.01)
    errors[0, splits[0]] = 1.0  # setting 0 fails only on fold 0, setting 1 everywhere else
    errors[1] = 1.0
    errors[1, splits[0]] = 0.01
    shares, chosen = cv.cross_validate(errors, splits, [{"s": 0.0}, {"s": 1.0}])
    assert chosen[0] == {"s": 0.0} and shares[0, 0] == 0.0
    assert all(c == {"s": 0.0} for c in chosen[1:]) and np.all(shares[1:, 0] == 1.0)


def test_cv_harness_without_data_exits_2(harness, tmp_path, capsys):
    assert harness[0].main(["--data", str(tmp_path / "absent")]) == 2
    assert "not found" in capsys.readouterr().err


def _read_pts(path: Path) -> np.ndarray:
    lines = path.read_text().splitlines()
    start = lines.index("{") + 1
    return np.array([[float(v) for v in ln.split()] for ln in lines[start : start + 68]]) - 1.0


def test_landmarks_on_human_annotated_faces():
    folder = requires_realdata("faces68")
    detector = FaceDetector(downscale=1.0, upsample=1, threshold=0.0)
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
