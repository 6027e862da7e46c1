"""The ``gaze-pipeline`` command line."""

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path

import cv2

from gaze_pipeline import __version__
from gaze_pipeline.annotation_files import commands as coding
from gaze_pipeline.errors import GazePipelineError
from gaze_pipeline.features import DEFAULT_NORMALISATION, EYELIDS, NORMALISATIONS
from gaze_pipeline.learning import PRESETS
from gaze_pipeline.privacy import add_forget, open_ui_warning
from gaze_pipeline.vision.face import FaceDetector, StillFaceDetector
from gaze_pipeline.vision.pupil import DEFAULT_METHOD, METHODS
from gaze_pipeline.vision.video import ImageError, read_image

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


def _method(args: argparse.Namespace) -> str:
    return DEFAULT_METHOD if args.method == "default" else args.method


def _vision_arg(parser: argparse.ArgumentParser, default: str | None = "dlib") -> None:
    parser.add_argument(
        "--vision",
        choices=("dlib", "mesh"),
        default=default,
        help="front end: 'dlib' is the paper's (HOG face detection, the 68-point fit, --method for pupils); "
        "'mesh' is MediaPipe's face mesh tracked from frame to frame with its iris model (finds the "
        "turned heads HOG loses; --method does not apply)"
        + (" (default: dlib)" if default else " (default: the model's)"),
    )


def cmd_locate(args: argparse.Namespace) -> int:
    from gaze_pipeline.vision.draw import draw_pupil_figure
    from gaze_pipeline.vision.extract import VisionPath, vision_path

    detector = StillFaceDetector(
        FaceDetector(upsample=args.upsample, threshold=args.threshold), cnn_fallback=args.cnn
    )
    if args.draw:
        writable_folder(args.draw, "--draw")
    if args.vision == "mesh":
        vision = vision_path("mesh", follow=False)
    else:
        vision = VisionPath(detector=detector, method=_method(args), follow=False)
    if args.draw:
        args.draw.mkdir(parents=True, exist_ok=True)
    status = 0
    for path in args.images:
        try:
            image = read_image(path)
        except ImageError as err:
            # Still one line per image, so a script reading them keeps its place.
            print(json.dumps({"image": str(path), "faces": [], "error": str(err)}), flush=True)
            print(f"gaze-pipeline locate: {err}", file=sys.stderr)
            status = 1
            continue
        result = vision(image)
        faces = []
        if result.face is not None:
            faces.append(
                {
                    "box": [round(v, 1) for v in result.face.as_list()],
                    "score": round(result.face.score, 3),
                    "landmarks": result.landmarks.round(1).tolist(),
                    "pupils": {"right": result.right.as_dict(), "left": result.left.as_dict()},
                }
            )
        print(json.dumps({"image": str(path), "faces": faces}), flush=True)
        if args.draw:
            figure = args.draw / f"{Path(path).stem}.png"
            if not cv2.imwrite(str(figure), draw_pupil_figure(image, result, vision.method)):
                print(f"gaze-pipeline locate: {figure}: could not write the figure", file=sys.stderr)
                status = 1
    return status


def cmd_extract(args: argparse.Namespace) -> int:
    from gaze_pipeline.annotations import coverage_problem
    from gaze_pipeline.vision.extract import extract_video, vision_path, vision_settings, write_tables
    from gaze_pipeline.vision.video import probe_video
    from gaze_pipeline.warehouse.drives import content_hash
    from gaze_pipeline.warehouse.stamps import set_id

    # Everything that can be checked before the long pass over the video is checked first.
    writable_folder(args.out, "--out")
    info = probe_video(args.video)
    duration = info.frame_count / info.fps
    glances = coding.glances_of_args(args, duration)  # any annotation format, or None
    problem = coverage_problem(glances, duration, args.glances) if glances is not None else None
    if problem:
        print(f"gaze-pipeline extract: WARNING: {problem}", file=sys.stderr)
    content = content_hash([args.video] + ([args.glances] if args.glances else []))
    settings = vision_settings(args.vision, _method(args))
    if args.profile_every:  # only when on, so the default run's set id is what it was
        settings["profile_every"] = args.profile_every
    stamp = {"driver": None, "content_hash": content, "set": set_id(content, settings), "vision": settings}
    profile = {"profile_every": args.profile_every} if args.vision == "dlib" else {}
    tables = extract_video(
        args.video,
        glances,
        vision=vision_path(args.vision, _method(args), **profile),
        progress=not args.quiet,
    )
    paths = write_tables(tables, args.out, stamp)
    flags = tables.pruning_flags
    labelled = f", labelled {flags.label.notna().mean():.1%}" if glances is not None else ""
    print(
        f"{args.video}: {len(flags)} frames at {tables.frames_per_second:.1f} frames/s; "
        f"face found {flags.face_found.mean():.1%}, pupil found {flags.usable.mean():.1%}{labelled}"
    )
    if problem:
        print(f"gaze-pipeline extract: WARNING: {problem}", file=sys.stderr)
    for name, path in paths.items():
        print(f"  {name:<14} {path}")
    return 0


def cmd_classify(args: argparse.Namespace) -> int:
    from gaze_pipeline import glances as gm
    from gaze_pipeline.classify import classify_video, read_gaze_model, write_classification
    from gaze_pipeline.warehouse.drives import data_dir
    from gaze_pipeline.warehouse.forget import withdrawn_warning

    # The model and the output folder are checked before the long pass over the video.
    writable_folder(args.out, "--out")
    model = read_gaze_model(args.model or data_dir() / "warehouse" / "gaze_model" / "model.forest")
    if warning := withdrawn_warning(model.path):  # kept by `gaze-pipeline forget --keep-models`
        print(warning, file=sys.stderr)
    method = None if args.method == "model" else args.method
    result = classify_video(
        args.video, model, method, front_end=args.vision, centre_first_s=args.centre_first_s,
        progress=not args.quiet, scheme=coding.scheme_of(args),
    )  # fmt: skip
    paths = write_classification(result, args.out, Path(args.video).name, args.video)
    flags, d, m = result.tables.pruning_flags, result.decisions, result.metrics
    kept = f"{d.kept.mean():.1%}" if len(d) else "none"
    print(
        f"{args.video}: {len(flags)} frames at {result.frames_per_second:.1f} frames/s; face found "
        f"{flags.face_found.mean():.1%}, decisions on {flags.usable.mean():.1%} of frames, {kept} of "
        "them kept"
    )
    if m["coded_s"] > 0:
        print(
            f"{gm.describe_eyes_off_road(m)} ({gm.DEFAULT_METHOD} glances; model trained on "
            f"{len(model.drivers)} drivers)"
        )
    else:
        print(gm.describe_eyes_off_road(m), file=sys.stderr)
    for name, path in paths.items():
        print(f"  {name:<10} {path}")
    return 0


def cmd_synth(args: argparse.Namespace) -> int:
    from gaze_pipeline.synth import render_population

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
    )
    frames = sum(d.frames for d in drives)
    cpu = sum(d.seconds_spent for d in drives)
    print(
        f"rendered {len(drives)} drives ({frames} frames, {frames / max(cpu, 1e-9):.0f} frames/s per core) "
        f"into {args.out}"
    )
    return 0


def _dagster_env() -> dict[str, str]:
    """The environment for Dagster: a persistent, absolute DAGSTER_HOME (data/dagster_home unless set)
    holding the project's dagster.yaml."""
    import shutil

    from gaze_pipeline.vision.previews import preview_policy
    from gaze_pipeline.warehouse.drives import data_dir

    preview_policy()  # a policy that does not exist: one line here, not the code location's traceback
    env = dict(os.environ)
    # Resolved once, here: the Dagster processes run from the project folder, where a relative
    # GAZE_DATA_DIR would name another folder.
    env["GAZE_DATA_DIR"] = str(data_dir())
    home = Path(env.get("DAGSTER_HOME") or data_dir() / "dagster_home").resolve()
    writable_folder(home, "DAGSTER_HOME")
    home.mkdir(parents=True, exist_ok=True)
    project_yaml = Path(__file__).resolve().parents[1] / "assets" / "dagster.yaml"
    if not (home / "dagster.yaml").exists() and project_yaml.is_file():
        shutil.copy(project_yaml, home / "dagster.yaml")
    env["DAGSTER_HOME"] = str(home)
    return env


def cmd_demo(args: argparse.Namespace) -> int:
    import subprocess
    import time

    from gaze_pipeline.synth import render_population
    from gaze_pipeline.warehouse.drives import data_dir

    start = time.perf_counter()
    drives = data_dir() / "drives"
    for folder, what in ((data_dir(), "the data folder (GAZE_DATA_DIR)"), (drives, "its drives folder")):
        if folder.exists() and not folder.is_dir():
            raise UsageError(f"{folder}: {what} is a file; remove it or set GAZE_DATA_DIR to a folder")
    writable_folder(data_dir() / "warehouse", "the warehouse folder")
    env = _dagster_env() | {"GAZE_PRESET": args.preset, "GAZE_EYELIDS": args.eyelids}  # checked first
    if not drives.is_dir() or not any(p.is_dir() and not p.name.startswith(".") for p in drives.iterdir()):
        print(f"rendering {args.drivers} sample drives of {args.seconds:g} s into {drives}")
        render_population(args.drivers, args.seconds, args.seed, drives, progress=not args.quiet)
    else:
        print(f"using the drives already in {drives}")
    env["GAZE_NORMALISATION"] = args.normalisation
    env["GAZE_VISION"] = args.vision
    print(f"materializing the asset graph on the Dagster instance in {env['DAGSTER_HOME']}")
    cmd = [sys.executable, "-m", "assets.demo", "--jobs", str(args.jobs)]
    cmd += ["--vision-only"] if args.vision_only else []
    status = subprocess.run(cmd, env=env, cwd=Path(__file__).resolve().parents[1]).returncode
    print(f"demo finished in {time.perf_counter() - start:.0f} s; browse the runs with: gaze-pipeline dev")
    return status


DEV_DESCRIPTION = """\
Start the Dagster UI on the project's persistent instance: DAGSTER_HOME is data/dagster_home
(unless set; GAZE_DATA_DIR moves data/), and `dagster dev -w workspace.yaml` runs with every other
argument passed on to it, for example

  gaze-pipeline dev -h 127.0.0.1 -p 3001    # -h is dagster dev's --host, not help

Runs print at INFO (python_logs in assets/dagster.yaml, which a new DAGSTER_HOME gets).
The options of dagster dev follow.
"""


def _dagster() -> str:
    # The dagster beside this interpreter, so an unactivated virtual environment works too.
    beside = Path(sys.executable).with_name("dagster")
    return str(beside) if beside.is_file() else "dagster"


def dev_command(extra: list[str]) -> list[str]:
    """The ``dagster dev`` command line that ``gaze-pipeline dev EXTRA...`` runs."""
    workspace = Path(__file__).resolve().parents[1] / "workspace.yaml"
    return [_dagster(), "dev", "-w", str(workspace), *extra]


def cmd_dev(args: argparse.Namespace) -> int:
    import subprocess

    if "--help" in args.extra:
        print(args.dev_help(), flush=True)
        return subprocess.run([_dagster(), "dev", "--help"]).returncode
    env = _dagster_env()
    if warning := open_ui_warning(args.extra):
        print(warning, file=sys.stderr, flush=True)
    print(f"DAGSTER_HOME={env['DAGSTER_HOME']}", flush=True)
    os.chdir(Path(__file__).resolve().parents[1])
    command = dev_command(args.extra)
    os.execvpe(command[0], command, env)


def _add_locate(sub) -> None:
    p = sub.add_parser(
        "locate",
        help="find faces, 68 landmarks and both pupils in still images; one JSON line per image",
        description="Print one JSON object per image: {image, faces: [{box, score, landmarks, pupils}]}. "
        "'right' is the person's right eye (image left, landmarks 36-41). Pixel coordinates, x = column. "
        "An image that cannot be read, or is truncated, gets {image, faces: [], error} and the exit "
        "status is 1.",
    )
    p.add_argument("images", nargs="+", type=Path, metavar="IMAGE")
    p.add_argument(
        "--draw",
        type=Path,
        metavar="DIR",
        help="write DIR/<image>.png with landmarks, pupils and the six pupil-detection steps",
    )
    _vision_arg(p)
    _method_arg(p)
    p.add_argument(
        "--upsample",
        type=NONNEGATIVE_INT,
        default=1,
        help="HOG pyramid upsampling; 1 finds faces down to ~40 px (default 1)",
    )
    p.add_argument("--threshold", type=_finite, default=0.0, help="minimum HOG-SVM face score (default 0)")
    p.add_argument(
        "--cnn",
        action="store_true",
        help="where HOG finds no face, try dlib's CNN face detector (about 2 s a photo on 2 cores)",
    )
    p.set_defaults(func=cmd_locate)


def _video_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("video", type=Path, metavar="VIDEO", help="any video OpenCV can read (mp4, avi, mkv)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")


def _add_extract(sub) -> None:
    p = sub.add_parser(
        "extract",
        help="run face detection, alignment, pupil detection and features over a video; write Parquet",
        description="Write DIR/landmarks.parquet, pupils.parquet, pruning_flags.parquet and features.parquet "
        "(columns documented in gaze_pipeline/warehouse/schema.py).",
    )
    _video_args(p)
    p.add_argument(
        "--glances",
        type=Path,
        metavar="FILE",
        help="glance annotations to label the frames: glances.csv (start_s,end_s,label), an ELAN .eaf, a "
        "BORIS .boris project or tabular export (.tsv/.csv)",
    )
    coding.add_import_args(p)
    _vision_arg(p)
    _method_arg(p)
    p.add_argument(
        "--profile-every",
        type=NONNEGATIVE_INT,
        default=0,
        metavar="N",
        help="beyond the paper: where HOG finds no face, try dlib's CNN detector on every N-th such frame "
        "for a face turned past HOG's reach (three-quarter profile). Costs ~0.1-0.5 s a try on 2 cores: "
        "on the shared real clips N=10 ran at 0.7x naive's speed on a profile clip (default 0: off)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_extract)


def _add_classify(sub) -> None:
    p = sub.add_parser(
        "classify",
        help="gaze for one video nobody annotated, from the trained gaze_model: decisions, glances, "
        "eyes-off-road summary",
        description="Run face detection, alignment, pupil detection and features over VIDEO, classify every "
        "usable frame with the saved gaze_model (the forest trained on every eligible annotated driver), and "
        "segment the decisions into glances with the glance HMM whose prior the model keeps. Writes "
        "DIR/decisions.parquet (frame, timestamp_s, region, confidence, kept, proba_<region>), "
        "DIR/glances.parquet (region, start_s, end_s, duration_s; posterior decoding), DIR/timeline.png, and "
        "DIR/glances.eaf and DIR/glances.boris (tiers or subjects 'posterior' and 'kept', linked to VIDEO) "
        "for a coder to correct in ELAN or BORIS, and prints the eyes-off-road summary.",
    )
    _video_args(p)
    p.add_argument(
        "--model",
        type=Path,
        metavar="PATH",
        help="a gaze_model file (default: the warehouse's, $GAZE_DATA_DIR/warehouse/gaze_model/model.forest; "
        "`gaze-pipeline demo` or materializing gaze_model makes it)",
    )
    p.add_argument(
        "--method",
        choices=("model", *METHODS),
        default="model",
        help="pupil detection; default 'model', the one the model's training features used. Another one "
        "is refused before the pass (its features are not the ones the forest learned): name it only to "
        "check that a model was trained on it",
    )
    _vision_arg(p, default=None)
    p.add_argument(
        "--centre-first-s",
        type=POSITIVE_FLOAT,
        metavar="S",
        help="with a driver_median model, centre the features on the video's first S seconds only, as a "
        "system deciding during the drive must (default: the whole video; benchmarks/centring_window.py "
        "measures the cost)",
    )
    coding.add_scheme_arg(p, "the run's; a model trained on another is refused (default: the paper's)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_classify)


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
    p.add_argument("--jobs", type=POSITIVE_INT, help="drivers rendered in parallel (default: CPU count)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_synth)


def _preset_help() -> str:
    """Each preset of :data:`gaze_pipeline.learning.PRESETS` in a few words, from its own fields."""

    def words(preset) -> str:
        if preset.stop_se is None:
            repeats = f"{preset.repeats} repeats"
        elif preset.stop_spread is not None:
            repeats = (
                f"{preset.min_repeats}-{preset.repeats} repeats per feature set, until the forests' standard "
                f"error is {preset.stop_spread:g} of each table figure's spread between drivers"
            )
        else:
            repeats = (
                f"{preset.min_repeats}-{preset.repeats} repeats per feature set, until its mean accuracy's "
                f"standard error is below {100 * preset.stop_se:g} points"
            )
        return f"{preset.n_estimators} trees of depth {preset.max_depth}, {repeats}"

    return "; ".join(f"{name}: {words(preset)}" for name, preset in sorted(PRESETS.items()))


def _add_demo(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="render sample drives if data/drives is empty, then materialize the whole asset graph",
        description="On a fresh install: render sample drives into data/drives (unless drives are there), "
        "then materialize every asset through Dagster on the persistent instance in data/dagster_home, so "
        "`gaze-pipeline dev` shows the runs afterwards. GAZE_DATA_DIR moves data/ elsewhere.",
    )
    p.add_argument("--drivers", type=POSITIVE_INT, default=6, help="sample drivers to render (default 6)")
    p.add_argument(
        "--seconds", type=POSITIVE_FLOAT, default=60.0, help="length of each sample drive (default 60)"
    )
    p.add_argument("--seed", type=NONNEGATIVE_INT, default=0, help="sample population seed (default 0)")
    p.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default="quick",
        help=f"evaluation preset: {_preset_help()}",
    )
    p.add_argument(
        "--eyelids",
        choices=EYELIDS,
        default="head",
        help="which pose the eye-contour landmarks 36-47 count toward: head (the paper; head pose is all "
        "68 landmarks) or eye (head pose is the 56 others, so the lids' following of the eyes counts "
        "as eye pose)",
    )
    p.add_argument(
        "--normalisation",
        choices=NORMALISATIONS,
        default=DEFAULT_NORMALISATION,
        help="how features are made comparable across drivers: driver_median (the default, beyond the paper: "
        "each feature minus the driver's median over its drive) or paper (the paper's box normalisation, "
        "exactly)",
    )
    _vision_arg(p)
    p.add_argument("--jobs", type=POSITIVE_INT, default=2, help="drivers processed at once (default 2)")
    p.add_argument(
        "--vision-only",
        action="store_true",
        help="stop after the vision pass, the features and the roster: no forests, decisions or report "
        "(to look at the vision on new drives, or for a benchmark that runs its own evaluation)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_demo)


def _add_dev(sub) -> None:
    # No -h/--help of its own: -h is dagster dev's --host, and --help shows dagster dev's options too.
    p = sub.add_parser(
        "dev",
        add_help=False,
        help="start the Dagster UI on the project's persistent instance; dagster dev's options pass "
        "through (gaze-pipeline dev --help lists them)",
        usage="gaze-pipeline dev [DAGSTER DEV OPTIONS]",
        description=DEV_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.set_defaults(func=cmd_dev, dev_help=p.format_help)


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
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and args.command != "dev":
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.extra = extra  # dev passes them on to dagster dev
    try:
        return args.func(args)
    # and plain ValueError, which the library's checks of its own arguments (sizes, counts) raise.
    except (GazePipelineError, ValueError) as err:
        print(f"gaze-pipeline {args.command}: error: {err}", file=sys.stderr)
        return 2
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


if __name__ == "__main__":
    sys.exit(main())
