"""The command line's side of annotation files: the options that say where a file's glances are."""

import argparse
from pathlib import Path

from gaze_pipeline.annotation_files import SETTINGS_FILE, ImportSettings, load_settings
from gaze_pipeline.errors import GlanceError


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
