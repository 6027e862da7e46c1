"""The real ELAN, pympi and BORIS files (issue 46): what each tier and observation reads as, and its
round trip through the project's own .eaf and .boris export.

For every tier of each ``.eaf`` and every observation (and subject) of each ``.boris`` and tabular
export in ``--folder`` (default ``../shared/realdata/annotations``): the intervals read with the
codes as written, or the one line that says what to change; then the intervals written as an
``.eaf`` and a BORIS project and read back, with the largest time error of each, milliseconds.

    python benchmarks/annotation_roundtrip.py
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

from gaze_pipeline.annotation_files import ImportSettings, codings, read_annotations, write_for_correction
from gaze_pipeline.errors import GlanceError

ROOT = Path(__file__).resolve().parents[1]


def settings_of(path: Path) -> list[tuple[str, ImportSettings]]:
    if path.suffix == ".eaf":
        return [(f"tier {t!r}", ImportSettings(tier=t)) for t in codings(path)]
    subjects = (None, "subject1", "subject2")
    if path.suffix == ".boris":
        return [
            (f"{o!r} subject {s}", ImportSettings(observation=o, subject=s))
            for o in codings(path)
            for s in subjects
        ]
    return [(f"subject {s}", ImportSettings(subject=s)) for s in subjects]


def round_trip(glances, folder: Path) -> tuple[float, float]:
    codes = tuple(sorted(set(glances.label)))
    paths = write_for_correction(
        folder / "rt.eaf", folder / "rt.boris", {"coder": glances}, None, 25.0, 0.0, codes
    )
    errors = []
    for kind, key in (("eaf", "tier"), ("boris", "subject")):
        back = read_annotations(paths[kind], ImportSettings(**{key: "coder"}), scheme=None)
        assert back.label == glances.label, (kind, back.label, glances.label)
        errors.append(
            1000 * max(np.abs(back.start_s - glances.start_s).max(), np.abs(back.end_s - glances.end_s).max())
        )
    return errors[0], errors[1]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--folder", type=Path, default=ROOT.parent / "shared" / "realdata" / "annotations")
    args = parser.parse_args()
    files = sorted(p for p in args.folder.rglob("*") if p.suffix in (".eaf", ".boris", ".tsv", ".csv"))
    with tempfile.TemporaryDirectory() as tmp:
        for path in files:
            print(f"\n{path.relative_to(args.folder)}")
            for what, settings in settings_of(path):
                try:
                    glances = read_annotations(path, settings, scheme=None)
                except GlanceError as err:
                    print(f"  {what}: refused: {str(err).split(': ', 1)[1]}")
                    continue
                if not glances.label:
                    print(f"  {what}: reads, no annotation")
                    continue
                eaf_ms, boris_ms = round_trip(glances, Path(tmp))
                print(f"  {what}: reads, {len(glances.label)} intervals; round trip .eaf {eaf_ms:.3f} ms, "
                      f".boris {boris_ms:.3f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
