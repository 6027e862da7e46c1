"""Face detection on video: the tracker finds what the naive path finds, at a fraction of its searches."""

import cv2
import numpy as np
import pandas as pd
import pytest

from gaze_pipeline.cli import main
from gaze_pipeline.synth.clips import render_photo_clip
from gaze_pipeline.vision.extract import VisionPath, extract_video
from gaze_pipeline.vision.face import FaceDetector
from gaze_pipeline.vision.tracker import FaceTracker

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


@pytest.mark.slow
def test_extract_finds_a_90_px_real_face(tmp_path):
    """The unseen-video case of issue 11: a real face ~90 px wide over clutter, below what a 0.5x
    downscale can see."""
    clip = render_photo_clip(tmp_path / "video.mp4", 90, frames=90, seed=3)
    out = tmp_path / "tables"
    assert main(["extract", str(clip.path), "--out", str(out), "--quiet"]) == 0
    flags = pd.read_parquet(out / "pruning_flags.parquet")
    assert len(flags) == 90
    assert flags.face_found.mean() >= 0.95


@pytest.mark.slow
def test_a_face_that_leaves_is_found_again_within_a_second(tmp_path):
    clip = render_photo_clip(tmp_path / "video.mp4", 140, frames=240, leave=[(30, 170)], seed=1)
    found = extract_video(clip.path, progress=False).landmarks.face_found.to_numpy()
    back = np.flatnonzero(clip.face_visible & (np.arange(240) > 100))[0]
    assert found[back : back + int(clip.fps)].any(), "not found within 1 s of coming back fully"
    assert found[back + int(clip.fps) :].mean() >= 0.95
    assert not found[clip.face_absent].any(), "a face reported where there is none"


@pytest.mark.slow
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


def test_a_face_the_windows_lose_is_found_on_that_frame_by_the_naive_search(astronaut):
    """The head (face ~150 px) jumps 450 px between two frames, out of both windows: the whole-frame
    search the tracker falls back to on a miss finds it on that very frame, once."""
    head = astronaut[0:280, 80:380]
    frames = []
    for i in range(8):
        canvas = np.full((600, 800), 90, np.uint8)
        x = 20 + 2 * i + (450 if i >= 4 else 0)
        canvas[100 : 100 + head.shape[0], x : x + head.shape[1]] = head
        frames.append(canvas)
    detector = CountingDetector()
    tracker = FaceTracker(detector)
    found = [tracker(f)[0] for f in frames]
    assert all(face is not None for face in found)
    assert found[4].left > found[3].left + 400
    assert detector.whole_frame_calls == 2  # the first frame and the jump


@pytest.mark.slow
def test_the_driver_is_kept_never_the_passenger(tmp_path):
    """A still, smaller second face behind the driver (a back-seat passenger): the naive path reports
    it whenever the driver is out of view; the tracker reports the driver only, and finds her again."""
    clip = render_photo_clip(
        tmp_path / "video.mp4", 150, frames=180, leave=[(40, 140)], passenger_px=100, seed=5
    )

    def on(box, lm):
        cx = ((lm.face_left + lm.face_right) / 2).to_numpy()
        cy = ((lm.face_top + lm.face_bottom) / 2).to_numpy()
        return (cx > box[..., 0]) & (cx < box[..., 2]) & (cy > box[..., 1]) & (cy < box[..., 3])

    naive = extract_video(clip.path, vision=VisionPath(follow=False, method="cdf"), progress=False).landmarks
    assert (naive.face_found & on(clip.passenger_box, naive)).sum() >= 0.8 * clip.face_absent.sum()
    tracked = extract_video(clip.path, vision=VisionPath(method="cdf"), progress=False).landmarks
    found = tracked.face_found.to_numpy()
    assert not (found & on(clip.passenger_box, tracked)).any(), "the tracker reported the passenger"
    assert (found == (found & on(clip.face_box, tracked))).all(), "a face reported off the driver"
    assert found[clip.face_visible].mean() >= 0.98


@pytest.mark.slow
def test_a_real_driver_clip_keeps_what_the_naive_path_finds():
    """Real rearview-mirror video with head turns (shared YawDD clip): of the frames where full-frame
    dlib HOG (threshold 0) finds the driver, the tracker finds >= 99 % on the same face."""
    from gaze_pipeline.vision.video import read_frames

    from .conftest import requires_realdata

    video = requires_realdata("driver_video") / "mirror_32-MaleGlasses-Talking_Yawning.avi"
    naive, tracker = FaceDetector(threshold=0.0), FaceTracker()
    same = found = 0
    for frame in read_frames(video):
        reference, (face, _) = naive(frame.image), tracker(frame.image)
        if reference is None:
            continue
        found += 1
        if face is not None:
            a, b = np.array(reference.as_list()), np.array(face.as_list())
            inter = np.prod(np.clip(np.minimum(a[2:], b[2:]) - np.maximum(a[:2], b[:2]), 0, None))
            union = np.prod(a[2:] - a[:2]) + np.prod(b[2:] - b[:2]) - inter
            same += inter / union >= 0.3
    assert found >= 500
    assert same >= 0.99 * found, f"{same} of {found} naive faces"


def test_a_driver_who_comes_into_view_after_the_passenger_is_taken_up(astronaut):
    """The passenger (a face 0.6 times as wide) is in view from the first frame, the driver only from
    frame 30: the tracker takes up the passenger, then the driver at its next whole-frame recheck."""
    head = astronaut[0:280, 80:380]
    driver_head = cv2.resize(head, None, fx=1.6, fy=1.6, interpolation=cv2.INTER_CUBIC)
    frames = []
    for i in range(150):
        canvas = np.full((700, 1100), 90, np.uint8)
        canvas[10 : 10 + head.shape[0], 780 : 780 + head.shape[1]] = head
        if i >= 30:
            canvas[240 : 240 + driver_head.shape[0], 60 + i : 60 + i + driver_head.shape[1]] = driver_head
        frames.append(canvas)
    tracker = FaceTracker(recheck_every=30)
    lefts = [None if face is None else face.left for face, _ in (tracker(f) for f in frames)]
    assert all(left is not None and left > 700 for left in lefts[:30])  # the passenger, alone in view
    driver = [left is not None and left < 700 for left in lefts]
    first = driver.index(True)
    assert 30 <= first <= 30 + 30, f"the driver taken up at frame {first}"
    assert all(driver[first:]), "the tracker went back to the passenger"
