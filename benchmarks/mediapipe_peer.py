"""The peer: MediaPipe Face Mesh itself (legacy solution of ``mediapipe==0.10.21``), run in its own
virtual environment, writing what it finds to ``.npz`` files the project's benchmarks read.

``mediapipe==0.10.21`` needs numpy < 2 and opencv-contrib-python, so it cannot live in the
project's environment. This script imports only mediapipe, numpy, cv2 and the standard library,
never ``gaze_pipeline``, and runs under the side venv's Python (mediapipe is imported when a mode
runs, so ``--help`` answers under any Python, and the project's venv gets a one-line error)::

    python3.11 -m venv /work/mpvenv
    /work/mpvenv/bin/pip install mediapipe==0.10.21

    /work/mpvenv/bin/python benchmarks/mediapipe_peer.py video  --out DIR CLIP [CLIP ...]
    /work/mpvenv/bin/python benchmarks/mediapipe_peer.py images --out FILE.npz IMAGE [IMAGE ...]

The project's benchmarks (running in the project's venv) take the side venv's interpreter as
``--mediapipe-python /work/mpvenv/bin/python`` and call this script with :mod:`subprocess`::

    subprocess.run([mediapipe_python, "benchmarks/mediapipe_peer.py", "video", "--out", str(out),
                    *map(str, clips)], check=True)

then read ``out / f"{clip.stem}.npz"`` with numpy.

Modes
-----
``video``
    For each clip, ``mp.solutions.face_mesh.FaceMesh(static_image_mode=False, max_num_faces=1,
    refine_landmarks=True, min_detection_confidence=0.5, min_tracking_confidence=0.5)`` on every
    frame (tracking mode: the detector runs only when tracking is lost), frames decoded with
    OpenCV and converted BGR -> RGB. Writes ``<out>/<clip stem>.npz`` with

    - ``box``: (n, 4) float64, left, top, right, bottom in pixels, the extent of the 468 face
      points (the 10 iris points excluded); NaN on a frame without a face;
    - ``mesh``: (n, 478, 2) float32, the 468 face points then the 10 iris points, x, y in pixels
      (MediaPipe's normalised coordinates times the frame's width and height); NaN without a face;
    - ``iris``: (n, 2, 2) float32, the iris centres x, y in pixels, the PERSON'S RIGHT eye first
      (the image's left one in a non-mirrored frame), then the person's left eye; NaN without a
      face. MediaPipe's refined landmark 468 is the centre of the iris between the person's right
      eye corners (mesh vertices 33, 133) and 473 the one between the left eye's (362, 263), so
      ``iris = mesh[:, [468, 473]]``; ``images`` mode checks this on every photo (see below);
    - ``frames_per_second``: scalar, frames over the wall time of decode + mesh (the
      ``FaceMesh`` set-up excluded), as ``extract_video`` times the project's paths;
    - ``cpu_frames_per_second``: scalar, frames per second of this process's CPU time (all its
      threads) over the same loop: less at the mercy of other work on a shared machine, but
      MediaPipe runs several threads, so it is not wall-clock speed;
    - ``frames``: scalar, the number of frames decoded.

    Prints the machine's load average, then one line per clip: frames, the share with a face,
    frames/s, frames per CPU-second. The machine's other load makes frames/s noisy: compare paths
    measured in the same run.
``images``
    For each image (in the order given), ``FaceMesh(static_image_mode=True, max_num_faces=1,
    refine_landmarks=True, min_detection_confidence=0.5)``, a fresh detection per image. Writes one
    ``.npz`` with ``mesh`` (n, 478, 2) float32 pixels (NaN where no face is found), ``found`` (n,)
    bool and ``paths`` (n,) str, the paths as given. Prints one line per image, with the iris
    check: whether landmark 468 lies nearer the midpoint of vertices 33/133 than of 362/263, and
    whether vertex 33 lies left of 263 in the image (the person's right eye, in a photo that is not
    mirrored).
"""

import argparse
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

#: The 468 face points of the canonical mesh; with ``refine_landmarks`` 10 iris points follow.
N_FACE_POINTS = 468
N_REFINED_POINTS = 478
#: Iris centres in the refined landmarks: the person's right eye's, then the left eye's.
IRIS_CENTRES = (468, 473)
#: Eye corners of the canonical mesh: the person's right eye (outer, inner), then the left eye's.
RIGHT_EYE_CORNERS = (33, 133)
LEFT_EYE_CORNERS = (362, 263)


def _face_mesh(**options):
    """``mp.solutions.face_mesh.FaceMesh(**options)``; mediapipe is imported here, so that
    ``--help`` answers under any Python."""
    try:
        import mediapipe as mp
    except ImportError as err:
        raise SystemExit(
            f"{sys.executable} has no mediapipe ({err}); run this script with the side venv's Python, "
            "made with: python3.11 -m venv /work/mpvenv && /work/mpvenv/bin/pip install mediapipe==0.10.21"
        ) from err
    return mp.solutions.face_mesh.FaceMesh(**options)


def _points(landmarks, width: int, height: int) -> np.ndarray:
    """MediaPipe's normalised landmarks as (478, 2) float32 pixel coordinates."""
    xy = np.array([(p.x, p.y) for p in landmarks.landmark], dtype=np.float32)
    if xy.shape[0] != N_REFINED_POINTS:
        raise RuntimeError(f"expected {N_REFINED_POINTS} refined landmarks, got {xy.shape[0]}")
    return xy * np.array([width, height], dtype=np.float32)


def _iris_is_right_eye_first(mesh: np.ndarray) -> bool:
    """Whether landmark 468 lies nearer the person's right eye (vertices 33/133) than 473 does."""
    right = mesh[list(RIGHT_EYE_CORNERS)].mean(axis=0)
    left = mesh[list(LEFT_EYE_CORNERS)].mean(axis=0)
    a, b = mesh[IRIS_CENTRES[0]], mesh[IRIS_CENTRES[1]]
    return np.hypot(*(a - right)) + np.hypot(*(b - left)) < np.hypot(*(a - left)) + np.hypot(*(b - right))


def run_video(path: Path, out: Path) -> dict:
    """Face Mesh in tracking mode over every frame of one clip; writes ``out/<stem>.npz``."""
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise SystemExit(f"{path}: OpenCV cannot open this video")
    boxes, meshes = [], []
    nan_mesh = np.full((N_REFINED_POINTS, 2), np.nan, dtype=np.float32)
    with _face_mesh(
        static_image_mode=False,
        max_num_faces=1,
        refine_landmarks=True,
        min_detection_confidence=0.5,
        min_tracking_confidence=0.5,
    ) as face_mesh:
        start, start_cpu = time.perf_counter(), time.process_time()
        while True:
            ok, bgr = capture.read()
            if not ok:
                break
            height, width = bgr.shape[:2]
            result = face_mesh.process(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
            if result.multi_face_landmarks:
                mesh = _points(result.multi_face_landmarks[0], width, height)
                face = mesh[:N_FACE_POINTS]
                boxes.append([*face.min(axis=0), *face.max(axis=0)])
                meshes.append(mesh)
            else:
                boxes.append([np.nan] * 4)
                meshes.append(nan_mesh)
        seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - start_cpu
    capture.release()
    n = len(meshes)
    if n == 0:
        raise SystemExit(f"{path}: no frame decodes")
    mesh = np.stack(meshes)
    box = np.asarray(boxes, dtype=np.float64)
    fps = n / seconds
    np.savez(
        out / f"{path.stem}.npz",
        box=box,
        mesh=mesh,
        iris=mesh[:, list(IRIS_CENTRES)],
        frames_per_second=np.float64(fps),
        cpu_frames_per_second=np.float64(n / cpu_seconds),
        frames=np.int64(n),
    )
    found = np.isfinite(box[:, 0])
    return {"clip": path.stem, "frames": n, "face": float(found.mean()), "fps": fps, "cpu_s": cpu_seconds}


def run_images(paths: list[Path], out: Path) -> None:
    """Face Mesh in still-image mode on each photo; writes one ``.npz``."""
    meshes, found = [], []
    with _face_mesh(
        static_image_mode=True, max_num_faces=1, refine_landmarks=True, min_detection_confidence=0.5
    ) as face_mesh:
        for path in paths:
            bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if bgr is None:
                raise SystemExit(f"{path}: not an image OpenCV can read")
            height, width = bgr.shape[:2]
            result = face_mesh.process(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
            if result.multi_face_landmarks:
                mesh = _points(result.multi_face_landmarks[0], width, height)
                iris = "468 by 33/133" if _iris_is_right_eye_first(mesh) else "468 by 362/263 (!)"
                side = "33 image-left" if mesh[33, 0] < mesh[263, 0] else "33 image-right (!)"
                print(f"{path}: face ({iris}, {side})")
            else:
                mesh = np.full((N_REFINED_POINTS, 2), np.nan, dtype=np.float32)
                print(f"{path}: no face")
            meshes.append(mesh)
            found.append(bool(result.multi_face_landmarks))
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(out, mesh=np.stack(meshes), found=np.array(found), paths=np.array([str(p) for p in paths]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="MediaPipe Face Mesh (mediapipe==0.10.21, legacy solution) as the peer of the "
        "project's vision paths. Run it with a Python that has mediapipe, e.g. /work/mpvenv/bin/python.",
    )
    modes = parser.add_subparsers(dest="mode", required=True)
    video = modes.add_parser("video", help="tracking mode on every frame of each clip; one .npz per clip")
    video.add_argument("--out", type=Path, required=True, help="folder for <clip stem>.npz")
    video.add_argument("clips", type=Path, nargs="+")
    images = modes.add_parser("images", help="still-image mode on each photo; one .npz for all")
    images.add_argument("--out", type=Path, required=True, help="the .npz file to write")
    images.add_argument("images", type=Path, nargs="+")
    args = parser.parse_args(argv)

    if args.mode == "images":
        run_images(args.images, args.out)
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    # frames/s depend on what else the machine runs: say how busy it was
    print("load average (1, 5, 15 min) at start: " + ", ".join(f"{v:.1f}" for v in os.getloadavg()))
    print(f"{'clip':<40} {'frames':>7} {'face':>7} {'frames/s':>9} {'per CPU-s':>9}")
    total_frames, total_seconds, total_cpu, total_face = 0, 0.0, 0.0, 0.0
    for clip in args.clips:
        row = run_video(clip, args.out)
        print(
            f"{row['clip']:<40} {row['frames']:>7} {row['face']:>7.1%} {row['fps']:>9.1f} "
            f"{row['frames'] / row['cpu_s']:>9.1f}",
            flush=True,
        )
        total_frames += row["frames"]
        total_seconds += row["frames"] / row["fps"]
        total_cpu += row["cpu_s"]
        total_face += row["face"] * row["frames"]
    if len(args.clips) > 1:
        print(
            f"{'overall':<40} {total_frames:>7} {total_face / total_frames:>7.1%} "
            f"{total_frames / total_seconds:>9.1f} {total_frames / total_cpu:>9.1f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
