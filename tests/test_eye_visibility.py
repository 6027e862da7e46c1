"""The mesh path's test of whether an eye can be seen (gaze_pipeline.vision.eye_visibility): its
geometry, the astronaut's eyes bare and behind dark lenses, and (with ../shared) the annotated
photos' eyes and two shared clips, clear glasses and sunglasses."""

import cv2
import numpy as np
import pytest

from gaze_pipeline.vision.eye_visibility import (
    MIN_LID_GAP,
    Iris,
    eye_visibility,
    lid_gap,
    periocular_ratio,
    skin_level,
)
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
    """A level eye 30 px wide from x=20 to 50 on y=20, lids +-height/2 at the middle, iris radius
    5 px at x=35; the iris model's points as it orders them: lower lid (9, corner to corner), upper
    lid (7), and its third ring around the eye (points 32-47) twice the lids' size."""
    h = height / 2
    six = np.array([[0, 0], [10, -h], [20, -h], [30, 0], [20, h], [10, h]], float) + 20
    x = np.linspace(0, 30, 9)
    bulge = h * np.sin(np.pi * x / 30)
    lids = np.r_[np.c_[x, bulge], np.c_[x, -bulge][1:-1]]
    contour = np.vstack([lids, np.zeros((16, 2)), 2 * lids - (15, 0), np.zeros((23, 2))]) + 20
    return six, Iris(np.array([35.0, 20.0 + centre_y]), 5.0, contour)


GREY = np.full((70, 70), 120, np.uint8)


def _seen(six, iris, gray=GREY, skin=120.0):
    return eye_visibility(gray, six, iris, skin=skin)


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
    assert _seen(*_eye(centre_y=-1.0)).reason is None
    sunk = _seen(*_eye(centre_y=3.0))  # 0.2 radius above the lid
    assert sunk.reason == "not_visible" and sunk.lid_gap == pytest.approx(0.2)
    assert _seen(*_eye(centre_y=5.0)).lid_gap < 0  # below it
    closed = _seen(*_eye(centre_y=0.0, height=2.0))
    assert closed.reason == "closed" and closed.openness < 0.10


def test_an_iris_beyond_the_eyes_corners_is_not_visible():
    six, iris = _eye(centre_y=-1.0)
    beyond = Iris(np.array([60.0, 19.0]), iris.radius, iris.contour)
    seen = _seen(six, beyond)
    assert np.isnan(seen.lid_gap) and seen.reason == "not_visible"


def test_lids_skin_as_dark_as_a_sunglass_lens_is_not_visible():
    six, iris = _eye(centre_y=-1.0)
    lens = GREY.copy()
    lens[5:40, 2:68] = 18  # 15 % of the skin's 120 over the eye and its ring
    seen = _seen(six, iris, gray=lens)
    assert seen.periocular == pytest.approx(0.15) and seen.reason == "not_visible"
    # in shadow, at a third of the nose tip's brightness, the lids are still skin
    assert _seen(six, iris, gray=GREY // 3).reason is None
    # nothing to compare with: the test cannot tell, and does not refuse
    assert np.isnan(periocular_ratio(GREY, iris, float("nan")))
    assert _seen(six, iris, skin=float("nan")).reason is None


def _eyes_seen(face, gray):
    """Both eyes' tests as MeshPath makes them."""
    rgb = cv2.merge([gray, gray, gray])
    skin = skin_level(gray, face.mesh)
    out = []
    for corners, six, mirrored in EYES:
        iris = fit_iris(rgb, face.mesh[corners[0]], face.mesh[corners[1]], mirrored)
        out.append(eye_visibility(gray, face.mesh[list(six)], iris, skin=skin))
    return out


def test_both_of_the_astronauts_eyes_can_be_seen(astronaut):
    face = MeshTracker()(cv2.merge([astronaut] * 3))
    assert face is not None
    for eye in _eyes_seen(face, astronaut):
        assert eye.reason is None
        assert 0.6 < eye.lid_gap < 1.4  # the lower lid at the iris's lower edge, about one radius


def test_the_astronauts_eyes_behind_dark_lenses_cannot_be_seen(astronaut):
    # The bare face's mesh is kept: what is tested is the eye's test, not the tracker on sunglasses.
    face = MeshTracker()(cv2.merge([astronaut] * 3))
    lensed = astronaut.astype(np.float32)
    for corners, _, _ in EYES:
        a, b = face.mesh[corners[0]], face.mesh[corners[1]]
        (cx, cy), width = (a + b) / 2, float(np.linalg.norm(b - a))
        mask = np.zeros(astronaut.shape, np.uint8)
        cv2.ellipse(mask, ((float(cx), float(cy)), (2.2 * width, 1.5 * width), 0.0), 1, -1)
        # a category-3 lens: 8 % of the light through, a little of the cabin reflected
        lensed = np.where(mask > 0, 0.08 * lensed + 12.0, lensed)
    lensed = np.clip(lensed + np.random.default_rng(0).normal(0, 2, lensed.shape), 0, 255).astype(np.uint8)
    for eye in _eyes_seen(face, lensed):
        assert eye.reason == "not_visible" and eye.periocular < 0.2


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
