"""Stamps: every per-drive table carries, in its Parquet key-value metadata under ``gaze_pipeline``,
the drive's content hash and the id of the vision pass (the ``set``) it belongs to. Readers refuse
to join tables of different sets, naming what to rematerialize."""

import hashlib
import json
from pathlib import Path

import pyarrow.parquet as pq

from gaze_pipeline import __version__
from gaze_pipeline.errors import TableSetError

__all__ = ["STAMP_KEY", "check_stamps", "read_stamp", "set_id"]

STAMP_KEY = b"gaze_pipeline"


def set_id(content_hash: str, settings: dict) -> str:
    """The id of a vision pass: the same drive content and settings give the same id (so a rerun
    writes byte-identical files), anything else a different one."""
    blob = json.dumps({"content": content_hash, "settings": settings, "version": __version__}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def read_stamp(path: str | Path) -> dict | None:
    """A table's stamp, or ``None`` for a file written before stamps (or by something else)."""
    raw = (pq.read_schema(path).metadata or {}).get(STAMP_KEY)
    return json.loads(raw) if raw else None


def check_stamps(stamps: dict[str, dict | None], where: str, fix: str) -> dict:
    """The common stamp of tables that must belong to one set, else TableSetError naming them.

    ``stamps`` maps a table name to its stamp; ``where`` names the drive or folder; ``fix`` says
    what to rematerialize."""
    unstamped = [t for t, s in stamps.items() if s is None]
    if unstamped:
        raise TableSetError(
            f"{where}: {', '.join(unstamped)} carry no gaze_pipeline stamp (written by an older "
            f"gaze-pipeline, or not by it); {fix}"
        )
    sets = {t: s["set"] for t, s in stamps.items()}
    if len(set(sets.values())) > 1:
        detail = ", ".join(f"{t} of set {v}" for t, v in sets.items())
        drives = {s.get("content_hash", "")[:12] for s in stamps.values()}
        what = "different videos or glances" if len(drives) > 1 else "different vision passes or versions"
        raise TableSetError(f"{where}: tables from {what} ({detail}) cannot be joined; {fix}")
    return next(iter(stamps.values()))
