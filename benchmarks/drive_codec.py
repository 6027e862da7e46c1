"""The sample drives' video encoding: size, fidelity and what the vision path finds, per bit rate.

    python benchmarks/drive_codec.py [--seconds 60] [--seed 11]

Renders one drive, keeps its frames, and writes them as mp4v at OpenCV's default bit rate
(width x height x fps) and at ``synth.VIDEO_BITRATE``. Prints per encoding: MB per minute, PSNR
against the rendered frames and against the same frames without the renderer's sensor noise,
encode and decode (``video.read_frames``, the best of three) frames/s, and the vision path's outcome against
``truth.parquet`` (as ``benchmarks/synth_fidelity.py``): faces found, both pupils found, landmark
error over the inter-ocular distance, pupil error <= 0.05 IOD on open eyes.
"""

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path
from unittest import mock

import numpy as np
from synth_fidelity import score_drive

from gaze_pipeline import synth
from gaze_pipeline.synth import plan_population, render_drive
from gaze_pipeline.synth.face_model import build_face_model, source_photos
from gaze_pipeline.synth.render import FPS, HeadRenderer
from gaze_pipeline.vision.video import read_frames


class _Recorder:
    """Stands in for the drive's video writer and keeps the frames instead."""

    def __init__(self) -> None:
        self.frames: list[np.ndarray] = []

    def write(self, frame: np.ndarray) -> None:
        self.frames.append(frame.copy())

    def release(self) -> None:
        pass


def render_frames(spec, model, seconds: float, out: Path, noise: bool = True) -> list[np.ndarray]:
    """Render the drive folder ``out/<driver>`` (without its video) and return its frames."""
    recorder = _Recorder()
    init = HeadRenderer.__init__

    def quiet(self, *args, **kwargs):
        init(self, *args, **kwargs)
        # Zeroed after it is drawn, so every other random draw, and so the scene, is the same.
        self.noise_bank = [np.zeros_like(b) for b in self.noise_bank]

    with (
        mock.patch.object(synth, "open_drive_writer", lambda path: recorder),
        mock.patch.object(HeadRenderer, "__init__", init if noise else quiet),
    ):
        render_drive(spec, model, seconds, out)
    return recorder.frames


def psnr(mse: np.ndarray) -> float:
    return float(10 * np.log10(255.0**2 / np.mean(mse)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=11)
    args = parser.parse_args(argv)
    name, gray = source_photos(None)[0]
    spec = plan_population(1, args.seed, [name])[0]
    model = build_face_model(gray, name)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        raw = render_frames(spec, model, args.seconds, Path(tmp, "rendered"))
        print(f"rendered {len(raw)} frames at {len(raw) / (time.perf_counter() - start):.1f} frames/s")
        clean = render_frames(spec, model, args.seconds, Path(tmp, "noiseless"), noise=False)
        minutes = len(raw) / FPS / 60
        for label, bitrate in (
            ("mp4v, OpenCV's default rate", None),
            (f"mp4v, {synth.VIDEO_BITRATE / 1e6:g} Mbit/s", synth.VIDEO_BITRATE),
        ):
            drive = Path(tmp, f"bitrate_{bitrate}", spec.driver_id)
            shutil.copytree(Path(tmp, "rendered", spec.driver_id), drive)
            video = drive / "video.mp4"
            start = time.perf_counter()
            writer = synth.open_drive_writer(video, bitrate)
            for frame in raw:
                writer.write(frame)
            writer.release()
            encode = len(raw) / (time.perf_counter() - start)
            decode = 0.0
            for _ in range(3):  # the best of three: the machine is shared
                start = time.perf_counter()
                decoded = sum(1 for _ in read_frames(video))
                decode = max(decode, decoded / (time.perf_counter() - start))
            to_raw, to_clean = [], []
            for frame in read_frames(video):
                image = frame.image.astype(np.float32)
                to_raw.append(np.mean((image - raw[frame.index]) ** 2))
                to_clean.append(np.mean((image - clean[frame.index]) ** 2))
            s = score_drive(drive)
            print(
                f"{label}: {video.stat().st_size / 1e6 / minutes:.1f} MB/min; PSNR {psnr(to_raw):.2f} dB "
                f"against the rendered frames, {psnr(to_clean):.2f} dB against them without sensor "
                f"noise; encode {encode:.0f} frames/s, decode {decode:.0f} frames/s ({decoded} frames)\n"
                f"    face found {s['found'] / s['frames']:.1%} of frames "
                f"({s['easy_found'] / s['easy']:.1%} where |yaw| <= 25 deg, normal light), "
                f"both pupils found {s['pupil_found'] / s['frames']:.1%}, "
                f"landmark error / IOD {s['lm_err_sum'] / s['found']:.2%}, "
                f"pupil error <= 0.05 IOD {s['pupil_ok'] / s['open']:.1%} of {s['open']} open eyes"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
