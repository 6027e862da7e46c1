"""The command line's side of annotation files: the options that say where a file's glances are,
and ``gaze-pipeline agree``."""

import argparse
import sys
from pathlib import Path

from gaze_pipeline.agreement import TRANSITION_TOLERANCE_S
from gaze_pipeline.annotation_files import SETTINGS_FILE, ImportSettings, load_settings
from gaze_pipeline.errors import GlanceError

AGREE_DESCRIPTION = """\
Compare two codings of one drive: two annotation files (glances.csv, ELAN .eaf, BORIS .boris or a
BORIS tabular export, in any mix), or two tiers of one .eaf (give one file and --tier-a, --tier-b).
Codes are compared as written (no coding scheme needed); --regions maps them to the regions of the
project's coding scheme first ($GAZE_SCHEME, else the paper's 6 regions), --scheme FILE to another
scheme's regions. Frames are sampled
at the video's rate (--video) or at --fps; a frame only one coding covers counts as '(uncoded)' in
the other, a frame neither covers is left out.

Prints 'kappa K' (per-frame Cohen's kappa), the percent agreement, the share of glance transitions
that agree (same codes, within --tolerance seconds) and the confusion matrix of frames.
"""


def add_import_args(parser: argparse.ArgumentParser) -> None:
    """The options that say where in an annotation file the glances are."""
    g = parser.add_argument_group("where the glances are in an ELAN or BORIS file")
    g.add_argument(
        "--settings",
        type=Path,
        metavar="TOML",
        help=f"an {SETTINGS_FILE} (tier, observation, subject, behaviours, [aliases], check_media); the "
        "options below override it",
    )
    g.add_argument("--tier", help="ELAN: the tier of glances (default: the only tier with annotations)")
    g.add_argument("--observation", help="BORIS: the observation id (default: the only one)")
    g.add_argument("--subject", help="BORIS: the subject ('' for no focal subject; default: the only one)")
    g.add_argument(
        "--behaviours",
        metavar="CODE,CODE",
        help="BORIS: the behaviour codes that are glances (default: every state event)",
    )


def add_scheme_arg(parser: argparse.ArgumentParser, what: str) -> None:
    """``--scheme FILE``: a coding scheme file (``gaze_pipeline/schemes/paper.toml`` documents it)."""
    parser.add_argument(
        "--scheme",
        type=Path,
        metavar="TOML",
        help=f"a coding scheme file (gaze_pipeline/schemes/paper.toml, the default, documents the format): "
        f"{what}",
    )


def scheme_of(args: argparse.Namespace):
    """The ``--scheme`` file's :class:`~gaze_pipeline.scheme.CodingScheme`, else the project's
    (``$GAZE_SCHEME``, else the paper's)."""
    from gaze_pipeline.scheme import active_scheme, read_scheme

    return read_scheme(args.scheme) if args.scheme else active_scheme()


def import_settings(args: argparse.Namespace, tier: str | None = None) -> ImportSettings:
    """:class:`ImportSettings` from ``--settings`` and the options (``tier`` overrides ``--tier``)."""
    if args.settings is not None and not args.settings.is_file():
        raise GlanceError(f"--settings {args.settings}: no such file")
    base = load_settings(args.settings) if args.settings else ImportSettings()
    given = {
        "tier": tier if tier is not None else args.tier,
        "observation": args.observation,
        "subject": args.subject,
        "behaviours": tuple(b.strip() for b in args.behaviours.split(",")) if args.behaviours else None,
    }
    values = {k: getattr(base, k) for k in ("tier", "observation", "subject", "behaviours")}
    values |= {k: v for k, v in given.items() if v is not None}
    return ImportSettings(**values, aliases=base.aliases, check_media=base.check_media)


def glances_of_args(args: argparse.Namespace, duration_s: float, scheme=None):
    """``--glances`` read with the options (``None`` without it), checked against the video's length,
    in ``scheme`` (default the paper's)."""
    from gaze_pipeline.annotation_files import read_annotations
    from gaze_pipeline.scheme import DEFAULT_SCHEME

    if not args.glances:
        return None
    return read_annotations(
        args.glances, import_settings(args), scheme or DEFAULT_SCHEME, video=args.video, duration_s=duration_s
    )


def cmd_agree(args: argparse.Namespace) -> int:
    from gaze_pipeline.agreement import compare_codings
    from gaze_pipeline.annotation_files import read_annotations

    b_path = args.b or args.a
    if args.b is None and (args.tier_a is None or args.tier_b is None):
        raise GlanceError(
            f"{args.a}: one file given: compare two of its tiers with --tier-a NAME --tier-b NAME, or give "
            "a second file"
        )
    if (args.video is None) == (args.fps is None):
        raise GlanceError("give the video (--video PATH) or its frame rate (--fps N), one of them")
    fps, duration = args.fps, None
    if args.video is not None:
        from gaze_pipeline.vision.video import probe_video

        info = probe_video(args.video)
        fps, duration = info.fps, info.frame_count / info.fps
    scheme = scheme_of(args) if args.scheme or args.regions else None
    codings = []
    for path, tier in ((args.a, args.tier_a), (b_path, args.tier_b)):
        glances = read_annotations(path, import_settings(args, tier), scheme, args.video, duration)
        codings.append(glances)
        named = tier or args.tier
        where = f" tier {named!r}" if named and Path(path).suffix.lower() == ".eaf" else ""
        print(f"{'AB'[len(codings) - 1]}: {path}{where}: {len(glances.label)} intervals")
    mapping = scheme.region_of_label if scheme is not None else None
    result = compare_codings(*codings, fps, duration, mapping, args.tolerance)
    what = f"regions of scheme {scheme.name!r}" if scheme is not None else "codes as written"
    print(f"frames compared: {result.frames} at {fps:g} frames/s ({what}; frames either coding covers)")
    print(f"kappa {result.kappa:.4f}")
    print(f"percent agreement {result.percent:.1f}%")
    share = result.transition_agreement
    print(
        f"transitions agreeing within {result.tolerance_s:g} s: "
        + (f"{100 * share:.1f}%" if share == share else "none to compare (no transition in either)")
        + f" ({result.transitions_matched} matched; {result.transitions_a} in A, {result.transitions_b} in B)"
    )
    print("confusion matrix (frames; rows A, columns B):")
    print(result.confusion.to_string())
    return 0


def add_agree(sub, positive_float) -> None:
    """Register ``agree`` on the CLI's subparsers."""
    p = sub.add_parser(
        "agree",
        help="inter-coder agreement of two codings of one drive: per-frame Cohen's kappa, percent "
        "agreement, transitions, confusion matrix",
        description=AGREE_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("a", type=Path, metavar="A", help="the first coding")
    p.add_argument("b", type=Path, metavar="B", nargs="?", help="the second coding (default: A again)")
    p.add_argument("--video", type=Path, help="the video coded: its frame rate and length")
    p.add_argument("--fps", type=positive_float, help="frames per second to sample at, without the video")
    p.add_argument("--tier-a", help="ELAN: A's tier (default --tier)")
    p.add_argument("--tier-b", help="ELAN: B's tier (default --tier)")
    p.add_argument(
        "--regions",
        action="store_true",
        help="check the codes against the project's coding scheme ($GAZE_SCHEME, else the paper's) and "
        "compare its regions",
    )
    add_scheme_arg(
        p, "check the codes against its labels and aliases, compare its regions (implies --regions)"
    )
    p.add_argument(
        "--tolerance",
        type=positive_float,
        default=TRANSITION_TOLERANCE_S,
        metavar="S",
        help=f"transitions this close (seconds) agree (default {TRANSITION_TOLERANCE_S:g}: about "
        "the head's lag behind the eyes in a gaze shift; benchmarks/agreement_shift.py prints the share "
        "at other shifts)",
    )
    add_import_args(p)
    p.set_defaults(func=cmd_agree)


def cmd_rank(args: argparse.Namespace) -> int:
    from gaze_pipeline.ranking import rank_for_annotation
    from gaze_pipeline.warehouse.drives import data_dir, roster_annotated
    from gaze_pipeline.warehouse.partitions import read_partition

    root = args.warehouse or data_dir() / "warehouse"
    roster_path = root / "driver_roster.parquet"
    if not roster_path.is_file():
        raise GlanceError(
            f"{roster_path}: no driver roster; materialize the asset graph first (gaze-pipeline demo, or the "
            "sensor), or give the warehouse with --warehouse DIR"
        )
    import pandas as pd

    annotated = roster_annotated(pd.read_parquet(roster_path))
    drivers = sorted(annotated.index) if args.all else sorted(annotated.index[~annotated.to_numpy()])
    decisions, missing = {}, []
    for d in drivers:
        try:
            decisions[d] = read_partition(root, "gaze_decisions", d)[0]
        except FileNotFoundError:
            missing.append(d)
    if not decisions:
        what = "drivers" if args.all else "unannotated drivers"
        print(f"no {what} with gaze_decisions in {root}: nothing to rank", file=sys.stderr)
        return 1
    table = rank_for_annotation(decisions)
    print(f"{len(table)} drives, most worth annotating first (mean entropy of the forest's votes per frame):")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    if missing:
        print(
            f"no gaze_decisions yet for {', '.join(missing)}: materialize them to rank them", file=sys.stderr
        )
    return 0


def add_rank(sub) -> None:
    """Register ``rank`` on the CLI's subparsers."""
    p = sub.add_parser(
        "rank",
        help="the unannotated drives, most worth annotating first (the model's uncertainty on each)",
        description="Order the drives nobody annotated by how unsure the trained model is on them: the mean "
        "over a drive's usable frames of the normalised entropy of the forest's class probabilities "
        "(gaze_decisions' proba_<region>), with the share of decisions the paper's pruning drops beside it. "
        "Annotate from the top (gaze_pipeline/ranking.py says why the rule is sound; "
        "benchmarks/annotation_ranking.py measures it against random orders).",
    )
    p.add_argument("--warehouse", type=Path, metavar="DIR", help="default $GAZE_DATA_DIR/warehouse")
    p.add_argument("--all", action="store_true", help="rank the annotated drives too")
    p.set_defaults(func=cmd_rank)
