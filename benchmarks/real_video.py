"""Face finding, pupils and speed of the vision paths on real driver video, against the naive path.

    python benchmarks/real_video.py [--videos DIR] [--clips NAME,...] [--out DIR] [--sunglasses NAME,...]
        [--mediapipe-python PATH]

The naive path is full-frame dlib HOG (upsample 0, dlib's threshold 0) on every frame with the
68-point fit and both pupils, ``VisionPath(FaceDetector(threshold=0.0), follow=False)``. Beside it,
in this process one after the other on each clip of ``--videos`` (default
``../shared/realdata/driver_video``, whose README describes the clips), through ``extract_video``:

- ``tracker``: the dlib front end's video path, ``VisionPath()`` (issue 24's HOG tracker);
- ``mesh``: the face-mesh front end, ``MeshPath()`` (issue 45);
- ``mediapipe``: the peer, MediaPipe Face Mesh itself, when ``--mediapipe-python`` names the
  Python of a virtual environment with ``mediapipe==0.10.21`` (``benchmarks/mediapipe_peer.py``
  runs there, in the same run, and its iris centres count as both pupils on every face frame).

Per clip and overall it prints:

- naive's face rate (share of frames where the naive path finds a face);
- found: the share of naive's frames where the project finds a face; same face: where its box
  has IoU >= 0.3 with naive's (the largest face; ``--iou``);
- extra: frames where the project reports a face naive does not, and how many of them lie within
  a face width of the nearest face naive found (on the driver, not elsewhere in the cabin);
- both pupils found, over the frames with a face, for each path;
- frames/s of both paths (decode and steps 1-3, as ``extract_video`` measures it) and their ratio,
  and the ratio of their frames per CPU-second (``cpu``: the same on a machine busy with other work).

Contact sheets (PNG) go to ``--out`` (default ``data/benchmarks/real_video``), per clip:
``<clip>_extra.png`` (the project's faces that naive does not report: look at them, they should
all be the driver), ``<clip>_missed.png`` (naive's faces the project does not find on the same
face) and ``<clip>_pupils.png`` (both eyes of frames spread over the clip, the pupils as red
crosses, the reason where a pupil is not found). The sheets of a path other than
``tracker`` carry its name (``<clip>_mesh_extra.png``: the frames only the mesh finds a face in).
Tables at the end check the targets of issue 24 for ``tracker`` (the same face on >= 99 % of naive's
frames on each clip and overall; >= 4x naive's frames/s overall; both pupils on >= 85 % of the frames
with a face, the ``--sunglasses`` clips aside) and of issue 45 for ``mesh`` (a face on >= 99 % of
every clip's frames; the same face on >= 99 % of naive's; >= 6x naive's frames/s overall; both pupils
on >= 95 % of the face frames of the clips with clear eyes and on <= 10 % behind sunglasses). A run
over the four shared clips takes about 4 minutes on 2 cores.
"""

import argparse
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from gaze_pipeline.markup import N_LANDMARKS
from gaze_pipeline.vision.draw import contact_sheet, draw_landmarks, label
from gaze_pipeline.vision.extract import FrameResult, VisionPath, extract_video
from gaze_pipeline.vision.face import FaceBox, FaceDetector
from gaze_pipeline.vision.mesh import MeshPath
from gaze_pipeline.vision.mesh_markup import IBUG68_FROM_MESH
from gaze_pipeline.vision.pupil import Pupil
from gaze_pipeline.vision.video import read_frames
from gaze_pipeline.warehouse.drives import VIDEO_SUFFIXES

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_VIDEOS = ROOT / ".." / "shared" / "realdata" / "driver_video"
#: The shared clip whose driver wears dark sunglasses throughout (its README).
DEFAULT_SUNGLASSES = ("dash_11-FemaleGlasses",)
SHEET_TILES = 24


@dataclass(frozen=True)
class Run:
    """One path over one clip.

    Attributes
    ----------
    box : ndarray of shape (n, 4), float
        Face box ``left, top, right, bottom`` per frame, pixels; NaN without a face.
    landmarks : ndarray of shape (n, 68, 2), pixels; NaN without a face
    pupil_xy : ndarray of shape (n, 2, 2)
        Per eye (person's right, left), the pupil centre; NaN when not found.
    pupil_found : ndarray of shape (n, 2), bool
    pupil_reason : ndarray of shape (n, 2), object
    frames_per_second : float
    cpu_frames_per_second : float
        Frames per second of this process's CPU time: what the path costs, whatever else the machine
        is running (wall-clock frames/s follow the machine's load).
    """

    box: np.ndarray
    landmarks: np.ndarray
    pupil_xy: np.ndarray
    pupil_found: np.ndarray
    pupil_reason: np.ndarray
    frames_per_second: float
    cpu_frames_per_second: float

    @property
    def face(self) -> np.ndarray:
        return ~np.isnan(self.box[:, 0])

    def result(self, i: int) -> FrameResult:
        """Frame ``i`` as the vision path's :class:`FrameResult`, for drawing."""
        if not self.face[i]:
            missing = Pupil.missing("no_face")
            return FrameResult(None, None, missing, missing)
        pupils = [
            Pupil(*self.pupil_xy[i, e], True, None)
            if self.pupil_found[i, e]
            else Pupil.missing(self.pupil_reason[i, e] or "no_blob")
            for e in range(2)
        ]
        return FrameResult(FaceBox(*self.box[i], score=0.0), self.landmarks[i], *pupils)


def run_path(video: Path, vision: VisionPath) -> Run:
    cpu = time.process_time()
    tables = extract_video(video, vision=vision, progress=False)
    cpu = time.process_time() - cpu
    lm, pupils = tables.landmarks, tables.pupils
    xy = np.stack(
        [
            lm[[f"x{i}" for i in range(N_LANDMARKS)]].to_numpy(),
            lm[[f"y{i}" for i in range(N_LANDMARKS)]].to_numpy(),
        ],
        axis=2,
    )
    eyes = ("right", "left")
    return Run(
        box=lm[["face_left", "face_top", "face_right", "face_bottom"]].to_numpy(float),
        landmarks=xy,
        pupil_xy=np.stack([pupils[[f"{e}_x", f"{e}_y"]].to_numpy(float) for e in eyes], axis=1),
        pupil_found=np.stack([pupils[f"{e}_found"].to_numpy(bool) for e in eyes], axis=1),
        pupil_reason=np.stack([pupils[f"{e}_reason"].to_numpy(object) for e in eyes], axis=1),
        frames_per_second=tables.frames_per_second,
        cpu_frames_per_second=len(lm) / max(cpu, 1e-9),
    )


def read_peer(npz: Path) -> Run:
    """MediaPipe's run over a clip (``benchmarks/mediapipe_peer.py video``), as a :class:`Run`: its
    68 points from the mesh by the project's map, its iris centres as pupils wherever it has a face."""
    peer = np.load(npz)
    face = ~np.isnan(peer["box"][:, 0])
    found = np.repeat(face[:, None], 2, axis=1)
    return Run(
        box=peer["box"].astype(float),
        landmarks=peer["mesh"][:, IBUG68_FROM_MESH].astype(float),
        pupil_xy=peer["iris"].astype(float),
        pupil_found=found,
        pupil_reason=np.where(found, None, "no_face").astype(object),
        frames_per_second=float(peer["frames_per_second"]),
        cpu_frames_per_second=float(peer["cpu_frames_per_second"]),
    )


def run_peer(python: str, videos: list[Path]) -> dict[str, Run]:
    """MediaPipe over ``videos`` in its own environment, now: clip stem -> Run."""
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(__file__).with_name("mediapipe_peer.py")
        subprocess.run([python, str(script), "video", "--out", tmp, *map(str, videos)], check=True)
        return {v.stem: read_peer(Path(tmp) / f"{v.stem}.npz") for v in videos}


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of boxes row by row, shape (n,); 0 where either is NaN."""
    x0, y0 = np.maximum(a[:, 0], b[:, 0]), np.maximum(a[:, 1], b[:, 1])
    x1, y1 = np.minimum(a[:, 2], b[:, 2]), np.minimum(a[:, 3], b[:, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area = lambda r: (r[:, 2] - r[:, 0]) * (r[:, 3] - r[:, 1])  # noqa: E731
    union = area(a) + area(b) - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.nan_to_num(inter / union)


def near_naive(naive: Run, project: Run, frames: np.ndarray) -> np.ndarray:
    """For each of ``frames``, whether the project's face centre lies within one face width of the
    face naive found on the nearest frame where it found one (False when naive never found one)."""
    found = np.flatnonzero(naive.face)
    if len(found) == 0:
        return np.zeros(len(frames), bool)
    nearest = found[np.abs(found[None, :] - frames[:, None]).argmin(axis=1)]
    centre = lambda r: np.stack([(r[:, 0] + r[:, 2]) / 2, (r[:, 1] + r[:, 3]) / 2], axis=1)  # noqa: E731
    ref = naive.box[nearest]
    distance = np.linalg.norm(centre(project.box[frames]) - centre(ref), axis=1)
    return distance <= ref[:, 2] - ref[:, 0]


@dataclass(frozen=True)
class Score:
    frames: int
    naive_faces: int
    found: int
    same: int
    extra: np.ndarray
    extra_near: int
    missed: np.ndarray
    naive_pupils: int
    project_faces: int
    project_pupils: int
    project_any_pupil: int
    naive_fps: float
    project_fps: float
    naive_cpu_fps: float
    project_cpu_fps: float


def score(naive: Run, project: Run, iou: float) -> Score:
    same = naive.face & project.face & (box_iou(naive.box, project.box) >= iou)
    extra = np.flatnonzero(project.face & ~naive.face)
    return Score(
        frames=len(naive.face),
        naive_faces=int(naive.face.sum()),
        found=int((naive.face & project.face).sum()),
        same=int(same.sum()),
        extra=extra,
        extra_near=int(near_naive(naive, project, extra).sum()),
        missed=np.flatnonzero(naive.face & ~same),
        naive_pupils=int((naive.face & naive.pupil_found.all(axis=1)).sum()),
        project_faces=int(project.face.sum()),
        project_pupils=int((project.face & project.pupil_found.all(axis=1)).sum()),
        project_any_pupil=int((project.face & project.pupil_found.any(axis=1)).sum()),
        naive_fps=naive.frames_per_second,
        project_fps=project.frames_per_second,
        naive_cpu_fps=naive.cpu_frames_per_second,
        project_cpu_fps=project.cpu_frames_per_second,
    )


def _share(num: int, den: int) -> str:
    return f"{num / den:6.1%}" if den else "   n/a"


def _spread(indices: np.ndarray, k: int = SHEET_TILES) -> list[int]:
    if len(indices) <= k:
        return [int(i) for i in indices]
    return [int(indices[j]) for j in np.linspace(0, len(indices) - 1, k).round().astype(int)]


def _crop(image: np.ndarray, box: np.ndarray, margin: float) -> tuple[np.ndarray, tuple[int, int]]:
    w, h = box[2] - box[0], box[3] - box[1]
    x0, y0 = int(max(0, box[0] - margin * w)), int(max(0, box[1] - margin * h))
    x1, y1 = int(min(image.shape[1], box[2] + margin * w)), int(min(image.shape[0], box[3] + margin * h))
    return image[y0:y1, x0:x1], (x0, y0)


def face_tile(image: np.ndarray, i: int, naive: Run, project: Run) -> np.ndarray:
    """The frame around the face(s): the project's box, landmarks and pupils, naive's box in red."""
    boxes = [r.box[i] for r in (project, naive) if r.face[i]]
    union = np.array([min(b[0] for b in boxes), min(b[1] for b in boxes), max(b[2] for b in boxes)])
    union = np.append(union, max(b[3] for b in boxes))
    crop, origin = _crop(image, union, 0.4)
    scale = 240 / crop.shape[1]
    crop = cv2.resize(crop, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    tile = draw_landmarks(crop, project.result(i), origin, scale)
    if naive.face[i]:
        b = (naive.box[i] - np.tile(origin, 2)) * scale
        cv2.rectangle(tile, (int(b[0]), int(b[1])), (int(b[2]), int(b[3])), (40, 40, 230), 1)
    return label(tile, f"frame {i}")


def eyes_tile(image: np.ndarray, i: int, run: Run) -> np.ndarray:
    """Both eyes of frame ``i``, enlarged, with the eye landmarks and the pupils found."""
    eyes = run.landmarks[i, 36:48]
    centre, width = eyes.mean(axis=0), np.ptp(eyes[:, 0])
    # Both eyes and the brows and cheeks around them: the frame of a pair of sunglasses.
    half = np.array([0.7 * width, 0.3 * width])
    crop, origin = _crop(image, np.concatenate([centre - half, centre + half]), 0.0)
    if crop.size == 0:  # the eyes lie outside the frame
        return label(np.zeros((90, 300), np.uint8), f"frame {i}  eyes outside the frame")
    scale = 300 / max(crop.shape[1], 1)
    crop = cv2.resize(crop, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
    tile = draw_landmarks(crop, run.result(i), origin, scale)
    marks = [
        "ok" if run.pupil_found[i, e] else str(run.pupil_reason[i, e]) for e in range(2)
    ]  # person's right eye is on the image's left
    return label(tile, f"frame {i}  R:{marks[0]}  L:{marks[1]}")


def write_sheets(
    video: Path, out: Path, naive: Run, project: Run, result: Score, name: str = ""
) -> list[Path]:
    """The clip's three contact sheets of one path (``name`` goes into their file names); returns
    their paths."""
    wanted = {
        "extra": _spread(result.extra),
        "missed": _spread(result.missed),
        "pupils": _spread(np.flatnonzero(project.face), 18),
    }
    need = set().union(*wanted.values())
    images = {f.index: f.image for f in read_frames(video) if f.index in need}
    paths = []
    for kind, frames in wanted.items():
        if kind == "pupils":
            tiles = [eyes_tile(images[i], i, project) for i in frames]
            columns, width = 3, 300
        else:
            tiles = [face_tile(images[i], i, naive, project) for i in frames]
            columns, width = 6, 240
        path = out / f"{video.stem}{'_' + name if name else ''}_{kind}.png"
        if not cv2.imwrite(str(path), contact_sheet(tiles, columns, width)):
            raise OSError(f"{path}: could not write the contact sheet")
        paths.append(path)
    return paths


def print_row(name: str, s: Score) -> None:
    print(
        f"{name[:38]:38s} {s.frames:6d} {_share(s.naive_faces, s.frames)} {_share(s.found, s.naive_faces)} "
        f"{_share(s.same, s.naive_faces)} {len(s.extra):5d} {s.extra_near:5d} "
        f"{_share(s.naive_pupils, s.naive_faces)} {_share(s.project_pupils, s.project_faces)} "
        f"{s.naive_fps:7.1f} {s.project_fps:7.1f} {s.project_fps / s.naive_fps:5.2f}x "
        f"{_share(s.project_faces, s.frames)} {s.project_cpu_fps / s.naive_cpu_fps:5.2f}x"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--videos", type=Path, default=DEFAULT_VIDEOS, help="folder of clips (default: %(default)s)"
    )
    parser.add_argument("--clips", help="comma-separated clip names (file stems) to run; default every clip")
    parser.add_argument(
        "--out", type=Path, default=ROOT / "data" / "benchmarks" / "real_video", help="contact sheets go here"
    )
    parser.add_argument(
        "--sunglasses",
        default=",".join(DEFAULT_SUNGLASSES),
        help="clips whose driver's eyes cannot be seen, left out of the pupil target (default: %(default)s)",
    )
    parser.add_argument("--iou", type=float, default=0.3, help="IoU with naive's box for the same face (0.3)")
    parser.add_argument(
        "--profile-every",
        type=lambda text: (
            int(text) if int(text) >= 0 else parser.error(f"--profile-every {text}: must be >= 0")
        ),
        default=0,
        metavar="N",
        help="the tracker with dlib's CNN detector on every N-th frame HOG finds no face in "
        "(VisionPath(profile_every=N)); default 0, the default path",
    )
    parser.add_argument(
        "--mediapipe-python",
        metavar="PATH",
        help="the Python of a virtual environment with mediapipe==0.10.21, to run MediaPipe Face Mesh itself "
        "beside the project's paths in the same run (benchmarks/mediapipe_peer.py)",
    )
    args = parser.parse_args(argv)
    if not args.videos.is_dir():
        parser.error(f"{args.videos}: no such folder (the shared clips come with ../shared/realdata)")
    videos = sorted(p for p in args.videos.iterdir() if p.suffix.lower() in VIDEO_SUFFIXES)
    if args.clips:
        names = args.clips.split(",")
        unknown = sorted(set(names) - {v.stem for v in videos})
        if unknown:
            parser.error(f"no clip named {', '.join(unknown)} in {args.videos}")
        videos = [v for v in videos if v.stem in names]
    if not videos:
        parser.error(f"{args.videos}: no video ({', '.join(VIDEO_SUFFIXES)})")
    sunglasses = set(filter(None, args.sunglasses.split(",")))
    args.out.mkdir(parents=True, exist_ok=True)

    # dlib's own acceptance (threshold 0), whatever the project's detector defaults to.
    naive_path = VisionPath(FaceDetector(threshold=0.0), follow=False)
    paths = {"tracker": VisionPath(profile_every=args.profile_every), "mesh": MeshPath()}
    peer = run_peer(args.mediapipe_python, videos) if args.mediapipe_python else {}
    results: dict[str, dict[str, Score]] = {name: {} for name in [*paths, *(["mediapipe"] if peer else [])]}
    print(
        f"{'':38s} {'':6s} {'naive':>6s} {'of naive':>13s} {'':11s} {'pupils':>6s} {'path':>6s} "
        f"{'frames/s':>15s}"
    )
    print(
        f"{'clip / path':38s} {'frames':>6s} {'faces':>6s} {'found':>6s} {'same':>6s} {'extra':>5s} "
        f"{'near':>5s} {'naive':>6s} {'pupils':>6s} {'naive':>7s} {'path':>7s} {'ratio':>6s} {'faces':>6s} "
        f"{'cpu':>6s}",
        flush=True,
    )
    for video in videos:
        naive = run_path(video, naive_path)
        runs = {name: run_path(video, path) for name, path in paths.items()}
        if peer:
            runs["mediapipe"] = peer[video.stem]
        for name, run in runs.items():
            results[name][video.stem] = s = score(naive, run, args.iou)
            print_row(f"{video.stem} / {name}", s)
            sheets = write_sheets(video, args.out, naive, run, s, "" if name == "tracker" else name)
            print(f"{'':38s} sheets: {', '.join(str(p) for p in sheets)}", flush=True)
    totals = {name: overall(by_clip) for name, by_clip in results.items()}
    for name, total in totals.items():
        print_row(f"overall / {name}", total)

    print("\ntargets (issue 24: the HOG tracker)")
    report(targets(results["tracker"], totals["tracker"], sunglasses, face_floor=None, ratio=4, pupils=0.85))
    print("\ntargets (issue 45: the mesh front end)")
    report(
        targets(
            results["mesh"],
            totals["mesh"],
            sunglasses,
            face_floor=0.99,
            ratio=6,
            pupils=0.95,
            sunglasses_max=0.10,
        )
    )
    if peer:
        mesh, mp = totals["mesh"], totals["mediapipe"]
        print(
            f"\nmesh against MediaPipe itself, overall in this run: {mesh.project_fps / mp.project_fps:.2f}x "
            f"its frames/s, {mesh.project_cpu_fps / mp.project_cpu_fps:.2f}x its frames per CPU-second"
        )
    return 0


def overall(by_clip: dict[str, Score]) -> Score:
    """One path's clips added up (frames/s over all frames)."""
    scores = list(by_clip.values())
    frames = sum(s.frames for s in scores)
    return Score(
        frames=frames,
        naive_faces=sum(s.naive_faces for s in scores),
        found=sum(s.found for s in scores),
        same=sum(s.same for s in scores),
        extra=np.concatenate([s.extra for s in scores]),
        extra_near=sum(s.extra_near for s in scores),
        missed=np.concatenate([s.missed for s in scores]),
        naive_pupils=sum(s.naive_pupils for s in scores),
        project_faces=sum(s.project_faces for s in scores),
        project_pupils=sum(s.project_pupils for s in scores),
        project_any_pupil=sum(s.project_any_pupil for s in scores),
        naive_fps=frames / sum(s.frames / s.naive_fps for s in scores),
        project_fps=frames / sum(s.frames / s.project_fps for s in scores),
        naive_cpu_fps=frames / sum(s.frames / s.naive_cpu_fps for s in scores),
        project_cpu_fps=frames / sum(s.frames / s.project_cpu_fps for s in scores),
    )


def targets(
    results: dict[str, Score],
    total: Score,
    sunglasses: set[str],
    *,
    face_floor,
    ratio: float,
    pupils: float,
    sunglasses_max: float | None = None,
) -> list[tuple[str, bool, str]]:
    """(what, met, figure) for one path: faces, the same face as naive, speed, pupils; behind
    sunglasses the share with both pupils is checked against ``sunglasses_max`` (issue 45's), or
    printed where there is none (issue 24 had none)."""
    checks = []
    for name, s in results.items():
        if face_floor is not None:
            checks.append(
                (f"{name}: a face on >= {face_floor:.0%} of frames", s.project_faces >= face_floor * s.frames,
                 _share(s.project_faces, s.frames))
            )  # fmt: skip
        if s.naive_faces:
            checks.append(
                (f"{name}: same face >= 99% of naive's", s.same >= 0.99 * s.naive_faces,
                 _share(s.same, s.naive_faces))
            )  # fmt: skip
    if total.naive_faces:
        checks.append(
            ("overall: same face >= 99% of naive's", total.same >= 0.99 * total.naive_faces,
             _share(total.same, total.naive_faces))
        )  # fmt: skip
    speed = total.project_fps / total.naive_fps
    checks.append((f"overall: >= {ratio:g}x naive's frames/s", speed >= ratio, f"{speed:.2f}x"))
    cpu = total.project_cpu_fps / total.naive_cpu_fps
    checks.append((f"overall: >= {ratio:g}x naive's frames per CPU-second", cpu >= ratio, f"{cpu:.2f}x"))
    for name, s in results.items():
        if not s.project_faces:
            continue
        if name in sunglasses and sunglasses_max is None:
            print(
                f"  {name}: sunglasses, any pupil found on {_share(s.project_any_pupil, s.project_faces)} "
                "of the frames with a face (each is a reflection; look at the pupils sheet)"
            )
        elif name in sunglasses:
            what = f"{name} (sunglasses): both pupils on <= {sunglasses_max:.0%} of frames with a face"
            met = s.project_pupils <= sunglasses_max * s.project_faces
            checks.append((what, met, _share(s.project_pupils, s.project_faces)))
        else:
            checks.append(
                (f"{name}: both pupils >= {pupils:.0%} of frames with a face",
                 s.project_pupils >= pupils * s.project_faces, _share(s.project_pupils, s.project_faces))
            )  # fmt: skip
    return checks


def report(checks: list[tuple[str, bool, str]]) -> None:
    for what, ok, figure in checks:
        print(f"  {'met    ' if ok else 'NOT MET'} {what}: {figure}")


if __name__ == "__main__":
    sys.exit(main())
