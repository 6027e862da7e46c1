import cv2
import numpy as np
import pytest

from gaze_pipeline.vision.pupil import (
    DEFAULT_METHOD,
    METHODS,
    REASONS,
    VOTERS,
    _gradient_vote,
    detect_pupil,
    eye_openness,
    quantiles,
)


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


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("centre", [(101.3, 60.6), (94.0, 59.0), (106.5, 61.2)])
def test_dark_disk_found_within_one_pixel(method, centre):
    img, eye = eye_image(centre)
    pupil = detect_pupil(img, eye, method=method)
    assert pupil.found and pupil.reason is None
    assert np.hypot(pupil.x - centre[0], pupil.y - centre[1]) <= 1.0


@pytest.mark.parametrize("method", METHODS)
def test_closed_eye_gives_closed(method):
    img, eye = eye_image(height=3.0)  # 3 px of 40: 7.5 % < 10 %
    assert eye_openness(eye) < 0.10
    pupil = detect_pupil(img, eye, method=method)
    assert not pupil.found and pupil.reason == "closed" and np.isnan(pupil.x)


@pytest.mark.parametrize("method", METHODS)
def test_blob_free_eye_gives_no_blob(method):
    img, eye = eye_image(uniform=True)
    pupil = detect_pupil(img, eye, method=method)
    assert not pupil.found and pupil.reason == "no_blob"


@pytest.mark.parametrize("method", METHODS)
def test_eye_outside_frame(method):
    img, eye = eye_image()
    pupil = detect_pupil(img, eye - [90, 0], method=method)
    assert pupil.reason == "outside_frame"


@pytest.mark.parametrize("method", METHODS)
def test_same_pruning_and_blob_for_every_method(method):
    # The pruning flags and the blob come from the paper's steps whatever finds the centre.
    img, eye = eye_image((97.0, 61.0))
    paper, other = detect_pupil(img, eye, method="cdf"), detect_pupil(img, eye, method=method)
    assert other.found == paper.found and other.reason == paper.reason
    if method != "gradient":  # a finer patch: the same blob resampled
        assert other.params == paper.params and other.blob_area == paper.blob_area


def test_default_method_is_listed_first():
    assert METHODS[0] == DEFAULT_METHOD
    img, eye = eye_image()
    assert detect_pupil(img, eye) == detect_pupil(img, eye, method=DEFAULT_METHOD)


def test_vote_is_the_median_of_its_voters():
    # A glint in the iris pulls some centres off it; the vote is the per-coordinate median.
    img, eye = eye_image((103.0, 61.0))
    cv2.circle(img, (106, 59), 2, 255, -1)
    centres = np.array([[p.x, p.y] for p in (detect_pupil(img, eye, method=m) for m in VOTERS)])
    vote = detect_pupil(img, eye, method="vote")
    assert np.allclose([vote.x, vote.y], np.median(centres, axis=0))
    assert np.hypot(vote.x - 103.0, vote.y - 61.0) <= 1.0


def test_every_reason_is_documented():
    assert set(REASONS) == {"no_face", "outside_frame", "closed", "no_blob"}


def test_unknown_method_is_refused():
    img, eye = eye_image()
    with pytest.raises(ValueError, match="method"):
        detect_pupil(img, eye, method="hough")


@pytest.mark.parametrize("n", [1, 2, 3, 7, 50, 401, 1234])
def test_quantiles_are_numpys_bit_for_bit(n):
    rng = np.random.default_rng(n)
    for values in (rng.random(n), rng.integers(0, 256, n), np.minimum(3 * rng.random(n), 1)):
        values = values.astype(np.float32)
        for q in ((0.02, 0.98), (0.10, 0.15, 0.20), (0.0, 0.5, 1.0)):
            assert np.array_equal(quantiles(values, q), np.quantile(values, q))


def test_gradient_vote_is_the_direct_float32_computation():
    # The gathered tables must give the same float32 values as (candidate, gradient) arrays of dx, dy.
    rng = np.random.default_rng(1)
    cy, cx = np.nonzero(rng.random((20, 45)) < 0.6)
    xs, ys = rng.integers(0, 45, 120), rng.integers(0, 20, 120)
    xs[:3], ys[:3] = cx[:3], cy[:3]  # gradients on candidates: the 0 / tiny case
    angle = rng.uniform(0, 2 * np.pi, 120)
    gxs, gys = np.cos(angle).astype(np.float32), np.sin(angle).astype(np.float32)
    dx = xs.astype(np.float32) - cx[:, None].astype(np.float32)
    dy = ys.astype(np.float32) - cy[:, None].astype(np.float32)
    distance2 = dx * dx + dy * dy
    distance2[distance2 == 0] = np.float32(1e-12)
    direct = (np.maximum(dx * gxs + dy * gys, 0) ** 2 / distance2).sum(axis=1) / len(xs)
    assert np.array_equal(_gradient_vote(cx, cy, (xs, ys, gxs, gys)), direct)
