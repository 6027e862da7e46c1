"""The photo-clip renderer: frame count and size, truth of the leave intervals, the face's size as
dlib's HOG detector measures it, determinism."""

import cv2
import dlib
import numpy as np
import pytest

from gaze_pipeline.synth.clips import SLIDE_FRAMES, render_photo_clip

# Every test here renders a clip.
pytestmark = pytest.mark.slow


def read_gray(path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
    capture.release()
    return frames


@pytest.fixture(scope="module")
def leaving(tmp_path_factory):
    """A 150-px face that leaves once, between frames 20 and 70 of 90."""
    return render_photo_clip(tmp_path_factory.mktemp("clips") / "leave.mp4", 150, frames=90, leave=[(20, 70)])


def test_frame_count_and_size(leaving):
    frames = read_gray(leaving.path)
    assert len(frames) == 90
    assert frames[0].shape == (600, 800)
    assert leaving.face_width_px.shape == leaving.face_visible.shape == leaving.face_absent.shape == (90,)


def test_absent_only_inside_leave_interval(leaving):
    absent = np.flatnonzero(leaving.face_absent)
    assert len(absent) > 0
    assert absent.min() >= 20 + SLIDE_FRAMES // 2 and absent.max() < 70 - SLIDE_FRAMES // 2
    outside = np.r_[0:20, 70:90]
    assert leaving.face_visible[outside].all()
    assert not (leaving.face_visible & leaving.face_absent).any()
    assert np.isnan(leaving.face_width_px[absent]).all()
    assert not np.isnan(leaving.face_width_px[~leaving.face_absent]).any()


def test_hog_box_matches_face_width(leaving):
    detector = dlib.get_frontal_face_detector()
    frames = read_gray(leaving.path)
    for i in (0, 10, 75, 89):
        assert leaving.face_width_px[i] == pytest.approx(150)
        rects = detector(frames[i], 0)
        assert len(rects) == 1, f"frame {i}: {len(rects)} faces"
        assert rects[0].width() == pytest.approx(150, rel=0.15)
        centre = np.array([rects[0].center().x, rects[0].center().y])
        box = leaving.face_box[i]
        assert np.abs(centre - (box[:2] + box[2:]) / 2).max() < 0.15 * 150
    for i in np.flatnonzero(leaving.face_absent)[::5]:
        assert len(detector(frames[i], 0)) == 0, f"frame {i}: a face where none is"


def test_sweep_reaches_the_widths(tmp_path):
    clip = render_photo_clip(tmp_path / "sweep.mp4", (300, 80, 300), frames=21)
    assert clip.face_width_px[0] == pytest.approx(300)
    assert clip.face_width_px[10] == pytest.approx(80)
    assert clip.face_width_px[20] == pytest.approx(300)
    assert np.all(np.diff(clip.face_width_px[:11]) < 0) and np.all(np.diff(clip.face_width_px[10:]) > 0)
    assert clip.face_visible.all()


def test_deterministic_for_a_seed(tmp_path):
    a = render_photo_clip(tmp_path / "a.mp4", 120, frames=8, seed=3)
    b = render_photo_clip(tmp_path / "b.mp4", 120, frames=8, seed=3)
    c = render_photo_clip(tmp_path / "c.mp4", 120, frames=8, seed=4)
    frames_a, frames_b, frames_c = read_gray(a.path), read_gray(b.path), read_gray(c.path)
    assert all(np.array_equal(x, y) for x, y in zip(frames_a, frames_b, strict=True))
    np.testing.assert_array_equal(a.face_box, b.face_box)
    assert not np.array_equal(frames_a[0], frames_c[0])


def test_rejects_a_face_too_large_and_a_bad_interval(tmp_path):
    with pytest.raises(ValueError, match="does not fit"):
        render_photo_clip(tmp_path / "x.mp4", 700, frames=5)
    with pytest.raises(ValueError, match="leave interval"):
        render_photo_clip(tmp_path / "x.mp4", 100, frames=5, leave=[(3, 9)])
