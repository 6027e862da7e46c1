"""Which photos of a folder can serve as source faces for ``gaze-pipeline synth --faces``, and why
the others cannot.

    python benchmarks/face_sources.py [FOLDER]     # default ../shared/realdata/pexels_pupils_dev

Each photo goes through the renderer's own ``build_face_model`` (the face detector and 68-point
alignment, then the mesh's margin); the ones it refuses are listed with its reason.
"""

import argparse
import sys
import time
from pathlib import Path

from gaze_pipeline.synth.face_model import source_photos, usable_face_models

DEFAULT = Path(__file__).resolve().parents[2] / "shared" / "realdata" / "pexels_pupils_dev"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "folder", type=Path, nargs="?", default=DEFAULT, help="folder of photos (default: %(default)s)"
    )
    folder = parser.parse_args(argv).folder
    if not folder.is_dir():
        parser.error(f"{folder}: no such folder")
    start = time.perf_counter()
    photos = source_photos(folder)
    models, reasons = usable_face_models(photos)
    shapes = dict(photos)
    refused = [(name, shapes[name].shape, reason) for name, reason in reasons.items()]
    ok = [
        (name, shapes[name].shape, float(m.uv[:, 0].max() - m.uv[:, 0].min())) for name, m in models.items()
    ]
    print(f"{folder}: {len(photos)} photos, {len(ok)} can serve as source faces, {len(refused)} cannot "
          f"({time.perf_counter() - start:.0f} s)")  # fmt: skip
    for name, shape, reason in refused:
        print(f"  cannot: {name} ({shape[1]}x{shape[0]}): {reason}")
    if ok:
        widths = sorted(w for *_, w in ok)
        print(
            f"  can: face mesh width {widths[0]:.0f}-{widths[-1]:.0f} px "
            f"(median {widths[len(widths) // 2]:.0f})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
