"""Pupil localisation on all annotated dev photos at once: the dev score, not for choosing a method.

Scores every candidate of benchmarks/pupil_cv.py at its defaults on ``../shared/realdata/pexels_pupils_dev``
with the BioID normalised error ``e = max(d_right, d_left) / |right - left|``; an image whose face is
not found is a miss. A method tuned to this score overfits it (issue 11: 77 % here, 61 % on new
photos of the same source); benchmarks/pupil_cv.py scores by cross-validation instead.

    python benchmarks/pupil_realdata.py [--data DIR] [--per-image]
"""

import argparse
import sys
from pathlib import Path

import numpy as np
from pupil_cv import CANDIDATES, DEFAULT_DATA, LEVELS, Photo, bioid_error, load_photos, locate


def evaluate(photos: list[Photo], per_image: bool = False) -> dict[str, np.ndarray]:
    """BioID error of every photo per candidate (at its defaults), shape (photos,)."""
    errors = {
        name: np.array([bioid_error(locate(p, c.method, c.settings()[0]), p.truth) for p in photos])
        for name, c in CANDIDATES.items()
    }
    if per_image:
        for i, photo in enumerate(photos):
            print(photo.name, " ".join(f"{name}={e[i]:.3f}" for name, e in errors.items()))
    return errors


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
    errors = evaluate(load_photos(args.data), args.per_image)
    n = len(next(iter(errors.values())))
    print(f"pupil localisation on {n} annotated photos in {args.data.name} (share with e <= level)")
    print(f"{'method':<11}" + "".join(f"  e<={lv:<5}" for lv in LEVELS))
    for name, e in errors.items():
        print(f"{name:<11}" + "".join(f"  {np.mean(e <= lv):7.1%}" for lv in LEVELS))
    return 0


if __name__ == "__main__":
    sys.exit(main())
