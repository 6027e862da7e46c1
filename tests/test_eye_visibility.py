"""The mesh path's test of whether an eye can be seen (gaze_pipeline.vision.eye_visibility): its
geometry, the astronaut's eyes, and the shared clips' clear and sunglasses eyes."""

import cv2
import numpy as np
import pytest

from gaze_pipeline.vision.eye_visibility import MIN_LID_GAP, Iris, eye_visibility, lid_gap
from gaze_pipeline.vision.mesh import (
    LEFT_EYE_CORNERS,
    LEFT_EYE_SIX,
    RIGHT_EYE_CORNERS,
    RIGHT_EYE_SIX,
    MeshTracker,
    fit_iris,
)
from gaze_pipeline.vision.video import read_frames

from .conftest import requires_realdata

EYES = ((RIGHT_EYE_CORNERS, RIGHT_EYE_SIX, False), (LEFT_EYE_CORNERS, LEFT_EYE_SIX, True))


def _eye(centre_y: float, height: float = 8.0):
    """A level eye 30 px wide from x=0 to 30, lids +-height/2 at the middle, iris radius 5 px at
    x=15; the lower lid is 9 points corner to corner, as the iris model gives it."""
    h = height / 2
    six = np.array([[0, 0], [10, -h], [20, -h], [30, 0], [20, h], [10, h]], float)
    x = np.linspace(0, 30, 9)
    lower = np.column_stack([x, h * np.sin(np.pi * x / 30)])
    contour = np.vstack([lower, np.zeros((62, 2))])
    return six, Iris(np.array([15.0, centre_y]), 5.0, contour)


def _moved(six, iris, angle_deg, scale, shift):
    a = np.radians(angle_deg)
    m = scale * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    move = lambda p: p @ m.T + shift  # noqa: E731
    return move(six), Iris(move(iris.centre), scale * iris.radius, move(iris.contour))


def test_the_lid_gap_is_in_iris_radii_whatever_the_eyes_roll_size_and_place():
    six, iris = _eye(centre_y=-1.0)  # the lower lid 4 px below the middle: 5 px = one radius
    assert lid_gap(six[0], six[3], iris) == pytest.approx(1.0)
    for angle, scale in ((25, 1.0), (-40, 3.0), (170, 0.5)):
        moved_six, moved_iris = _moved(six, iris, angle, scale, np.array([200.0, 90.0]))
        assert lid_gap(moved_six[0], moved_six[3], moved_iris) == pytest.approx(1.0)


def test_an_iris_sunk_to_its_lower_lid_is_not_visible_and_a_closed_eye_is_closed():
    assert eye_visibility(*_eye(centre_y=-1.0)).reason is None
    sunk = eye_visibility(*_eye(centre_y=3.0))  # 0.2 radius above the lid
    assert sunk.reason == "not_visible" and sunk.lid_gap == pytest.approx(0.2)
    assert eye_visibility(*_eye(centre_y=5.0)).lid_gap < 0  # below it
    closed = eye_visibility(*_eye(centre_y=0.0, height=2.0))
    assert closed.reason == "closed" and closed.openness < 0.10


def test_an_iris_beyond_the_eyes_corners_is_not_visible():
    six, iris = _eye(centre_y=-1.0)
    beyond = Iris(np.array([40.0, -1.0]), iris.radius, iris.contour)
    seen = eye_visibility(six, beyond)
    assert np.isnan(seen.lid_gap) and seen.reason == "not_visible"


def _eyes_seen(face, gray):
    rgb = cv2.merge([gray, gray, gray])
    out = []
    for corners, six, mirrored in EYES:
        iris = fit_iris(rgb, face.mesh[corners[0]], face.mesh[corners[1]], mirrored)
        out.append(eye_visibility(face.mesh[list(six)], iris))
    return out


def test_both_of_the_astronauts_eyes_can_be_seen(astronaut):
    face = MeshTracker()(cv2.merge([astronaut] * 3))
    assert face is not None
    for eye in _eyes_seen(face, astronaut):
        assert eye.reason is None
        assert 0.6 < eye.lid_gap < 1.4  # the lower lid at the iris's lower edge, about one radius


def _both_share(clip, every: int, frames: int) -> float:
    """Share of every ``every``-th of the first ``frames`` frames with a face where both eyes can be
    seen, the face tracked on every frame as the mesh path does."""
    tracker, both = MeshTracker(), []
    for frame in read_frames(clip):
        if frame.index >= frames:
            break
        face = tracker(cv2.merge([frame.image] * 3))
        if face is not None and frame.index % every == 0:
            both.append(all(eye.reason is None for eye in _eyes_seen(face, frame.image)))
    assert len(both) > 20
    return float(np.mean(both))


@pytest.mark.slow
@pytest.mark.parametrize(
    "clip, clear",
    [("mirror_32-MaleGlasses-Talking_Yawning.avi", True), ("dash_11-FemaleGlasses.avi", False)],
)
def test_both_pupils_with_clear_glasses_and_seldom_behind_sunglasses(clip, clear):
    # Issue 45's targets (>= 95 % with clear glasses, <= 10 % behind dash_11's sunglasses, on which
    # nothing was chosen) are benchmarks/eye_visibility.py's, over whole clips; here, on every 5th
    # of the first 450 frames (15 s), the two sides with a margin. Over the whole clips the contrast
    # rule this test replaced gave 82.9 % and 29.2 %.
    path = requires_realdata("driver_video") / clip
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    share = _both_share(path, every=5, frames=450)
    if clear:
        assert share >= 0.90, share
    else:
        assert share <= 0.20, share


def test_the_default_threshold_keeps_the_eyes_of_the_annotated_photos():
    folder = requires_realdata("pexels_pupils_dev")
    tracker, seen = MeshTracker(), []
    for photo in sorted(folder.glob("*.jpeg")):
        if not np.loadtxt(photo.with_suffix(".csv"), delimiter=",").any():
            continue  # nobody annotated it
        tracker.reset()
        gray = cv2.imread(str(photo), cv2.IMREAD_GRAYSCALE)
        face = tracker(cv2.merge([gray] * 3))
        if face is not None:
            seen += [eye.reason is None for eye in _eyes_seen(face, gray)]
    assert len(seen) >= 60
    assert np.mean(seen) >= 0.95, (MIN_LID_GAP, np.mean(seen))
