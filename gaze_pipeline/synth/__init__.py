"""Sample drives rendered from real photos, with ground truth.

The drive folder — the pipeline's input contract
-----------------------------------------------
``<drives>/<driver_id>/`` where ``driver_id`` matches ``[A-Za-z0-9_-]{1,64}``:

- ``video.mp4`` (or ``.avi``, ``.mkv``, ``.mov``): the driver-facing camera; rendered drives are
  grayscale 800x600 at 30 fps, like the study's camera (mp4v at :data:`VIDEO_BITRATE`).
- ``glances.csv`` (optional): ``start_s,end_s,label`` intervals with the study's 11 labels
  (:mod:`gaze_pipeline.annotations`); or, in its place, the coder's ``glances.eaf`` (ELAN),
  ``glances.boris`` or ``glances.tsv`` (BORIS), read as ``annotations.toml`` in the drives folder or
  the drive's says (:mod:`gaze_pipeline.annotation_files`). A drive without any is *unannotated*: it
  gets gaze from the model trained on the annotated drives, and is not trained on or scored.
- ``drive.json`` (optional): driver id, vehicle, camera placement, seed, renderer version and the
  driver's strategy and identity parameters.
- ``truth.parquet`` (rendered drives only; never read by the pipeline, only by evaluation and
  tests): per frame the columns of :data:`TRUTH_COLUMNS`.
"""

import json
import os
import shutil
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from gaze_pipeline.annotations import region_of, write_glances
from gaze_pipeline.markup import N_LANDMARKS
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme, is_default
from gaze_pipeline.synth.behaviour import (
    VEHICLES,
    GlancePlan,
    Strategy,
    glance_plan,
    glance_sequence,
    simulate_motion,
)
from gaze_pipeline.synth.face_model import (
    FaceModel,
    Identity,
    SourcePhotoError,
    build_face_model,
    source_photos,
    usable_face_models,
)
from gaze_pipeline.synth.render import (
    DETECTABLE_PITCH,
    DETECTABLE_YAW,
    FPS,
    HEIGHT,
    WIDTH,
    DriverSpec,
    HeadRenderer,
    simulate_lighting,
)

__all__ = [
    "DETECTABLE_PITCH",
    "DETECTABLE_YAW",
    "DriverSpec",
    "FPS",
    "FaceModel",
    "GlancePlan",
    "HEIGHT",
    "HeadRenderer",
    "Identity",
    "RenderedDrive",
    "Strategy",
    "TRUTH_COLUMNS",
    "VEHICLES",
    "VIDEO_BITRATE",
    "WIDTH",
    "build_face_model",
    "glance_plan",
    "glance_sequence",
    "open_drive_writer",
    "plan_population",
    "render_drive",
    "render_population",
    "simulate_lighting",
    "simulate_motion",
    "source_photos",
    "usable_face_models",
]

TRUTH_COLUMNS = {
    "frame": "0-based frame index",
    "timestamp_s": "frame / fps",
    "head_yaw": "head yaw from looking at the road, degrees, + = driver's right",
    "head_pitch": "head pitch, degrees, + = up",
    "head_roll": "head roll, degrees",
    "eye_yaw": "eye-in-head yaw, degrees",
    "eye_pitch": "eye-in-head pitch, degrees",
    "face_yaw_to_camera": "head yaw relative to the camera's axis, degrees",
    "face_pitch_to_camera": "head pitch relative to the camera's axis, degrees",
    "x0 ... y67": "rendered landmark positions, pixels (the lids follow blinks and the eyes up and down)",
    "right_pupil_x, right_pupil_y, left_pupil_x, left_pupil_y": "rendered pupil centres, pixels",
    "eye_openness": "lid opening, 1 = open, 0 = shut",
    "lens_reflection": "the driver's glasses reflect over both eyes (pupils invisible)",
    "label": "glance label (11 labels)",
    "region": "the paper's gaze region (6), null for uncodable / other",
    "light": "normal, dark (bridge), glare (low sun) or reflection (on the driver's glasses)",
    "detectable": "the face should be found: |yaw| <= 30, |pitch| <= 25 to the camera, normal light",
}


def plan_population(n: int, seed: int, photos: list[str]) -> list[DriverSpec]:
    """``n`` drivers whose owlness spreads evenly from lizard to owl, in shuffled order.

    Parameters
    ----------
    n : int
    seed : int
        The population seed; every driver's own seed derives from it.
    photos : list of str
        Source photo names, assigned round-robin.
    """
    rng = np.random.default_rng(seed)
    owlness = np.clip((np.arange(n) + rng.uniform(0.2, 0.8, n)) / n, 0.02, 0.98)
    rng.shuffle(owlness)
    specs = []
    for i in range(n):
        driver_rng = np.random.default_rng([seed, i])
        specs.append(
            DriverSpec(
                driver_id=f"d{i + 1:03d}",
                vehicle=str(driver_rng.choice(sorted(VEHICLES))),
                seed=int(seed * 1000 + i),
                photo=photos[i % len(photos)],
                strategy=Strategy(
                    owlness=round(float(owlness[i]), 3),
                    eye_aperture=round(float(driver_rng.uniform(0.8, 1.1)), 3),
                ),
                identity=Identity.draw(driver_rng),
                glasses=bool(driver_rng.random() < 0.25),
                seat_mm=tuple(round(float(v), 1) for v in driver_rng.uniform([-45, -55, -50], [45, 5, 60])),
            )
        )
    return specs


#: The sample drives' video bit rate, bits/s: about 18 MB a minute at 800x600 and 30 fps.
#: OpenCV's own default for mp4v, width x height x fps (14.4 Mbit/s, about 100 MB a minute), goes
#: mostly on the rendered sensor noise; at this rate the encoder drops the noise and keeps the scene,
#: and the vision path finds the same faces and pupils (``benchmarks/drive_codec.py``).
VIDEO_BITRATE = 2_400_000


def open_drive_writer(path: str | Path, bitrate: int | None = VIDEO_BITRATE) -> cv2.VideoWriter:
    """A grayscale MPEG-4 Part 2 ("mp4v") writer at the sample drives' size and frame rate.

    mp4v is the encoder of OpenCV's wheel that keeps up with rendering: the wheel's FFmpeg has no
    H.264 encoder, and its VP8 and VP9 (libvpx) encode 800x600 at 3-5 frames/s against
    rendering's ~45, while at a set bit rate mp4v encodes and decodes faster than rendering.

    Parameters
    ----------
    path : str or Path
        An ``.mp4`` file.
    bitrate : int or None, default :data:`VIDEO_BITRATE`
        Bits per second; ``None`` leaves OpenCV's default.

    Raises
    ------
    OSError
        If OpenCV cannot open the file for writing.
    """
    params = [cv2.VIDEOWRITER_PROP_IS_COLOR, 0]
    if bitrate is not None:
        params += [cv2.VIDEOWRITER_PROP_BITRATE, int(bitrate)]
    fourcc = cv2.VideoWriter_fourcc(*"mp4v")
    writer = cv2.VideoWriter(str(path), cv2.CAP_FFMPEG, fourcc, FPS, (WIDTH, HEIGHT), params)
    if not writer.isOpened():
        raise OSError(f"{path}: OpenCV cannot write an mp4v video there")
    return writer


@dataclass(frozen=True)
class RenderedDrive:
    path: Path
    frames: int
    seconds_spent: float


def render_drive(
    spec: DriverSpec,
    model: FaceModel,
    seconds: float,
    out: str | Path,
    on_frames: Callable[[int], None] | None = None,
    scheme: CodingScheme = DEFAULT_SCHEME,
) -> RenderedDrive:
    """Render one drive folder ``out/<driver_id>`` (written to a temporary folder, then renamed,
    so a half-rendered drive never appears where the pipeline looks); its glances are coded in
    ``scheme`` (default the paper's), toward its directions."""
    import time

    start = time.perf_counter()
    out = Path(out)
    final = out / spec.driver_id
    tmp = out / f".{spec.driver_id}.rendering"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    rng = np.random.default_rng(spec.seed)
    n = int(round(seconds * FPS))
    light = simulate_lighting(rng, n, FPS)
    plan = glance_plan(scheme)
    glances = glance_sequence(rng, seconds, clear=light.clear(spec.glasses), fps=FPS, plan=plan)
    motion = simulate_motion(
        rng, glances, spec.strategy, spec.vehicle, n, FPS, squint=light.glare > 0, plan=plan
    )
    renderer = HeadRenderer(model, spec)

    landmarks = np.zeros((n, N_LANDMARKS, 2))
    pupils = np.zeros((n, 2, 2))
    reflection = np.zeros(n, bool)
    writer = open_drive_writer(tmp / "video.mp4")
    try:
        for i in range(n):
            frame, truth = renderer.render(i, motion, light)
            writer.write(frame)
            landmarks[i] = truth["landmarks"]
            pupils[i] = truth["right_pupil"], truth["left_pupil"]
            reflection[i] = truth["reflection"]
            if on_frames is not None and (i + 1) % 30 == 0:
                on_frames(30)
    finally:
        writer.release()
    if on_frames is not None and n % 30:
        on_frames(n % 30)

    cam = VEHICLES[spec.vehicle]["camera"]
    face_yaw = motion.head_yaw + cam["yaw_deg"]
    face_pitch = motion.head_pitch + cam["pitch_deg"]
    condition = np.where((light.condition == "normal") & reflection, "reflection", light.condition)
    columns = {
        "frame": np.arange(n),
        "timestamp_s": np.arange(n) / FPS,
        "head_yaw": motion.head_yaw,
        "head_pitch": motion.head_pitch,
        "head_roll": motion.head_roll,
        "eye_yaw": motion.eye_yaw,
        "eye_pitch": motion.eye_pitch,
        "face_yaw_to_camera": face_yaw,
        "face_pitch_to_camera": face_pitch,
    }
    for k in range(N_LANDMARKS):
        columns[f"x{k}"], columns[f"y{k}"] = landmarks[:, k, 0], landmarks[:, k, 1]
    columns |= {
        "right_pupil_x": pupils[:, 0, 0],
        "right_pupil_y": pupils[:, 0, 1],
        "left_pupil_x": pupils[:, 1, 0],
        "left_pupil_y": pupils[:, 1, 1],
        "eye_openness": motion.openness,
        "lens_reflection": reflection,
        "label": motion.label.astype(str),
        "region": region_of(motion.label, scheme.region_of_label),
        "light": condition,
        "detectable": (np.abs(face_yaw) <= DETECTABLE_YAW)
        & (np.abs(face_pitch) <= DETECTABLE_PITCH)
        & (condition == "normal"),
    }
    pq.write_table(pa.table(columns), tmp / "truth.parquet")
    write_glances(tmp / "glances.csv", glances)
    meta = spec.as_dict() | {"seconds": seconds, "fps": FPS, "frames": n, "width": WIDTH, "height": HEIGHT}
    if not is_default(scheme):  # the paper's drives keep the drive.json they always had
        meta["scheme"] = scheme.as_dict()
    (tmp / "drive.json").write_text(json.dumps(meta, indent=2) + "\n")
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    return RenderedDrive(final, n, time.perf_counter() - start)


_MODELS: dict[str, FaceModel] = {}


def _render_worker(
    spec: DriverSpec, seconds: float, out: str, faces_dir: str | None, scheme: CodingScheme
) -> RenderedDrive:
    # Build each source face model once per worker process.
    if spec.photo not in _MODELS:
        for name, gray in source_photos(faces_dir):
            if name == spec.photo:
                _MODELS[name] = build_face_model(gray, name)
    return render_drive(spec, _MODELS[spec.photo], seconds, out, scheme=scheme)


def render_population(
    drivers: int,
    seconds: float,
    seed: int,
    out: str | Path,
    faces_dir: str | Path | None = None,
    jobs: int | None = None,
    progress: bool = True,
    on_refused: Callable[[str, str], None] | None = None,
    scheme: CodingScheme = DEFAULT_SCHEME,
) -> list[RenderedDrive]:
    """Render ``drivers`` drive folders under ``out``, ``jobs`` drivers at a time.

    The same ``seed`` gives the same truth and the same frames, whatever ``jobs`` is. A photo of
    ``faces_dir`` that cannot serve as a source face is left out and passed, with the reason, to
    ``on_refused(name, reason)``; SourcePhotoError when none can. The glances are coded in
    ``scheme`` (default the paper's); the same seed gives the same drivers (faces, owlness,
    vehicles) under any scheme.
    """
    from tqdm import tqdm

    # Built here first, in the parent, so unusable photos are known before any worker starts.
    models, refused = usable_face_models(source_photos(faces_dir))
    for name, reason in refused.items():
        if on_refused is not None:
            on_refused(name, reason)
    if not models:
        reasons = "; ".join(f"{name}: {reason}" for name, reason in refused.items())
        raise SourcePhotoError(f"{faces_dir}: no photo can serve as a source face ({reasons})")
    specs = plan_population(drivers, seed, list(models))
    jobs = max(1, min(jobs or os.cpu_count() or 1, drivers))
    total = drivers * int(round(seconds * FPS))
    done = []
    with tqdm(total=total, unit="frame", desc="rendering drives", disable=not progress) as bar:
        if jobs == 1:
            for spec in specs:
                done.append(render_drive(spec, models[spec.photo], seconds, out, bar.update, scheme))
        else:
            faces = None if faces_dir is None else str(faces_dir)
            with ProcessPoolExecutor(jobs) as pool:
                futures = [pool.submit(_render_worker, s, seconds, str(out), faces, scheme) for s in specs]
                for f in as_completed(futures):
                    drive = f.result()
                    bar.update(drive.frames)
                    done.append(drive)
    return sorted(done, key=lambda d: d.path.name)
