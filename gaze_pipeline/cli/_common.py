"""What the command groups share: argument types, output-folder checks, the front-end and pupil
options, and the error every command raises for bad input."""

import argparse
import math
import os
import tempfile
from pathlib import Path

from gaze_pipeline.errors import GazePipelineError
from gaze_pipeline.vision.extract import DEFAULT_FRONT_END
from gaze_pipeline.vision.pupil import DEFAULT_METHOD, METHODS

EPILOG = """\
The landmark model comes from the face-recognition-models package; nothing is downloaded.
Paper: Fridman, Lee, Reimer, Victor, "Owl and Lizard: Patterns of Head Pose and Eye Pose in
Driver Gaze Classification".
"""


class UsageError(GazePipelineError):
    """Bad input found before any work: the message names the argument or path and what to do."""


def _number(kind, low: float, strict: bool):
    """An argparse type: a finite ``kind`` above ``low`` (or at least ``low``), else a message."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            kind_name = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind_name}") from None
        if not math.isfinite(value) or value < low or (strict and value == low):
            bound = f"greater than {low:g}" if strict else f"at least {low:g}"
            raise argparse.ArgumentTypeError(f"{text} is out of range: must be {bound}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its messages
    return parse


POSITIVE_INT, NONNEGATIVE_INT = _number(int, 0, True), _number(int, 0, False)


POSITIVE_FLOAT = _number(float, 0, True)


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text} is not a finite number")
    return value


def writable_folder(path: Path, option: str) -> Path:
    """Check an output folder before any work: it must be a folder (or creatable as one) that this
    process can write in. Raises UsageError naming the option and the path."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(
            f"{option} {path}: is a file, not a folder; give a folder path (it is created if absent)"
        )
    probe = path
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise UsageError(
            f"{option} {path}: {probe} is a file, so no folder can be made inside it; give another path"
        )
    try:
        fd, tmp = tempfile.mkstemp(prefix=".gaze-pipeline-write-test-", dir=probe)
        os.close(fd)
        os.unlink(tmp)
    except OSError as err:
        raise UsageError(
            f"{option} {path}: cannot write in {probe} ({err.strerror or err}); "
            "choose a folder you can write to"
        ) from err
    return path


def _method_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--method",
        choices=("default", *METHODS),
        default="default",
        help=f"pupil detection: 'cdf' is the paper's CDF method as written; 'default' (= "
        f"'{DEFAULT_METHOD}') is the median of the cdf, disk, isophote and timm centres, chosen by "
        "cross-validation on real photos (benchmarks/pupil_cv.py)",
    )


#: Options only the dlib front end reads (HOG, dlib's pupil methods, the CNN detector).
DLIB_OPTIONS = ("method", "upsample", "threshold", "cnn", "profile_every")


def refuse_dlib_options(args: argparse.Namespace, command: argparse.ArgumentParser) -> None:
    """A dlib front end's option given for a run on the mesh would be ignored without a word: refused,
    saying what to do.

    Raises
    ------
    UsageError
        If ``args.vision`` is ``"mesh"`` and an option of :data:`DLIB_OPTIONS` differs from the
        command's default.
    """
    if getattr(args, "vision", None) != "mesh":
        return
    given = [n for n in DLIB_OPTIONS if hasattr(args, n) and getattr(args, n) != command.get_default(n)]
    if given:
        flags = ", ".join("--" + n.replace("_", "-") for n in given)
        default = " (the default front end)" if DEFAULT_FRONT_END == "mesh" else ""
        raise UsageError(
            f"{flags}: only the dlib front end reads it, and this run is on the mesh{default}; "
            f"add --vision dlib, or leave out {flags}"
        )


def _method(args: argparse.Namespace) -> str:
    return DEFAULT_METHOD if args.method == "default" else args.method


def _vision_arg(parser: argparse.ArgumentParser, default: str | None = DEFAULT_FRONT_END) -> None:
    parser.add_argument(
        "--vision",
        choices=("dlib", "mesh"),
        default=default,
        help="front end: 'dlib' is the paper's (HOG face detection, the 68-point fit, --method for pupils); "
        "'mesh' is MediaPipe's face mesh tracked from frame to frame with its iris model (finds the "
        "turned heads HOG loses; --method does not apply)"
        + (f" (default: {default})" if default else " (default: the model's)"),
    )
