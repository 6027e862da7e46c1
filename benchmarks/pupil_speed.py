"""Cost per eye of the pupil methods of ``detect_pupil``, ms.

    python benchmarks/pupil_speed.py [--methods vote cdf] [--repeat 30] [--data DIR]

The eyes: the two of ``skimage.data.astronaut()`` and ten seeded jitters of their landmarks (up to
2 px each), plus, when ``--data`` (default ``../shared/realdata/pexels_pupils_dev``) is there,
both eyes of every photo there whose face is found. Faces and landmarks are found once, as
``gaze-pipeline locate`` would (``StillFaceDetector``, ``LandmarkPredictor``).

Each eye runs ``--repeat`` times per method, the methods interleaved so a change of the machine's
load hits all of them alike; an eye's cost is the median of its runs. Printed per method and set of
eyes: the median and the 90th percentile of the eyes' costs. On a shared machine compare methods or
versions within one run, or runs made under the same load.
"""

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import skimage.data

from gaze_pipeline.markup import LEFT_EYE, RIGHT_EYE
from gaze_pipeline.vision.face import LandmarkPredictor, StillFaceDetector
from gaze_pipeline.vision.pupil import DEFAULT_METHOD, METHODS, detect_pupil

DEFAULT_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "realdata" / "pexels_pupils_dev"


def photo_eyes(gray: np.ndarray, detector, predictor) -> list[np.ndarray]:
    """Both eyes' six landmarks of the largest face in ``gray``, or none."""
    face = detector(gray)
    if face is None:
        return []
    landmarks = predictor(gray, face).astype(float)
    return [landmarks[RIGHT_EYE], landmarks[LEFT_EYE]]


def load_eyes(data: Path, jitters: int = 10, seed: int = 0) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    """(gray photo, eye landmarks) per set of eyes: ``astronaut`` and, when found, ``dev``."""
    detector, predictor = StillFaceDetector(), LandmarkPredictor()
    gray = cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2GRAY)
    rng = np.random.default_rng(seed)
    astronaut = [
        (gray, eye + (0 if j == 0 else rng.uniform(-2, 2, eye.shape)))
        for eye in photo_eyes(gray, detector, predictor)
        for j in range(jitters + 1)
    ]
    sets = {"astronaut": astronaut}
    if data.is_dir():
        dev = []
        for path in sorted(data.glob("*.jpeg")):
            gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            dev += [(gray, eye) for eye in photo_eyes(gray, detector, predictor)]
        sets["dev"] = dev
    return sets


def eye_costs_ms(eyes: list[tuple[np.ndarray, np.ndarray]], methods: list[str], repeat: int) -> np.ndarray:
    """Median cost of each method on each eye, ms, shape (methods, eyes)."""
    costs = np.empty((len(methods), len(eyes), repeat))
    for e, (gray, eye) in enumerate(eyes):
        for r in range(repeat):
            for m, method in enumerate(methods):
                t0 = time.perf_counter()
                detect_pupil(gray, eye, method=method)
                costs[m, e, r] = time.perf_counter() - t0
    return 1e3 * np.median(costs, axis=2)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--methods", nargs="+", default=[DEFAULT_METHOD, "cdf"], choices=METHODS, help="default: vote cdf"
    )
    parser.add_argument("--repeat", type=int, default=30, help="runs per eye and method (default 30)")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="annotated dev photos, if there")
    args = parser.parse_args(argv)
    sets = load_eyes(args.data)
    for eyes in sets.values():
        for gray, eye in eyes[:1]:  # warm up caches and lazy imports
            for method in args.methods:
                detect_pupil(gray, eye, method=method)
    print(f"ms per eye, median of {args.repeat} runs per eye; median and p90 over the eyes")
    print(f"{'method':<10}" + "".join(f"{f'{name} ({len(eyes)} eyes)':>24}" for name, eyes in sets.items()))
    table = {name: eye_costs_ms(eyes, args.methods, args.repeat) for name, eyes in sets.items()}
    for m, method in enumerate(args.methods):
        cells = "".join(
            f"{np.median(costs[m]):12.3f} {np.percentile(costs[m], 90):5.3f} p90" for costs in table.values()
        )
        print(f"{method:<10}{cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
