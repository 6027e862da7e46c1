"""Pupil localisation methods compared by k-fold cross-validation on the annotated dev photos.

The 44 annotated photos of ``../shared/realdata/pexels_pupils_dev`` are shuffled (seeded) into k
folds. Each candidate is scored on every fold after choosing its parameters, when it has a grid of
them, on the other folds only (highest share at e <= 0.05, then at 0.10, then 0.25, then the first
in the grid), so no score comes from photos the candidate was tuned on. The error is BioID's
``e = max(d_right, d_left) / |true right - true left|``; a photo whose face is not found is a miss,
and a pupil the method prunes (closed, no blob) falls back to the centre of its six eye landmarks,
as a user of the coordinates would.

Printed per candidate: the mean over folds, the std over folds and the min-max at e <= 0.05, 0.10
and 0.25; the per-fold shares at 0.05; the parameters chosen on each fold's training folds; the cost
per eye (median over the photos' eyes of the best of three runs, ms). Then the rule for the default
of ``detect_pupil``: a method replaces the paper's ``cdf`` only if, over the folds, its paired
per-fold gain over ``cdf`` at e <= 0.05 has a mean above its std (ddof 1) and its cost is at most
1.5 ms per eye.

Faces and landmarks are found once per photo and kept in memory.

Beside ``detect_pupil``'s methods, ``iris`` is the face-mesh front end's pupils (``vision="mesh"``):
``MeshPath(follow=False)`` finds the face and its mesh on each photo itself (a photo it finds no
face in is a miss, as for the others), and its iris model's centres are the pupils; an eye its
visibility test rejects falls back to the centre of its six mesh eye points. It has no parameter to
choose, so its per-fold shares are plain held-out scores. It is not a candidate for
``detect_pupil``'s default (it needs the mesh), but is compared with it on the same folds.

    python benchmarks/pupil_cv.py [--data DIR] [--folds 5] [--seed 0]

benchmarks/pupil_realdata.py prints the (uncross-validated) dev score of each and per-image errors.
"""

import argparse
import itertools
import sys
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from gaze_pipeline.markup import LEFT_EYE, RIGHT_EYE
from gaze_pipeline.vision.face import LandmarkPredictor, StillFaceDetector
from gaze_pipeline.vision.mesh import MeshPath, fit_iris
from gaze_pipeline.vision.pupil import METHODS, VOTERS, detect_pupil

DEFAULT_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "realdata" / "pexels_pupils_dev"
LEVELS = (0.05, 0.10, 0.25)
#: The issue's budget for the default method, ms per eye.
MAX_COST_MS = 1.5


@dataclass(frozen=True)
class Candidate:
    """A way to place both pupils: a ``detect_pupil`` method and a grid of its options, or (method
    ``None``) the centre of the eye landmarks."""

    method: str | None
    grid: dict[str, tuple]

    def settings(self) -> list[dict[str, float]]:
        return [dict(zip(self.grid, values)) for values in itertools.product(*self.grid.values())]


#: The candidates; each grid lists the library's default first.
CANDIDATES = {
    "centroid": Candidate(None, {}),
    "cdf": Candidate("cdf", {}),
    "gradient": Candidate("gradient", {}),
    "disk": Candidate("disk", {"iris_radius": (0.2, 0.15, 0.25)}),
    "isophote": Candidate("isophote", {"sigma": (0.04, 0.025, 0.06)}),
    "timm": Candidate("timm", {"darkness_sigma": (0.05, 0.025, 0.1)}),
    "vote": Candidate("vote", {}),
    "iris": Candidate("iris", {}),
    "vote-tuned": Candidate(
        "vote",
        {
            "voters": tuple(c for n in range(len(VOTERS), 1, -1) for c in itertools.combinations(VOTERS, n)),
            "rule": ("median", "mean"),
        },
    ),
}


@dataclass(frozen=True)
class Photo:
    """An annotated photo with its face found once.

    Attributes
    ----------
    name : str
    gray : ndarray of shape (h, w), uint8
    truth : ndarray of shape (2, 2)
        Clicked pupils, pixels: the person's right eye (image left), then the left eye.
    landmarks : ndarray of shape (68, 2) or None
        None when no face was found.
    iris : ndarray of shape (2, 2) or None
        The mesh front end's pupils (right, left); None when it found no face.
    mesh_eyes : ndarray of shape (2, 2, 2) or None
        The mesh front end's corners of each eye, for timing its iris model.
    """

    name: str
    gray: np.ndarray
    truth: np.ndarray
    landmarks: np.ndarray | None
    iris: np.ndarray | None = None
    mesh_eyes: np.ndarray | None = None


def load_annotations(data: Path) -> list[tuple[Path, np.ndarray]]:
    """(image, [[right_x, right_y], [left_x, left_y]]) for each annotated photo."""
    out = []
    for csv in sorted(data.glob("*.csv")):
        points = np.array(
            [[float(v) for v in line.split(",")] for line in csv.read_text().split("\n") if line]
        )
        if points.any():
            out.append((csv.with_suffix(".jpeg"), points))
    return out


@lru_cache(maxsize=2)
def _face_models(cnn: bool) -> tuple[StillFaceDetector, LandmarkPredictor]:
    return StillFaceDetector(cnn_fallback=cnn), LandmarkPredictor()


def face_landmarks(gray: np.ndarray, cnn: bool = False) -> np.ndarray | None:
    """The 68 landmarks of the largest face in a still photo (as ``gaze-pipeline locate [--cnn]``),
    or None."""
    detector, predictor = _face_models(cnn)
    face = detector(gray)
    return None if face is None else predictor(gray, face)


def mesh_pupils(mesh: MeshPath, gray: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The mesh front end's two pupils on a photo (a rejected eye at its mesh points' centre) and
    its eye corners, or (None, None) without a face."""
    result = mesh(gray)
    if result.face is None:
        return None, None
    eyes = (result.landmarks[RIGHT_EYE], result.landmarks[LEFT_EYE])
    pupils = np.array(
        [[p.x, p.y] if p.found else e.mean(axis=0) for p, e in zip((result.right, result.left), eyes)]
    )
    corners = np.array([[e[0], e[3]] for e in eyes])
    return pupils, corners


def load_photos(data: Path, cnn: bool = False) -> list[Photo]:
    """Every annotated photo of ``data`` with its landmarks and the mesh front end's pupils."""
    photos = []
    mesh = MeshPath(follow=False)
    for path, truth in load_annotations(data):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        photos.append(Photo(path.name, gray, truth, face_landmarks(gray, cnn), *mesh_pupils(mesh, gray)))
    return photos


def bioid_error(found: np.ndarray | None, truth: np.ndarray) -> float:
    """BioID's normalised error of both pupils ``found`` (shape (2, 2)); inf when None."""
    if found is None:
        return float("inf")
    d = np.linalg.norm(found - truth, axis=1)
    return float(d.max() / np.linalg.norm(truth[0] - truth[1]))


def locate(photo: Photo, method: str | None, options: dict[str, float]) -> np.ndarray | None:
    """Both pupils of a photo, shape (2, 2) (pruned ones at their eye's landmark centre), or None."""
    if method == "iris":
        return photo.iris
    if photo.landmarks is None:
        return None
    eyes = (photo.landmarks[RIGHT_EYE], photo.landmarks[LEFT_EYE])
    if method is None:
        return np.array([e.mean(axis=0) for e in eyes])
    pupils = [detect_pupil(photo.gray, e, method=method, **options) for e in eyes]
    return np.array([[p.x, p.y] if p.found else e.mean(axis=0) for p, e in zip(pupils, eyes)])


def errors_per_setting(photos: list[Photo], candidate: Candidate) -> np.ndarray:
    """BioID errors, shape (settings, photos)."""
    return np.array(
        [[bioid_error(locate(p, candidate.method, s), p.truth) for p in photos] for s in candidate.settings()]
    )


def shares(errors: np.ndarray) -> np.ndarray:
    """Share of photos with e <= each of :data:`LEVELS`, shape errors.shape[:-1] + (3,)."""
    return np.stack([np.mean(errors <= level, axis=-1) for level in LEVELS], axis=-1)


def best_setting(errors: np.ndarray) -> int:
    """Index of the setting with the highest share at e <= 0.05, ties by 0.10, 0.25, then grid order."""
    s = shares(errors)
    return int(np.lexsort((np.arange(len(s)), *(-s[:, i] for i in reversed(range(len(LEVELS))))))[0])


def folds(n: int, k: int, seed: int) -> list[np.ndarray]:
    """A seeded shuffled split of ``range(n)`` into ``k`` folds of near-equal size."""
    return np.array_split(np.random.default_rng(seed).permutation(n), k)


@dataclass(frozen=True)
class Result:
    """A candidate's cross-validated scores.

    Attributes
    ----------
    fold_shares : ndarray of shape (k, 3)
        Share of each held-out fold's photos with e <= each of :data:`LEVELS`.
    chosen : list of dict
        The options chosen on each fold's training folds.
    overall : dict
        The options chosen on all photos (what the library's default should be).
    cost_ms : float
        Median cost per eye, ms.
    """

    fold_shares: np.ndarray
    chosen: list[dict[str, float]]
    overall: dict[str, float]
    cost_ms: float


def cross_validate(errors: np.ndarray, splits: list[np.ndarray], settings: list[dict]) -> tuple:
    """Held-out shares per fold, shape (k, 3), and the settings chosen on each fold's training part."""
    n = errors.shape[1]
    fold_shares, chosen = [], []
    for test in splits:
        train = np.setdiff1d(np.arange(n), test)
        i = best_setting(errors[:, train])
        fold_shares.append(shares(errors[i, test]))
        chosen.append(settings[i])
    return np.array(fold_shares), chosen


def eye_cost_ms(photos: list[Photo], method: str | None, options: dict[str, float], repeat: int = 3) -> float:
    """Median over the photos' eyes of the best of ``repeat`` runs of ``detect_pupil``, ms."""
    if method is None:
        return 0.0
    costs = []
    if method == "iris":  # the iris model on each eye's crop (the mesh's own cost aside)
        rgb = {p.name: cv2.merge([p.gray] * 3) for p in photos if p.mesh_eyes is not None}
        for photo in (p for p in photos if p.mesh_eyes is not None):
            for e, corners in enumerate(photo.mesh_eyes):
                best = np.inf
                for _ in range(repeat):
                    t0 = time.perf_counter()
                    fit_iris(rgb[photo.name], corners[0], corners[1], mirrored=e == 1)
                    best = min(best, time.perf_counter() - t0)
                costs.append(best)
        return 1e3 * float(np.median(costs))
    for photo in photos:
        if photo.landmarks is None:
            continue
        for eye in (photo.landmarks[RIGHT_EYE], photo.landmarks[LEFT_EYE]):
            best = np.inf
            for _ in range(repeat):
                t0 = time.perf_counter()
                detect_pupil(photo.gray, eye, method=method, **options)
                best = min(best, time.perf_counter() - t0)
            costs.append(best)
    return 1e3 * float(np.median(costs))


def evaluate(
    photos: list[Photo], k: int = 5, seed: int = 0, candidates: dict[str, Candidate] = CANDIDATES
) -> dict[str, Result]:
    """Cross-validate every candidate on the same folds."""
    splits = folds(len(photos), k, seed)
    results = {}
    for name, candidate in candidates.items():
        settings = candidate.settings()
        errors = errors_per_setting(photos, candidate)
        fold_shares, chosen = cross_validate(errors, splits, settings)
        overall = settings[best_setting(errors)]
        results[name] = Result(fold_shares, chosen, overall, eye_cost_ms(photos, candidate.method, overall))
    return results


def beats(result: Result, reference: Result) -> tuple[bool, float, float]:
    """Whether ``result`` beats ``reference`` at e <= 0.05 by more than the fold-to-fold spread: the
    mean of the paired per-fold differences above their std (ddof 1). Returns (verdict, mean, std)."""
    gain = result.fold_shares[:, 0] - reference.fold_shares[:, 0]
    mean, std = float(gain.mean()), float(gain.std(ddof=1))
    return mean > std, mean, std


def choose_default(
    results: dict[str, Result], reference: str = "cdf", max_cost_ms: float = MAX_COST_MS
) -> str:
    """The candidate with the best cross-validated mean at e <= 0.05 (ties to the one listed first)
    among those that beat the reference (:func:`beats`) within ``max_cost_ms`` per eye; the
    reference when none does."""
    winners = [
        name
        for name, r in results.items()
        if CANDIDATES[name].method in METHODS
        and name != reference
        and beats(r, results[reference])[0]
        and r.cost_ms <= max_cost_ms
    ]
    return max(winners, key=lambda name: results[name].fold_shares[:, 0].mean(), default=reference)


def _setting(options: dict) -> str:
    return ",".join(
        "+".join(v) if isinstance(v, tuple) else f"{v:g}" if isinstance(v, float) else v
        for v in options.values()
    )


def report(results: dict[str, Result], reference: str = "cdf") -> str:
    lines = []
    head = "".join(f"  e<={lv:<4} mean  std  min-max " for lv in LEVELS)
    lines.append(f"{'method':<11}{head}  ms/eye")
    for name, r in results.items():
        cells = "".join(
            f"  {s.mean():9.1%} {s.std(ddof=1):4.1%} {s.min():4.0%}-{s.max():4.0%}" for s in r.fold_shares.T
        )
        lines.append(f"{name:<11}{cells}  {r.cost_ms:6.2f}")
    lines.append("")
    lines.append("per-fold share at e<=0.05; options chosen on each fold's training folds -> on all photos")
    for name, r in results.items():
        folds_ = " ".join(f"{v:4.0%}" for v in r.fold_shares[:, 0])
        chosen = " ".join(_setting(c) for c in r.chosen) if r.overall else ""
        overall = f" -> {_setting(r.overall)}" if r.overall else ""
        lines.append(f"{name:<11} {folds_}   {chosen}{overall}")
    lines.append("")
    lines.append(f"gain over {reference} at e<=0.05, paired per fold (wins if mean > std, ddof 1):")
    for name, r in results.items():
        if name == reference:
            continue
        verdict, mean, std = beats(r, results[reference])
        lines.append(
            f"{name:<11} mean {mean:+6.1%}  std {std:5.1%}  {'beats' if verdict else 'does not beat'}"
        )
    lines.append(
        f"default (beats {reference}, <= {MAX_COST_MS} ms/eye, best mean): {choose_default(results)}"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="folder of NNNN.jpeg + NNNN.csv")
    parser.add_argument("--folds", type=int, default=5, help="number of folds (at least 5; default 5)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the shuffled split (default 0)")
    parser.add_argument(
        "--cnn",
        action="store_true",
        help="find faces as `locate --cnn` does: dlib's CNN detector where HOG finds none (slow)",
    )
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"{args.data}: not found (it comes with ../shared/realdata)", file=sys.stderr)
        return 2
    if args.folds < 5:
        parser.error("--folds must be at least 5")
    start = time.perf_counter()
    photos = load_photos(args.data, args.cnn)
    print(f"faces and landmarks found in {time.perf_counter() - start:.1f} s (CNN fallback: {args.cnn})")
    missed = sum(p.landmarks is None for p in photos)
    print(
        f"{len(photos)} annotated photos in {args.data.name}, {missed} without a face (misses); "
        f"{args.folds} folds, seed {args.seed}"
    )
    print(report(evaluate(photos, args.folds, args.seed)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
