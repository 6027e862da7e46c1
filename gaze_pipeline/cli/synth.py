"""``synth``: sample drives rendered from real photos."""

import argparse
import sys
from pathlib import Path

from gaze_pipeline.annotation_files import commands as coding
from gaze_pipeline.cli._common import (
    NONNEGATIVE_INT,
    POSITIVE_FLOAT,
    POSITIVE_INT,
    UsageError,
    writable_folder,
)


def cmd_synth(args: argparse.Namespace) -> int:
    from gaze_pipeline.synth import render_population

    scheme = coding.scheme_of(args)  # a file that does not read: one line, before any work
    writable_folder(args.out, "--out")
    if args.faces is not None and not args.faces.is_dir():
        raise UsageError(f"--faces {args.faces}: not a folder; give a folder of frontal face photos")

    def refused(name: str, reason: str) -> None:
        print(f"gaze-pipeline synth: {args.faces / name}: skipped, {reason}", file=sys.stderr)

    drives = render_population(
        args.drivers,
        args.seconds,
        args.seed,
        args.out,
        args.faces,
        jobs=args.jobs,
        progress=not args.quiet,
        on_refused=refused,
        scheme=scheme,
    )
    frames = sum(d.frames for d in drives)
    cpu = sum(d.seconds_spent for d in drives)
    print(
        f"rendered {len(drives)} drives ({frames} frames, {frames / max(cpu, 1e-9):.0f} frames/s per core) "
        f"into {args.out}, coded in scheme {scheme.describe()}"
    )
    return 0


def _add_synth(sub) -> None:
    p = sub.add_parser(
        "synth",
        help="render sample drives (video, glances, truth) from a real photo",
        description="Render drive folders OUT/<driver>/ with video.mp4 (800x600, 30 fps, mp4v at about "
        "18 MB a minute), glances.csv, drive.json and truth.parquet. Drivers spread from lizard (eyes "
        "move) to owl (head moves). The same --seed gives the same truth and frames.",
    )
    p.add_argument("--drivers", type=POSITIVE_INT, default=8, help="number of drivers (default 8)")
    p.add_argument("--seconds", type=POSITIVE_FLOAT, default=60.0, help="length of each drive (default 60)")
    p.add_argument("--seed", type=NONNEGATIVE_INT, default=0, help="population seed (default 0)")
    p.add_argument(
        "--out", type=Path, default=Path("data/drives"), help="drives folder (default data/drives)"
    )
    p.add_argument(
        "--faces",
        type=Path,
        metavar="DIR",
        help="folder of frontal face photos to use instead of the scikit-image astronaut",
    )
    coding.add_scheme_arg(
        p,
        "the glances' labels and regions, looked at toward each region's direction (default: $GAZE_SCHEME, "
        "else the paper's)",
    )
    p.add_argument("--jobs", type=POSITIVE_INT, help="drivers rendered in parallel (default: CPU count)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_synth)
