"""Speed and face finding of the vision path against the naive path, in the same run, on videos
whose truth is known.

    python benchmarks/vision_speed.py [--seconds 20] [--frames 300] [--video PATH] [--keep DIR]

The naive path is full-frame dlib HOG (upsample 0) on every frame,
``VisionPath(detector=FaceDetector(), follow=False)``; the pipeline is ``VisionPath()``,
the default. Both run through ``extract_video`` on each video, which it renders itself:

- ``drive``: one rendered driver (``gaze_pipeline.synth``), ``--seconds`` long;
- ``sizes``: the astronaut photo over a textured background, its face sweeping 80 -> 300 -> 80 px;
- ``leave``: a 150-px face that slides out of the frame twice and comes back;
- ``issue11``: the issue's case, a ~105-px face drifting over texture;
- ``--video PATH``: a video of yours, reported without truth.

Per video it prints frames/s of both paths, their ratio, and the ratio the other steps would allow
if face detection cost nothing; the share of frames with a face reported; the found rate, counting a
find only when the box's centre is inside the true face, over the frames with some of the face in
frame and over those where the face is there (clips: the whole face box in frame; drive: the
renderer's ``detectable``, |yaw| <= 30 and |pitch| <= 25 deg to the camera in normal light), and by
face width on the ``sizes`` clip; false accepts (a face reported on a frame where no part of the face
is in frame) and misplaced boxes; and the mean cost per frame of each step of both paths (decode,
detection, alignment, pupils, tables; "other" is the rest of the wall time), timed by instrumenting
the VisionPath's ``detector`` and ``predictor`` objects and ``gaze_pipeline.vision.extract``'s
``read_frames``, ``detect_pupil`` and ``build_tables``, in this process only. A table at the end
checks the targets of issue 11: found >= naive - 1 point on every video; the whole vision path
>= 10x naive's frames/s on the rendered drive and >= 5x on the others; no false accepts. A full run
takes about 2 minutes on 2 cores (longer when the cores are shared).
"""

import argparse
import functools
import inspect
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from unittest import mock

import numpy as np
import pandas as pd

from gaze_pipeline.markup import N_LANDMARKS
from gaze_pipeline.synth import plan_population, render_drive
from gaze_pipeline.synth.clips import render_photo_clip
from gaze_pipeline.synth.face_model import build_face_model, source_photos
from gaze_pipeline.vision import extract
from gaze_pipeline.vision.extract import VisionPath, extract_video
from gaze_pipeline.vision.face import FaceDetector

#: Face-width bins (dlib-HOG-box pixels) for the found rate by size on the ``sizes`` clip.
WIDTH_BINS = (80, 100, 125, 160, 200, 250, 301)
STEPS = ("decode", "detection", "alignment", "pupils", "tables", "other")


@dataclass(frozen=True)
class Truth:
    """Per-frame truth of a benchmark video.

    Attributes
    ----------
    face_there : ndarray of shape (n,), bool
        The face should be found (clip: whole box in frame; drive: ``detectable``).
    there_means : str
        What ``face_there`` is, for the printout.
    face_absent : ndarray of shape (n,), bool
        No part of the face is in the frame.
    face_box : ndarray of shape (n, 4), float
        ``left, top, right, bottom`` of the true face, pixels.
    face_width_px : ndarray of shape (n,), float or None
        The face's HOG-box width (clips only), NaN where absent.
    """

    face_there: np.ndarray
    there_means: str
    face_absent: np.ndarray
    face_box: np.ndarray
    face_width_px: np.ndarray | None


@dataclass(frozen=True)
class Video:
    name: str
    path: Path
    speed_target: float
    truth: Truth | None


@dataclass(frozen=True)
class Run:
    """One path over one video.

    Attributes
    ----------
    face_found : ndarray of shape (n,), bool
    pupils_found : ndarray of shape (n,), bool
        Both pupils found: the frame goes on to classification (``pruning_flags.usable``).
    face_box : ndarray of shape (n, 4), float, pixels (NaN where no face)
    frames_per_second : float
        As ``extract_video`` measures it: decode and steps 1-3 over the frame loop.
    step_ms : dict of str to float
        Mean wall time per frame of each of :data:`STEPS`, milliseconds.
    """

    face_found: np.ndarray
    pupils_found: np.ndarray
    face_box: np.ndarray
    frames_per_second: float
    step_ms: dict[str, float]


class _Clock:
    """Wall time spent in one step, seconds; a call made from inside another of the step counts once."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._depth = 0

    def timed(self, fn: Callable) -> Callable:
        """``fn`` adding the time of each call to this clock."""

        @functools.wraps(fn)
        def call(*args, **kwargs):
            self._depth += 1
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self._depth -= 1
                if self._depth == 0:
                    self.seconds += time.perf_counter() - start

        return call


def _timed_reader(read_frames: Callable, clock: _Clock) -> Callable[..., Iterator]:
    """``read_frames`` adding the time spent decoding each frame to ``clock``."""

    def read(*args, **kwargs) -> Iterator:
        frames = iter(read_frames(*args, **kwargs))
        while True:
            start = time.perf_counter()
            try:
                frame = next(frames)
            except StopIteration:
                return
            finally:
                clock.seconds += time.perf_counter() - start
            yield frame

    return read


@contextmanager
def _instrumented(obj: object, clock: _Clock) -> Iterator[None]:
    """Time every call of ``obj``'s public methods and ``__call__`` on ``clock``.

    The object's class is swapped for a timing subclass for the duration, so whoever holds the
    object (the VisionPath, or a face tracker it built) is timed.
    """
    cls = type(obj)
    methods = {
        name: clock.timed(method)
        for name, method in inspect.getmembers(cls, inspect.isfunction)
        if name == "__call__" or not name.startswith("_")
    }
    obj.__class__ = type(f"Timed{cls.__name__}", (cls,), methods)
    try:
        yield
    finally:
        obj.__class__ = cls


def run_path(video: Path, vision: VisionPath) -> Run:
    """Run ``extract_video`` with every step timed; nothing stays changed after."""
    clocks = {name: _Clock() for name in STEPS[:-1]}
    start = time.perf_counter()
    with (
        _instrumented(vision.detector, clocks["detection"]),
        _instrumented(vision.predictor, clocks["alignment"]),
        mock.patch.object(extract, "read_frames", _timed_reader(extract.read_frames, clocks["decode"])),
        mock.patch.object(extract, "detect_pupil", clocks["pupils"].timed(extract.detect_pupil)),
        mock.patch.object(extract, "build_tables", clocks["tables"].timed(extract.build_tables)),
    ):
        tables = extract_video(video, vision=vision, progress=False)
    wall = time.perf_counter() - start
    lm = tables.landmarks
    n = len(lm)
    step_ms = {name: 1000 * clock.seconds / n for name, clock in clocks.items()}
    step_ms["other"] = 1000 * wall / n - sum(step_ms.values())
    box = lm[["face_left", "face_top", "face_right", "face_bottom"]].to_numpy(dtype=float)
    usable = tables.pruning_flags.usable.to_numpy(dtype=bool)
    return Run(lm.face_found.to_numpy(dtype=bool), usable, box, tables.frames_per_second, step_ms)


def make_videos(out: Path, seconds: float, frames: int) -> list[Video]:
    """Render the benchmark's videos under ``out`` and return them with their truth."""
    videos = []
    name, gray = source_photos(None)[0]
    spec = plan_population(1, 11, [name])[0]
    drive = render_drive(spec, build_face_model(gray, name), seconds, out / "drives")
    truth = pd.read_parquet(drive.path / "truth.parquet")
    xy = np.stack([truth[[f"{a}{i}" for i in range(N_LANDMARKS)]] for a in "xy"], axis=2)
    videos.append(
        Video(
            f"drive ({seconds:g} s)",
            drive.path / "video.mp4",
            10.0,
            Truth(
                face_there=truth.detectable.to_numpy(bool),
                there_means="detectable: |yaw| <= 30, |pitch| <= 25 deg to the camera, normal light",
                face_absent=np.zeros(len(truth), bool),
                face_box=np.concatenate([xy.min(axis=1), xy.max(axis=1)], axis=1),
                face_width_px=None,
            ),
        )
    )
    clips = {
        "sizes 80-300-80 px": dict(face_width_px=(80, 300, 80), seed=1),
        "leave, 150 px": dict(
            face_width_px=150,
            leave=[(frames // 5, frames // 2), (2 * frames // 3, 9 * frames // 10)],
            seed=2,
        ),
        "issue 11, 105 px": dict(face_width_px=105, seed=3),
    }
    for i, (label, kwargs) in enumerate(clips.items()):
        clip = render_photo_clip(out / f"clip{i + 1}.mp4", frames=frames, **kwargs)
        truth = Truth(
            clip.face_visible,
            "the whole face box in frame",
            clip.face_absent,
            clip.face_box,
            clip.face_width_px,
        )
        videos.append(Video(label, clip.path, 5.0, truth))
    return videos


def on_face(run: Run, truth: Truth) -> np.ndarray:
    """Per frame: a face reported whose box centre lies inside the true face box, shape (n,) bool."""
    centre = (run.face_box[:, :2] + run.face_box[:, 2:]) / 2
    with np.errstate(invalid="ignore"):
        inside = (centre >= truth.face_box[:, :2]) & (centre <= truth.face_box[:, 2:])
    return run.face_found & inside.all(axis=1)


def found_rate(run: Run, truth: Truth | None, frames: np.ndarray | None = None) -> float:
    """Share of ``frames`` (default: all with some of the face in frame) with a find on the face.

    Without truth, the share of all frames with a face reported.
    """
    if truth is None:
        return float(run.face_found.mean())
    frames = ~truth.face_absent if frames is None else frames
    return float(on_face(run, truth)[frames].mean()) if frames.any() else float("nan")


def false_accepts(run: Run, truth: Truth) -> tuple[int, int]:
    """``(faces on absent frames, misplaced boxes elsewhere)``, frame counts."""
    absent = int((run.face_found & truth.face_absent).sum())
    misplaced = int((run.face_found & ~truth.face_absent & ~on_face(run, truth)).sum())
    return absent, misplaced


def _row(label: str, naive: str, pipeline: str) -> None:
    print(f"   {label:<38}{naive:>10}{pipeline:>10}")


def report_video(video: Video, naive: Run, pipeline: Run) -> None:
    truth = video.truth
    n = len(naive.face_found)
    print(f"\n== {video.name}: {video.path}, {n} frames")
    if truth is not None:
        there, absent = int(truth.face_there.sum()), int(truth.face_absent.sum())
        print(f"   face there ({truth.there_means}) on {there} frames,")
        print(f"   absent on {absent}, partly in frame or not detectable on {n - there - absent}")
    _row("", "naive", "pipeline")
    ratio = pipeline.frames_per_second / naive.frames_per_second
    _row("frames/s", f"{naive.frames_per_second:.1f}", f"{pipeline.frames_per_second:.1f}")
    bound = _free_detection_ratio(naive, pipeline)
    print(f"   ratio {ratio:.1f}x; with face detection free it would be {bound:.1f}x")
    _row("face reported, all frames", f"{naive.face_found.mean():.1%}", f"{pipeline.face_found.mean():.1%}")
    _row(
        "both pupils found, all frames",
        f"{naive.pupils_found.mean():.1%}",
        f"{pipeline.pupils_found.mean():.1%}",
    )
    if truth is not None:
        rates = [found_rate(r, truth) for r in (naive, pipeline)]
        _row("found on the face, face not absent", f"{rates[0]:.1%}", f"{rates[1]:.1%}")
        rates = [found_rate(r, truth, truth.face_there) for r in (naive, pipeline)]
        _row("found on the face, face there", f"{rates[0]:.1%}", f"{rates[1]:.1%}")
        (na, nm), (pa, pm) = false_accepts(naive, truth), false_accepts(pipeline, truth)
        _row("false accepts, absent frames", str(na), str(pa))
        _row("misplaced boxes, other frames", str(nm), str(pm))
        width = truth.face_width_px
        if width is not None and np.nanmax(width) > 1.5 * np.nanmin(width):
            print("   found on the face by face width (face there):")
            for lo, hi in zip(WIDTH_BINS[:-1], WIDTH_BINS[1:], strict=True):
                sel = truth.face_there & (width >= lo) & (width < hi)
                if sel.any():
                    rates = [found_rate(r, truth, sel) for r in (naive, pipeline)]
                    _row(
                        f"  {lo:>3}-{hi - 1:<3} px, {sel.sum():>3} frames",
                        f"{rates[0]:.1%}",
                        f"{rates[1]:.1%}",
                    )
    print("   mean cost per frame, ms:")
    for step in STEPS:
        _row(f"  {step}", f"{naive.step_ms[step]:.2f}", f"{pipeline.step_ms[step]:.2f}")
    totals = [sum(r.step_ms.values()) for r in (naive, pipeline)]
    _row("  total (wall / frame)", f"{totals[0]:.2f}", f"{totals[1]:.2f}")


def _free_detection_ratio(naive: Run, pipeline: Run) -> float:
    """The speed ratio if the pipeline's face detection cost nothing: what the other steps allow."""
    return sum(naive.step_ms.values()) / (sum(pipeline.step_ms.values()) - pipeline.step_ms["detection"])


def summary_table(results: list[tuple[Video, Run, Run]]) -> None:
    def mark(ok: bool) -> str:
        return "✓" if ok else "✗"

    print("\nTargets (issue 11): found >= naive - 1 pt; frames/s >= 10x naive (drive), 5x (others);")
    print("no false accepts")
    print(
        f"{'video':<22}{'found naive':>12}{'pipeline':>10}    {'pupils naive':>13}{'pipeline':>10}"
        f"{'speed':>9}{'target':>8}    {'false accepts (naive)':>22}"
    )
    for video, naive, pipeline in results:
        f_naive, f_pipe = found_rate(naive, video.truth), found_rate(pipeline, video.truth)
        ratio = pipeline.frames_per_second / naive.frames_per_second
        found_ok = f_pipe >= f_naive - 0.01
        # A speed-up measured where the faces naive finds are lost is no speed-up.
        speed_mark = mark(ratio >= video.speed_target and found_ok) + ("*" if not found_ok else " ")
        line = (
            f"{video.name:<22}{f_naive:>12.1%}{f_pipe:>10.1%}  {mark(found_ok)} "
            f"{naive.pupils_found.mean():>13.1%}{pipeline.pupils_found.mean():>10.1%}"
            f"{ratio:>8.1f}x{video.speed_target:>7.0f}x  {speed_mark}"
        )
        if video.truth is None:
            print(line + f"{'n/a (no truth)':>22}")
        else:
            fa_pipe, fa_naive = (
                sum(false_accepts(pipeline, video.truth)),
                sum(false_accepts(naive, video.truth)),
            )
            print(line + f"{fa_pipe:>14d} ({fa_naive:>3d})  {mark(fa_pipe == 0)}")
    print("found: finds on the face over the frames with some of it in frame (no truth: faces reported")
    print("over all frames); * the speed does not count where the found target fails; false accepts:")
    print("faces on frames without one plus boxes off the face")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--seconds", type=float, default=20.0, help="length of the rendered drive, s (default 20)"
    )
    parser.add_argument("--frames", type=int, default=300, help="length of each photo clip (default 300)")
    parser.add_argument("--video", type=Path, help="an extra video of yours, reported without truth")
    parser.add_argument("--keep", type=Path, help="write the generated videos here and keep them")
    args = parser.parse_args(argv)
    if args.video is not None and not args.video.is_file():
        parser.error(f"{args.video}: no such file")
    start = time.perf_counter()
    load = os.getloadavg()[0]
    print(f"load average {load:.1f} on {os.cpu_count()} cores at the start (other work shares the CPU)")
    with tempfile.TemporaryDirectory() as tmp:
        out = args.keep or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        videos = make_videos(out, args.seconds, args.frames)
        if args.video is not None:
            videos.append(Video(f"yours: {args.video.name}"[:22], args.video, 5.0, None))
        print(f"videos rendered in {time.perf_counter() - start:.0f} s under {out}")
        naive = VisionPath(detector=FaceDetector(), follow=False)
        pipeline = VisionPath()
        results = []
        for video in videos:
            runs = run_path(video.path, naive), run_path(video.path, pipeline)
            report_video(video, *runs)
            results.append((video, *runs))
    summary_table(results)
    print(f"\nbenchmark took {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
