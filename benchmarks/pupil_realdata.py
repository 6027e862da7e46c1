"""Pupil localisation on real photos with human-clicked pupil centres.

Scores the eye-landmark centroid, the paper's literal CDF method and the default method on
``../shared/realdata/pexels_pupils_dev`` with the BioID normalised error
``e = max(d_right, d_left) / |right - left|``; an image whose face is not found is a miss.

    python benchmarks/pupil_realdata.py [--data DIR] [--per-image]
"""

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from gaze_pipeline.face import LEFT_EYE, RIGHT_EYE, FaceDetector, LandmarkPredictor
from gaze_pipeline.pupil import detect_pupil

DEFAULT_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "realdata" / "pexels_pupils_dev"
LEVELS = (0.05, 0.10, 0.25)


def load_annotations(data: Path) -> list[tuple[Path, np.ndarray]]:
    """(image, [[right_x, right_y], [left_x, left_y]]) for each annotated photo."""
    out = []
    for csv in sorted(data.glob("*.csv")):
        points = np.array(
            [[float(v) for v in line.split(",")] for line in csv.read_text().split("\n") if line]
        )
        if not points.any():
            continue
        out.append((csv.with_suffix(".jpeg"), points))
    return out


def bioid_error(found: np.ndarray | None, truth: np.ndarray) -> float:
    if found is None or not np.all(np.isfinite(found)):
        return float("inf")
    d = np.linalg.norm(found - truth, axis=1)
    return float(d.max() / np.linalg.norm(truth[0] - truth[1]))


def evaluate(data: Path, per_image: bool = False) -> dict[str, np.ndarray]:
    detector = FaceDetector(downscale=1.0, upsample=1, threshold=0.0, track=False)
    predictor = LandmarkPredictor()
    errors: dict[str, list[float]] = {"centroid": [], "cdf": [], "gradient": []}
    for path, truth in load_annotations(data):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        face = detector(gray)
        row = {}
        if face is None:
            for k in errors:
                row[k] = float("inf")
        else:
            landmarks = predictor(gray, face)
            eyes = (landmarks[RIGHT_EYE], landmarks[LEFT_EYE])
            row["centroid"] = bioid_error(np.array([e.mean(axis=0) for e in eyes]), truth)
            for method in ("cdf", "gradient"):
                pupils = [detect_pupil(gray, e, method=method) for e in eyes]
                # A pupil that is not found falls back to the eye centre, as a user of the
                # coordinates would; the pruning flag is what the pipeline acts on.
                found = np.array([[p.x, p.y] if p.found else e.mean(axis=0) for p, e in zip(pupils, eyes)])
                row[method] = bioid_error(found, truth)
        for k, v in row.items():
            errors[k].append(v)
        if per_image:
            print(path.name, " ".join(f"{k}={v:.3f}" for k, v in row.items()))
    return {k: np.array(v) for k, v in errors.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="folder of NNNN.jpeg + NNNN.csv")
    parser.add_argument("--per-image", action="store_true", help="print every image's errors")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"{args.data}: not found (it comes with ../shared/realdata)", file=sys.stderr)
        return 2
    errors = evaluate(args.data, args.per_image)
    n = len(next(iter(errors.values())))
    print(f"pupil localisation on {n} annotated photos in {args.data.name} (share with e <= level)")
    print(f"{'method':<10}" + "".join(f"  e<={lv:<5}" for lv in LEVELS))
    for name, e in errors.items():
        print(f"{name:<10}" + "".join(f"  {np.mean(e <= lv):7.1%}" for lv in LEVELS))
    return 0


if __name__ == "__main__":
    sys.exit(main())
