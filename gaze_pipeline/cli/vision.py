"""``locate``, ``extract`` and ``classify``: the vision pass and the trained model on stills and videos."""

import argparse
import json
import sys
from pathlib import Path

import cv2

from gaze_pipeline.annotation_files import commands as coding
from gaze_pipeline.cli._common import (
    NONNEGATIVE_INT,
    POSITIVE_FLOAT,
    _finite,
    _method,
    _method_arg,
    _vision_arg,
    writable_folder,
)
from gaze_pipeline.vision.face import FaceDetector, StillFaceDetector
from gaze_pipeline.vision.pupil import METHODS
from gaze_pipeline.vision.video import ImageError, read_image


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
    scheme = coding.scheme_of(args)
    glances = coding.glances_of_args(args, duration, scheme)  # any annotation format, or None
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
        region_of_label=scheme.region_of_label,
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
    scheme = coding.scheme_of(args)
    result = classify_video(
        args.video, model, method, front_end=args.vision, centre_first_s=args.centre_first_s,
        progress=not args.quiet, scheme=scheme,
    )  # fmt: skip
    paths = write_classification(result, args.out, Path(args.video).name, args.video, scheme)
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
    coding.add_scheme_arg(p, "the labels and regions of --glances (default: $GAZE_SCHEME, else the paper's)")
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
    coding.add_scheme_arg(
        p, "the run's; a model trained on another is refused (default: $GAZE_SCHEME, else the paper's)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_classify)
