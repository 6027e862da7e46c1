"""Face detection on video: the tracker finds what the naive path finds, at a fraction of its searches."""

import numpy as np
import pandas as pd
import pytest

from gaze_pipeline.cli import main
from gaze_pipeline.extract import VisionPath, extract_video
from gaze_pipeline.face import FaceDetector, FaceTracker
from gaze_pipeline.synth.clips import render_photo_clip

from .conftest import write_video


class CountingDetector(FaceDetector):
    """A FaceDetector that counts its whole-frame searches and its window searches."""

    def __init__(self):
        super().__init__()
        self.whole_frame_calls = 0
        self.window_calls = 0

    def __call__(self, image):
        self.whole_frame_calls += 1
        return super().__call__(image)

    def search(self, image, region=None, scale=1.0, upsample=0):
        if region is not None:
            self.window_calls += 1
        return super().search(image, region, scale, upsample)


def test_extract_finds_a_90_px_real_face(tmp_path):
    """The unseen-video case of issue 11: a real face ~90 px wide over clutter, below what a 0.5x
    downscale can see."""
    clip = render_photo_clip(tmp_path / "video.mp4", 90, frames=90, seed=3)
    out = tmp_path / "tables"
    assert main(["extract", str(clip.path), "--out", str(out), "--quiet"]) == 0
    flags = pd.read_parquet(out / "pruning_flags.parquet")
    assert len(flags) == 90
    assert flags.face_found.mean() >= 0.95


def test_a_face_that_leaves_is_found_again_within_a_second(tmp_path):
    clip = render_photo_clip(tmp_path / "video.mp4", 140, frames=240, leave=[(30, 170)], seed=1)
    found = extract_video(clip.path, progress=False).landmarks.face_found.to_numpy()
    back = np.flatnonzero(clip.face_visible & (np.arange(240) > 100))[0]
    assert found[back : back + int(clip.fps)].any(), "not found within 1 s of coming back fully"
    assert found[back + int(clip.fps) :].mean() >= 0.95
    assert not found[clip.face_absent].any(), "a face reported where there is none"


def test_tracker_finds_the_faces_the_naive_path_finds(tmp_path):
    """Sizes from 80 to 240 px: the tracker's found frames include nearly every frame naive finds."""
    clip = render_photo_clip(tmp_path / "video.mp4", (80, 240, 80), frames=120, seed=2)
    naive = extract_video(clip.path, vision=VisionPath(follow=False, method="cdf"), progress=False)
    tracked = extract_video(clip.path, vision=VisionPath(method="cdf"), progress=False)
    n, t = naive.landmarks.face_found.to_numpy(), tracked.landmarks.face_found.to_numpy()
    assert n.mean() > 0.5
    assert (n & ~t).sum() <= 0.01 * len(n)


def test_without_a_face_the_whole_frame_is_searched_on_a_budget(tmp_path):
    """100 blank frames: whole-frame searches on the first frame, then on every 10th."""
    frames = [np.full((240, 320), 90, np.uint8)] * 100
    detector = CountingDetector()
    tracker = FaceTracker(detector)
    results = [tracker(f) for f in frames]
    assert all(face is None and landmarks is None for face, landmarks in results)
    searched = [0] + [i for i in range(100) if (i + 1) % 10 == 0]
    assert detector.whole_frame_calls == len(searched) == 11
    assert detector.window_calls == 0


def test_a_followed_face_costs_one_small_window_per_frame(tmp_path, astronaut_frames):
    detector = CountingDetector()
    vision = VisionPath(detector=detector, method="cdf")
    tables = extract_video(write_video(tmp_path / "v.mp4", astronaut_frames), vision=vision, progress=False)
    assert tables.landmarks.face_found.all()
    assert detector.whole_frame_calls == 1
    assert detector.window_calls == len(astronaut_frames) - 1


@pytest.mark.parametrize("every", [0, -3])
def test_tracker_refuses_a_nonsense_budget(every):
    with pytest.raises(ValueError, match="full_search_every"):
        FaceTracker(FaceDetector(), full_search_every=every)
