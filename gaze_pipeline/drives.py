"""Drive folders on disk: where they live, whether they are valid, and what they contain.

The folder layout is documented in :mod:`gaze_pipeline.synth`. The data root holds ``drives/``,
``warehouse/`` and ``dagster_home/``; it is the project's ``data/`` unless ``GAZE_DATA_DIR`` names
another folder.
"""

import hashlib
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .glances import REGIONS, GlanceError, read_glances
from .video import find_video

DRIVER_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def data_dir() -> Path:
    """The data root: ``$GAZE_DATA_DIR``, else ``data/`` in the project checkout, else ``./data``."""
    if os.environ.get("GAZE_DATA_DIR"):
        return Path(os.environ["GAZE_DATA_DIR"]).expanduser().resolve()
    project = Path(__file__).resolve().parents[1]
    if (project / "pyproject.toml").is_file() and (project / "workspace.yaml").is_file():
        return project / "data"
    return Path.cwd().resolve() / "data"


class DriveError(ValueError):
    """A drive folder that cannot be processed; the message names the folder and says what to fix."""


@dataclass(frozen=True)
class Drive:
    """A valid drive folder."""

    driver_id: str
    folder: Path
    video: Path
    glances: Path

    def content_hash(self) -> str:
        """SHA-256 of the video and the glance annotations: changes when either changes."""
        digest = hashlib.sha256()
        for path in (self.video, self.glances):
            digest.update(path.name.encode())
            with path.open("rb") as f:
                for chunk in iter(lambda: f.read(1 << 20), b""):
                    digest.update(chunk)
        return digest.hexdigest()


def open_drive(folder: str | Path) -> Drive:
    """Validate a drive folder.

    Raises
    ------
    DriveError
        On a folder name that is not a valid driver id, a missing or ambiguous video, or a missing
        or malformed ``glances.csv`` (with the file and line).
    """
    folder = Path(folder)
    if not DRIVER_ID.match(folder.name):
        raise DriveError(f"{folder}: '{folder.name}' is not a valid driver id (letters, digits, _ and -)")
    try:
        video = find_video(folder)
    except FileNotFoundError as err:
        raise DriveError(str(err)) from err
    glances = folder / "glances.csv"
    if not glances.is_file():
        raise DriveError(f"{folder}: no glances.csv (start_s,end_s,label) beside the video")
    try:
        read_glances(glances)
    except GlanceError as err:
        raise DriveError(str(err)) from err
    return Drive(folder.name, folder, video, glances)


def scan_drives(root: str | Path) -> tuple[list[Drive], list[tuple[Path, str]]]:
    """All drive folders under ``root``: the valid ones, and (folder, reason) for the others.

    Hidden folders (a drive still being copied or rendered, ``.name``) are ignored.
    """
    root = Path(root)
    valid, invalid = [], []
    if not root.is_dir():
        return valid, invalid
    for folder in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        try:
            valid.append(open_drive(folder))
        except DriveError as err:
            invalid.append((folder, str(err)))
    return valid, invalid


def driver_roster(features: pd.DataFrame, min_frames_per_region: int = 120) -> pd.DataFrame:
    """Per driver, usable frames per region and eligibility for training.

    Parameters
    ----------
    features : DataFrame
        Columns ``driver`` and ``region`` (usable frames only, as in the ``features`` table).
    min_frames_per_region : int, default 120
        The paper's threshold: a driver needs this many usable frames in every one of the 6 regions.

    Returns
    -------
    DataFrame
        One row per driver: ``driver``, ``frames_<region>`` for each region, ``usable_frames``,
        ``min_region_frames``, ``eligible``.
    """
    counts = (
        features.dropna(subset=["region"]).groupby(["driver", "region"]).size().unstack(fill_value=0)
        if len(features)
        else pd.DataFrame()
    )
    drivers = sorted(features.driver.unique()) if len(features) else []
    counts = counts.reindex(index=drivers, columns=list(REGIONS), fill_value=0).astype(np.int64)
    out = counts.add_prefix("frames_").reset_index().rename(columns={"index": "driver"})
    out.insert(0, "driver", out.pop("driver"))
    out["usable_frames"] = counts.sum(axis=1).to_numpy()
    out["min_region_frames"] = counts.min(axis=1).to_numpy() if len(counts) else np.array([], np.int64)
    out["eligible"] = out.min_region_frames >= min_frames_per_region
    return out
