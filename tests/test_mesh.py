"""The face-mesh front end (vision="mesh"): its model files, the 68-point map, the driver on every
frame, and the errors it gives."""

import hashlib
import shutil

import numpy as np
import pytest

from gaze_pipeline.errors import ModelNotFoundError
from gaze_pipeline.synth.clips import render_photo_clip
from gaze_pipeline.vision import mesh
from gaze_pipeline.vision.extract import extract_video
from gaze_pipeline.vision.mesh import MeshPath, MeshTracker, models, ssd_anchors
from gaze_pipeline.vision.mesh_markup import IBUG68_FROM_MESH

from .conftest import requires_realdata

#: The digests of the files in the official mediapipe-0.10.21 wheel (its RECORD), as committed.
WHEEL_SHA256 = {
    "face_detection_short_range.tflite": "bbff11cebd1eb27a1e004cae0b0e63ec8c551cbf34a4451148b4908b8db3eca8",
    "face_landmark.tflite": "1055cb9d4a9ca8b8c688902a3a5194311138ba256bcc94e336d8373a5f30c814",
    "iris_landmark.tflite": "d1744d2a09c25f501d39eba4faff47e53ecca8852c5ce19bce8eeac39357521f",
}


def test_the_committed_models_are_the_official_wheels_files():
    for name, digest in WHEEL_SHA256.items():
        assert hashlib.sha256((models.MODEL_DIR / name).read_bytes()).hexdigest() == digest, name
    recorded = dict(
        reversed(line.split()) for line in (models.MODEL_DIR / "SHA256SUMS").read_text().splitlines()
    )
    assert recorded == WHEEL_SHA256
    assert "Apache License" in (models.MODEL_DIR / "LICENSE").read_text()
    assert "mediapipe==0.10.21" in (models.MODEL_DIR / "NOTICE").read_text()


@pytest.fixture
def model_copy(tmp_path, monkeypatch):
    """The model folder copied to tmp_path and put in the package's place, caches cleared."""
    folder = tmp_path / "mesh_models"
    shutil.copytree(models.MODEL_DIR, folder)
    monkeypatch.setattr(models, "MODEL_DIR", folder)
    for cached in (models._model, models._recorded_sums, models._sha256):
        cached.cache_clear()
    yield folder
    for cached in (models._model, models._recorded_sums, models._sha256):
        cached.cache_clear()


@pytest.mark.parametrize("damage", ["missing", "corrupt"])
def test_a_missing_or_corrupt_model_is_named_with_how_to_restore_it(model_copy, damage):
    path = model_copy / "iris_landmark.tflite"
    if damage == "missing":
        path.unlink()
    else:
        path.write_bytes(path.read_bytes()[:-10])
    with pytest.raises(ModelNotFoundError) as err:
        MeshTracker()
    message = str(err.value)
    assert str(path) in message and damage in message
    assert (
        "git checkout -- gaze_pipeline/vision/mesh_models/" in message and "extract_mesh_models.py" in message
    )
    assert "\n" not in message


def test_a_frame_the_crop_cannot_serve_is_refused():
    with pytest.raises(ValueError, match=r"too small for the face mesh"):
        MeshPath()(np.zeros((20, 30), np.uint8))
    with pytest.raises(ValueError, match=r"must be \(height, width\) or \(height, width, 3\)"):
        MeshPath()(np.zeros((64, 64, 4), np.uint8))


def test_the_detector_anchors_are_blazefaces():
    anchors = ssd_anchors()
    assert anchors.shape == (896, 2)
    assert np.allclose(anchors[0], [1 / 32, 1 / 32]) and np.allclose(anchors[-1], [15 / 16, 15 / 16])


def test_the_68_point_map_is_a_map():
    assert IBUG68_FROM_MESH.shape == (68,) and len(set(IBUG68_FROM_MESH.tolist())) == 68
    assert IBUG68_FROM_MESH.min() >= 0 and IBUG68_FROM_MESH.max() < mesh.N_MESH
    # Each eye's six points lie on its lid contour, its corners where the iris crop is cut from.
    assert set(IBUG68_FROM_MESH[36:42]) <= set(mesh.RIGHT_EYE_CONTOUR)
    assert set(IBUG68_FROM_MESH[42:48]) <= set(mesh.LEFT_EYE_CONTOUR)
    assert (IBUG68_FROM_MESH[36], IBUG68_FROM_MESH[39]) == mesh.RIGHT_EYE_CORNERS
    assert (IBUG68_FROM_MESH[42], IBUG68_FROM_MESH[45]) == mesh.LEFT_EYE_CORNERS


def _dlib_fit(gray):
    from gaze_pipeline.vision.face import LandmarkPredictor, StillFaceDetector

    face = StillFaceDetector()(gray)
    return None if face is None else LandmarkPredictor()(gray, face)


def test_the_68_point_map_matches_dlibs_fit_on_real_photos():
    """On the shared photos where both find the face, each group of the mapped mesh points lies
    within a few percent of the inter-ocular distance of dlib's 68-point fit (the jaw, on the
    silhouette, least)."""
    from gaze_pipeline.vision.video import read_image

    photos = sorted(requires_realdata("pexels_pupils_dev").glob("*.jpeg"))[:20]
    path = MeshPath(follow=False)
    errors = []
    for photo in photos:
        gray = read_image(photo)
        reference, result = _dlib_fit(gray), path(gray)
        if reference is None or result.face is None:
            continue
        iod = np.linalg.norm(reference[45] - reference[36])
        errors.append(np.linalg.norm(result.landmarks - reference, axis=1) / iod)
    errors = np.array(errors)
    assert len(errors) >= 15
    groups = {"jaw": slice(0, 17), "brows": slice(17, 27), "nose": slice(27, 36), "eyes": slice(36, 48),
              "mouth": slice(48, 68)}  # fmt: skip
    median = {g: float(np.median(errors[:, s])) for g, s in groups.items()}
    assert median["eyes"] < 0.05 and median["nose"] < 0.08 and median["mouth"] < 0.08, median
    assert median["brows"] < 0.10 and median["jaw"] < 0.15, median


@pytest.mark.slow
def test_a_real_three_quarter_profile_has_a_face_on_every_frame():
    """The shared YawDD clip whose head is in three-quarter profile throughout: dlib's HOG finds no
    face in it; the mesh finds the driver on >= 99 % of its frames."""
    video = requires_realdata("driver_video") / "mirror_31-FemaleGlasses-Yawning.avi"
    flags = extract_video(video, vision=MeshPath(), progress=False).pruning_flags
    assert len(flags) >= 500
    assert flags.face_found.mean() >= 0.99


@pytest.mark.slow
def test_the_mesh_keeps_the_driver_never_the_passenger(tmp_path):
    """A still, smaller face behind the driver (a back-seat passenger) while the driver leaves and
    comes back: the mesh reports only the driver, and finds her again."""
    clip = render_photo_clip(
        tmp_path / "video.mp4", 150, frames=180, leave=[(40, 140)], passenger_px=100, seed=5
    )
    lm = extract_video(clip.path, vision=MeshPath(), progress=False).landmarks
    cx = ((lm.face_left + lm.face_right) / 2).to_numpy()
    cy = ((lm.face_top + lm.face_bottom) / 2).to_numpy()

    def on(box):
        return (cx > box[..., 0]) & (cx < box[..., 2]) & (cy > box[..., 1]) & (cy < box[..., 3])

    found = lm.face_found.to_numpy()
    assert not (found & on(clip.passenger_box)).any(), "the mesh reported the passenger"
    assert (found == (found & on(clip.face_box))).all(), "a face reported off the driver"
    assert found[clip.face_visible].mean() >= 0.98


def test_locate_with_the_mesh_prints_the_face_and_draws_both_eyes(tmp_path, capsys):
    import json

    import cv2
    import skimage.data

    from gaze_pipeline.cli import main

    photo = tmp_path / "astronaut.png"
    cv2.imwrite(str(photo), cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2BGR))
    assert main(["locate", "--vision", "mesh", "--draw", str(tmp_path / "fig"), str(photo)]) == 0
    (face,) = json.loads(capsys.readouterr().out)["faces"]
    assert (
        len(face["landmarks"]) == 68 and face["pupils"]["right"]["found"] and face["pupils"]["left"]["found"]
    )
    # The person's right eye is the image's left one.
    assert face["pupils"]["right"]["x"] < face["pupils"]["left"]["x"]
    assert cv2.imread(str(tmp_path / "fig" / "astronaut.png")).shape[1] == 720
