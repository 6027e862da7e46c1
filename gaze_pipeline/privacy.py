"""Participants' privacy on the command line: the warning of ``gaze-pipeline dev`` on a host other than
loopback, and ``gaze-pipeline forget`` (the withdrawal of a participant; its Dagster part is
``assets/forget.py``, run in a subprocess as ``demo`` runs ``assets.demo``). docs/privacy.md is the
whole story."""

import ipaddress
from pathlib import Path

FRONT_DOOR = "deploy/front-door/README.md"


def models_trained_with(warehouse: Path, driver: str) -> list[Path]:
    """The model files in the warehouse (``<table>/*.forest``) whose header names ``driver`` among
    the drivers they were trained on."""
    from gaze_pipeline.learning.forest_store import read_header

    return [
        path
        for path in sorted(Path(warehouse).glob("*/*.forest"))
        if driver in read_header(path).get("metadata", {}).get("drivers", [])
    ]


def dev_host(extra: list[str]) -> str:
    """The host ``dagster dev`` binds with these arguments (``-h``/``--host``; its default 127.0.0.1)."""
    host = "127.0.0.1"
    for i, arg in enumerate(extra):
        if arg in ("-h", "--host") and i + 1 < len(extra):
            host = extra[i + 1]
        elif arg.startswith("--host="):
            host = arg.split("=", 1)[1]
    return host


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:  # a host name: it may resolve to anything
        return False


def open_ui_warning(extra: list[str]) -> str | None:
    """The warning for ``gaze-pipeline dev EXTRA...`` when the UI would listen beyond loopback."""
    host = dev_host(extra)
    if is_loopback(host):
        return None
    return (
        f"WARNING: the Dagster UI will listen on {host}, beyond this machine, and it has no login: "
        "anyone who reaches the port can launch runs, wipe assets and read every preview. Keep it on "
        f"127.0.0.1 and put the front door with passwords in front of it ({FRONT_DOOR})."
    )


FORGET_DESCRIPTION = """\
Remove a participant who withdrew consent from everything the project wrote: every asset's partition
files and pictures in the warehouse; the driver's rows in the cross-driver tables (roster, results,
owlness, groups, screen, glance summary, report), which are rebuilt without it; its partition, its
runs and their event logs in the Dagster instance, and older runs whose events name it; then VACUUM,
so the bytes go and not only the rows. The model trained with the driver is deleted (gaze_model then
shows as needing a run) unless --keep-models. Other drivers' folds were trained with it too: their
rows are results, not personal data; they stay and show as stale. It lists what it removes and asks
first. Backups and copies made outside the project are out of its reach: docs/privacy.md.
"""


def cmd_forget(args) -> int:
    import subprocess
    import sys

    from gaze_pipeline.cli import _dagster_env
    from gaze_pipeline.warehouse.drives import check_driver_id

    check_driver_id(args.driver, "DRIVER")
    flags = [f for f in ("video", "keep_models", "dry_run", "yes") if getattr(args, f)]
    cmd = [sys.executable, "-m", "assets.forget", args.driver, *(f"--{f.replace('_', '-')}" for f in flags)]
    return subprocess.run(cmd, env=_dagster_env(), cwd=Path(__file__).resolve().parents[1]).returncode


def add_forget(sub) -> None:
    """The ``forget`` subcommand of ``gaze-pipeline``."""
    import argparse

    p = sub.add_parser(
        "forget",
        help="withdrawal: remove a driver from the warehouse, the Dagster instance and (--video) data/drives",
        description=FORGET_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("driver", metavar="DRIVER", help="the driver id (its drive folder's name)")
    p.add_argument("--video", action="store_true", help="remove its drive folder too (video, glances)")
    p.add_argument(
        "--keep-models",
        action="store_true",
        help="keep the model trained with it, marked: classify then warns that it was trained with a "
        "withdrawn participant",
    )
    p.add_argument("--dry-run", action="store_true", help="list what would go, remove nothing")
    p.add_argument("--yes", action="store_true", help="do not ask before removing")
    p.set_defaults(func=cmd_forget)
