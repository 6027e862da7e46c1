"""The ``gaze-pipeline`` command line: a module per command group (:mod:`.vision`: locate, extract,
classify; :mod:`.synth`; :mod:`.orchestration`: demo, dev), beside the lab's annotation commands
(:mod:`gaze_pipeline.annotation_files.commands`: agree, rank) and ``forget``
(:mod:`gaze_pipeline.privacy`)."""

import argparse
import os
import sys

from gaze_pipeline import __version__
from gaze_pipeline.annotation_files import commands as coding
from gaze_pipeline.cli._common import EPILOG, POSITIVE_FLOAT, UsageError, refuse_dlib_options, writable_folder
from gaze_pipeline.cli.orchestration import _add_demo, _add_dev, _dagster_env, dev_command
from gaze_pipeline.cli.synth import _add_synth
from gaze_pipeline.cli.vision import _add_classify, _add_extract, _add_locate
from gaze_pipeline.errors import GazePipelineError
from gaze_pipeline.privacy import add_forget

__all__ = ["UsageError", "_dagster_env", "build_parser", "dev_command", "main", "writable_folder"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gaze-pipeline",
        description="Classify where a driver is looking from a driver-facing camera (Owl and Lizard).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in (_add_locate, _add_extract, _add_classify, _add_synth, _add_demo, _add_dev, add_forget):
        add(sub)
    coding.add_agree(sub, POSITIVE_FLOAT)
    coding.add_rank(sub)
    parser.set_defaults(commands=sub.choices)  # each command's parser, for its options' defaults
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and args.command != "dev":
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.extra = extra  # dev passes them on to dagster dev
    try:
        refuse_dlib_options(args, args.commands[args.command])
        return args.func(args)
    # and plain ValueError, which the library's checks of its own arguments (sizes, counts) raise.
    except (GazePipelineError, ValueError) as err:
        print(f"gaze-pipeline {args.command}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader of stdout went away (| head): what it wanted it has; Python's own exit would
        # complain again on flushing, so stdout goes to /dev/null first.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as err:
        where = f"{err.filename}: " if err.filename else ""
        print(
            f"gaze-pipeline {args.command}: error: {where}{err.strerror or err}; check that the path exists "
            "and that you may read (inputs) or write (outputs) it",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        print(f"gaze-pipeline {args.command}: interrupted; outputs are all old or all new", file=sys.stderr)
        return 130
    except Exception as err:
        if os.environ.get("GAZE_DEBUG"):
            raise
        print(
            f"gaze-pipeline {args.command}: internal error: {type(err).__name__}: {err} (rerun with "
            "GAZE_DEBUG=1 for the traceback, and please report it)",
            file=sys.stderr,
        )
        return 3
