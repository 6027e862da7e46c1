"""Eyes that cannot be seen, on the face-mesh path: both pupils per real clip, the visible eyes of
the shared photos, and lenses painted over them, for :mod:`gaze_pipeline.vision.eye_visibility`.

    python benchmarks/eye_visibility.py [--videos DIR] [--photos DIR ...] [--sunglasses NAME,...]
                                        [--min-lid-gap X] [--min-periocular X] [--quantile Q]

Every frame of each clip of ``--videos`` (default ``../shared/realdata/driver_video``, whose README
describes the clips) goes through the mesh path's steps as ``MeshPath`` runs them: the tracker's
468 points, the iris model on each eye, then the eye's test. The photos of ``--photos`` (default:
``pexels_pupils_dev`` (its annotated photos), ``faces68`` and ``ffhq_dlib68_sample`` of the shared
real data) are stills, every eye of which can be seen.

It prints:

- per clip: frames with a face; both pupils found over them, and each eye's share, for the test at
  ``--min-lid-gap`` and ``--min-periocular`` (defaults the library's), for the lid gap alone, and
  for the rule they replaced (inside-lid sclera/iris contrast >= 0.10), measured in the same run;
- the visible-eye pass rate on the photos, per eye and per photo (both eyes); then the same with
  both eyes behind a painted lens (:data:`LENSES`): synthetic negatives, which show the test's
  limits;
- the lid gap, the lids' skin over the nose tip's and the old contrast, quantiles per set: where
  visible eyes and lenses overlap;
- the lid gap's threshold, leave-one-set-out: the ``--quantile`` (default 1 %) of the lid gap of the
  visible eyes of the other sets (the clips not in ``--sunglasses``, and the photos; each set
  weighted alike), applied to the held-out set and to the sunglasses clips, which are never used
  to choose it; then the spread;
- the cost of the test per eye, microseconds of CPU time.

About 4 minutes on the four shared clips on 2 cores (run it with ``nice``).
"""

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from gaze_pipeline.vision.eye_visibility import (
    MIN_LID_GAP,
    MIN_PERIOCULAR,
    Iris,
    eye_visibility,
    skin_level,
)
from gaze_pipeline.vision.mesh import (
    LEFT_EYE_CONTOUR,
    LEFT_EYE_CORNERS,
    LEFT_EYE_SIX,
    RIGHT_EYE_CONTOUR,
    RIGHT_EYE_CORNERS,
    RIGHT_EYE_SIX,
    MeshTracker,
    fit_iris,
)
from gaze_pipeline.vision.video import read_frames
from gaze_pipeline.warehouse.drives import VIDEO_SUFFIXES

REALDATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "realdata"
DEFAULT_PHOTOS = [REALDATA / "pexels_pupils_dev", REALDATA / "faces68", REALDATA / "ffhq_dlib68_sample"]
DEFAULT_SUNGLASSES = ("dash_11-FemaleGlasses",)
PHOTO_SUFFIXES = {".jpeg", ".jpg", ".png", ".ppm"}
#: The person's right eye (image left), then the left eye, as ``MeshPath`` reads them.
EYES = (
    (RIGHT_EYE_CORNERS, RIGHT_EYE_SIX, RIGHT_EYE_CONTOUR, False),
    (LEFT_EYE_CORNERS, LEFT_EYE_SIX, LEFT_EYE_CONTOUR, True),
)
OLD_MIN_CONTRAST = 0.10


@dataclass
class EyeSet:
    """Per face frame (rows) and eye (columns: person's right, left) of one clip or photo set."""

    name: str
    frames: int
    lid_gap: np.ndarray  # (n, 2), NaN where closed or beyond the corners
    closed: np.ndarray  # (n, 2) bool
    contrast: np.ndarray  # (n, 2), the replaced rule's measure
    periocular: np.ndarray  # (n, 2), NaN where not measured
    seconds: float  # total CPU time in eye_visibility and skin_level


def sclera_iris_contrast(gray: np.ndarray, lids: np.ndarray, iris: Iris) -> float:
    """The replaced rule's measure, kept here to measure it beside the new one: mean grey level of
    the white of the eye (inside the mesh's lid contour, outside 1.2 iris radii) minus that of the
    iris (inside 0.8 radii), over the mean of the two; 0 where either part has no pixel."""
    x0, y0 = np.floor(lids.min(axis=0)).astype(int) - 1
    x1, y1 = np.ceil(lids.max(axis=0)).astype(int) + 2
    h, w = gray.shape[:2]
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if x1 - x0 < 3 or y1 - y0 < 2:
        return 0.0
    patch = gray[y0:y1, x0:x1]
    inside = np.zeros(patch.shape, np.uint8)
    cv2.fillPoly(inside, [np.round(lids - (x0, y0)).astype(np.int32)], 1)
    yy, xx = np.mgrid[y0:y1, x0:x1]
    r2 = (xx - iris.centre[0]) ** 2 + (yy - iris.centre[1]) ** 2
    in_iris = (r2 <= (0.8 * iris.radius) ** 2) & (inside > 0)
    in_white = (r2 >= (1.2 * iris.radius) ** 2) & (inside > 0)
    if in_iris.sum() < 2 or in_white.sum() < 2:
        return 0.0
    white, dark = float(patch[in_white].mean()), float(patch[in_iris].mean())
    return 2 * (white - dark) / max(white + dark, 1.0)


def measure_eyes(gray: np.ndarray, mesh: np.ndarray) -> tuple[list, float]:
    """Each eye's (lid gap, closed, old contrast, periocular ratio) on one frame, and the CPU time
    spent in the test (the machine's other work does not count)."""
    rgb = cv2.merge([gray, gray, gray])
    start = time.thread_time()
    skin = skin_level(gray, mesh)
    spent = time.thread_time() - start
    out = []
    for corners, six, contour, mirrored in EYES:
        iris = fit_iris(rgb, mesh[corners[0]], mesh[corners[1]], mirrored)
        points = mesh[list(six)]
        start = time.thread_time()
        seen = eye_visibility(gray, points, iris, skin=skin, min_lid_gap=-np.inf, min_periocular=-np.inf)
        spent += time.thread_time() - start
        closed = seen.reason == "closed"
        contrast = sclera_iris_contrast(gray, mesh[list(contour)], iris)
        out.append((seen.lid_gap, closed, contrast, seen.periocular))
    return out, spent


def _eye_set(name: str, frames: int, rows: list, seconds: float) -> EyeSet:
    arr = np.array(rows, dtype=float).reshape(-1, 2, 4)
    return EyeSet(name, frames, arr[..., 0], arr[..., 1] > 0, arr[..., 2], arr[..., 3], seconds)


def run_clip(path: Path, tracker: MeshTracker) -> EyeSet:
    tracker.reset()
    rows, spent, frames = [], 0.0, 0
    for frame in read_frames(path):
        frames += 1
        face = tracker(cv2.merge([frame.image] * 3))
        if face is not None:
            eyes, t = measure_eyes(frame.image, face.mesh)
            rows.append(eyes)
            spent += t
    return _eye_set(path.stem, frames, rows, spent)


def photo_files(folder: Path) -> list[Path]:
    """The photos under ``folder``, less those whose pupil CSV holds only zeros (in
    ``pexels_pupils_dev``, a photo nobody annotated: its eyes are not known to be visible)."""
    files = sorted(p for p in folder.rglob("*") if p.suffix.lower() in PHOTO_SUFFIXES)
    return [p for p in files if not _unannotated(p)]


def _unannotated(photo: Path) -> bool:
    csv = photo.with_suffix(".csv")
    return csv.is_file() and not np.loadtxt(csv, delimiter=",").any()


def run_photos(folder: Path, tracker: MeshTracker) -> tuple[EyeSet, dict[str, EyeSet]]:
    """The photos' eyes as they are, and behind each kind of :data:`LENSES` painted over both."""
    rows, spent, files = [], 0.0, photo_files(folder)
    painted = {kind: [] for kind in LENSES}
    rng = np.random.default_rng(0)
    for path in files:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        tracker.reset()
        face = tracker(cv2.merge([gray] * 3))
        if face is None:
            print(f"  {path.name}: no face found, left out", file=sys.stderr)
            continue
        eyes, t = measure_eyes(gray, face.mesh)
        rows.append(eyes)
        spent += t
        for kind in LENSES:
            painted[kind].append(measure_eyes(paint_lenses(gray, face.mesh, kind, rng), face.mesh)[0])
    lensed = {
        kind: _eye_set(f"{folder.name}, {kind} lens", len(files), r, 0.0) for kind, r in painted.items()
    }
    return _eye_set(folder.name, len(files), rows, spent), lensed


#: Painted lenses: what is seen through a lens is the eye times its transmission (5 %) plus what
#: its front reflects: nothing ("dark"), the scene (the photo itself turned upside down and
#: mirrored, "mirror"), or a bright band across the lens's upper part (a window, "band").
LENSES = ("dark", "mirror", "band")


def paint_lenses(gray: np.ndarray, mesh: np.ndarray, kind: str, rng: np.random.Generator) -> np.ndarray:
    """``gray`` with a lens of ``kind`` over each eye: an ellipse 2.2 x 1.5 eye widths, levelled on
    the eye line, with camera noise (sd 2 grey levels)."""
    out = gray.astype(np.float32)
    scene = out[::-1, ::-1]
    for corners, *_ in EYES:
        a, b = mesh[corners[0]], mesh[corners[1]]
        centre, width = (a + b) / 2, float(np.linalg.norm(b - a))
        angle = float(np.degrees(np.arctan2(b[1] - a[1], b[0] - a[0])))
        mask = np.zeros(gray.shape, np.uint8)
        cv2.ellipse(mask, ((float(centre[0]), float(centre[1])), (2.2 * width, 1.5 * width), angle), 1, -1)
        lens = 0.05 * out + 15.0
        if kind == "mirror":
            lens += 0.5 * scene
        elif kind == "band":
            rows = np.arange(gray.shape[0])[:, None] - centre[1]
            lens += np.where((rows > -0.65 * width) & (rows < -0.25 * width), 120.0, 0.0)
        out = np.where(mask > 0, lens, out)
    out += rng.normal(0.0, 2.0, out.shape)
    return np.clip(out, 0, 255).astype(np.uint8)


def seen(s: EyeSet, min_lid_gap: float, min_periocular: float = -np.inf) -> np.ndarray:
    """Eyes the test finds visible at these thresholds (as :func:`eye_visibility` decides)."""
    with np.errstate(invalid="ignore"):
        return ~s.closed & (s.lid_gap >= min_lid_gap) & ~(s.periocular < min_periocular)


def seen_before(s: EyeSet) -> np.ndarray:
    return ~s.closed & (s.contrast >= OLD_MIN_CONTRAST)


def weighted_quantile(sets: list[EyeSet], q: float) -> float:
    """The ``q`` quantile of the open eyes' lid gaps pooled over ``sets``, each set weighted alike
    (an eye beyond its corners, NaN, counts as the lowest)."""
    values, weights = [], []
    for s in sets:
        v = s.lid_gap[~s.closed]
        values.append(np.nan_to_num(v, nan=-np.inf))
        weights.append(np.full(v.size, 1.0 / max(v.size, 1)))
    v, w = np.concatenate(values), np.concatenate(weights)
    order = np.argsort(v)
    cum = np.cumsum(w[order]) / w.sum()
    return float(v[order][np.searchsorted(cum, q)])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--videos", type=Path, default=REALDATA / "driver_video", help="folder of clips")
    ap.add_argument("--photos", type=Path, nargs="*", default=DEFAULT_PHOTOS,
                    help="folders of photos whose eyes can all be seen")  # fmt: skip
    ap.add_argument("--sunglasses", default=",".join(DEFAULT_SUNGLASSES),
                    help="clips where no eye can be seen: never used to choose the threshold")  # fmt: skip
    ap.add_argument("--min-lid-gap", type=float, default=MIN_LID_GAP, help="iris radii (the library's)")
    ap.add_argument("--min-periocular", type=float, default=MIN_PERIOCULAR,
                    help="lids' skin over the nose tip's (the library's)")  # fmt: skip
    ap.add_argument("--quantile", type=float, default=0.01,
                    help="of the visible eyes' lid gap, the threshold chosen leave-one-set-out")  # fmt: skip
    args = ap.parse_args(argv)
    sunglasses = set(filter(None, args.sunglasses.split(",")))
    clips = sorted(p for p in args.videos.glob("*") if p.suffix.lower() in VIDEO_SUFFIXES)
    photos = [p for p in args.photos if p.is_dir()]
    if not clips and not photos:
        sys.exit(f"no clip in {args.videos} and no photo folder: give --videos / --photos")

    tracker = MeshTracker()
    clip_sets, photo_sets = [], []
    for path in clips:
        print(f"{path.name} ...", file=sys.stderr)
        clip_sets.append(run_clip(path, tracker))
    lensed = {kind: [] for kind in LENSES}
    for folder in photos:
        plain, painted = run_photos(folder, tracker)
        photo_sets.append(plain)
        for kind, eye_set in painted.items():
            lensed[kind].append(eye_set)
    sets = clip_sets + ([_merge("photos", photo_sets)] if photo_sets else [])

    t, p = args.min_lid_gap, args.min_periocular
    print_clips(clip_sets, t, p, sunglasses)
    if photo_sets:
        print_photos(photo_sets, t, p, "Visible eyes on the photos")
        painted = [_merge(f"{kind} lens", lensed[kind]) for kind in LENSES]
        print_photos(painted, t, p, "The same photos, both eyes behind a painted lens")
    print_quantiles(sets)
    visible = [s for s in sets if s.name not in sunglasses]
    if len(visible) >= 2:
        print_calibration(visible, [s for s in clip_sets if s.name in sunglasses], args.quantile, p)
    eyes = sum(2 * len(s.lid_gap) for s in sets)
    cost = 1e6 * sum(s.seconds for s in sets) / max(eyes, 1)
    print(f"\n## Cost of the test: {cost:.1f} us of CPU per eye over {eyes} eyes")


def print_clips(clip_sets: list[EyeSet], t: float, p: float, sunglasses: set[str]) -> None:
    print(f"\n## Both pupils over the frames with a face: lid gap >= {t:.3f} radius and lids' skin")
    print(f"## >= {p:.2f} of the nose tip's; 'gap only' without the second test; 'before': the contrast rule")
    head = f"{'clip':40s} {'frames':>6s} {'face':>6s} {'both':>7s} {'right':>7s} {'left':>7s}"
    print(f"{head} {'gap only':>8s} {'before':>7s}")
    for s in clip_sets:
        ok, gap, old = seen(s, t, p), seen(s, t), seen_before(s)
        tag = "  (sunglasses)" if s.name in sunglasses else ""
        print(f"{s.name:40s} {s.frames:6d} {len(ok):6d} {ok.all(1).mean():7.1%} {ok[:, 0].mean():7.1%} "
              f"{ok[:, 1].mean():7.1%} {gap.all(1).mean():8.1%} {old.all(1).mean():7.1%}{tag}")  # fmt: skip


def print_photos(photo_sets: list[EyeSet], t: float, p: float, title: str) -> None:
    print(f"\n## {title}: share of eyes, and of photos with both, that pass")
    head = f"{'photos':24s} {'images':>6s} {'faces':>6s} {'eyes':>7s} {'both':>7s}"
    print(f"{head} {'eyes, gap only':>14s} {'eyes, before':>12s}")
    for s in photo_sets + ([_merge("all", photo_sets)] if len(photo_sets) > 1 else []):
        ok, gap, old = seen(s, t, p), seen(s, t), seen_before(s)
        line = f"{s.name:24s} {s.frames:6d} {len(ok):6d} {ok.mean():7.1%} {ok.all(1).mean():7.1%}"
        print(f"{line} {gap.mean():14.1%} {old.mean():12.1%}")


def print_quantiles(sets: list[EyeSet]) -> None:
    qs = (0.005, 0.01, 0.025, 0.1, 0.5, 0.9)
    print("\n## Quantiles per set, open eyes: lid gap (radii), lids' skin / nose tip, the old contrast")
    print(f"{'set':40s} {'':10s} " + " ".join(f"{q:>6.1%}" for q in qs))
    for s in sets:
        for label, v in (("lid gap", s.lid_gap), ("periocular", s.periocular), ("contrast", s.contrast)):
            v = v[~s.closed]
            # an eye beyond its corners counts as the lowest lid gap; periocular is NaN only there
            v = np.nan_to_num(v, nan=-np.inf) if label == "lid gap" else v[~np.isnan(v)]
            v = np.quantile(v, qs, method="lower")
            print(f"{s.name:40s} {label:10s} " + " ".join(f"{x:6.2f}" for x in v))


def print_calibration(visible: list[EyeSet], held_out: list[EyeSet], q: float, p: float) -> None:
    print(f"\n## The lid-gap threshold, leave one visible set out: the {q:.1%} quantile of the others")
    names = "  ".join(f"{s.name[:16]:>16s}" for s in held_out)
    print(f"{'held out':40s} {'threshold':>9s} {'both':>7s}  {names}")
    rows = []
    for out in visible:
        thr = weighted_quantile([s for s in visible if s is not out], q)
        row = [thr, seen(out, thr, p).all(1).mean()] + [seen(s, thr, p).all(1).mean() for s in held_out]
        rows.append(row)
        print(f"{out.name:40s} {thr:9.3f} {row[1]:7.1%}  " + "  ".join(f"{d:16.1%}" for d in row[2:]))
    lo, hi = np.min(rows, axis=0), np.max(rows, axis=0)
    spread = "  ".join(f"{a:.1%}-{b:.1%}".rjust(16) for a, b in zip(lo[2:], hi[2:]))
    print(f"{'spread (min-max)':40s} {lo[0]:.2f}-{hi[0]:.2f} {lo[1]:.1%}-{hi[1]:.1%}  {spread}")
    print(
        f"{'all visible sets':40s} {weighted_quantile(visible, q):9.3f}   (the library's: {MIN_LID_GAP:.3f})"
    )


def _merge(name: str, sets: list[EyeSet]) -> EyeSet:
    return EyeSet(
        name,
        sum(s.frames for s in sets),
        np.concatenate([s.lid_gap for s in sets]),
        np.concatenate([s.closed for s in sets]),
        np.concatenate([s.contrast for s in sets]),
        np.concatenate([s.periocular for s in sets]),
        sum(s.seconds for s in sets),
    )


if __name__ == "__main__":
    main()
