import cv2
import numpy as np
import pytest

from gaze_pipeline.pupil import REASONS, detect_pupil, eye_openness


def eye_image(centre=(101.3, 60.6), iris_r=7.0, height=18.0, uniform=False):
    """A synthetic eye: skin, an almond of sclera 40 px wide, a dark iris disk at ``centre``."""
    img = np.full((120, 200), 170, np.uint8)
    cx, cy = 100.0, 60.0
    eye = np.array(
        [
            [cx - 20, cy],
            [cx - 7, cy - height / 2],
            [cx + 7, cy - height / 2],
            [cx + 20, cy],
            [cx + 7, cy + height / 2],
            [cx - 7, cy + height / 2],
        ]
    )
    cv2.fillPoly(img, [np.round(eye).astype(np.int32)], 120 if uniform else 225)
    if not uniform:
        # Anti-aliased disk drawn at 1/16 px precision so the centre is sub-pixel exact.
        cv2.circle(
            img,
            (int(round(centre[0] * 16)), int(round(centre[1] * 16))),
            int(iris_r * 16),
            50,
            -1,
            cv2.LINE_AA,
            shift=4,
        )
    return img, eye


@pytest.mark.parametrize("method", ["cdf", "gradient"])
@pytest.mark.parametrize("centre", [(101.3, 60.6), (94.0, 59.0), (106.5, 61.2)])
def test_dark_disk_found_within_one_pixel(method, centre):
    img, eye = eye_image(centre)
    pupil = detect_pupil(img, eye, method=method)
    assert pupil.found and pupil.reason is None
    assert np.hypot(pupil.x - centre[0], pupil.y - centre[1]) <= 1.0


def test_closed_eye_gives_closed():
    img, eye = eye_image(height=3.0)  # 3 px of 40: 7.5 % < 10 %
    assert eye_openness(eye) < 0.10
    pupil = detect_pupil(img, eye)
    assert not pupil.found and pupil.reason == "closed" and np.isnan(pupil.x)


@pytest.mark.parametrize("method", ["cdf", "gradient"])
def test_blob_free_eye_gives_no_blob(method):
    img, eye = eye_image(uniform=True)
    pupil = detect_pupil(img, eye, method=method)
    assert not pupil.found and pupil.reason == "no_blob"


def test_eye_outside_frame():
    img, eye = eye_image()
    pupil = detect_pupil(img, eye - [90, 0])
    assert pupil.reason == "outside_frame"


def test_every_reason_is_documented():
    assert set(REASONS) == {"no_face", "outside_frame", "closed", "no_blob"}


def test_unknown_method_is_refused():
    img, eye = eye_image()
    with pytest.raises(ValueError, match="method"):
        detect_pupil(img, eye, method="hough")
