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

from gaze_pipeline.annotation_files import SETTINGS_FILE, ImportSettings, load_settings, read_annotations
from gaze_pipeline.annotations import REGIONS, GlanceError, Glances
from gaze_pipeline.errors import DriveError, TableSetError
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme

#: The annotation files a drive folder may hold (one of them): the project's own format, an ELAN
#: file, a BORIS project, a BORIS tabular export (:mod:`gaze_pipeline.annotation_files`).
ANNOTATION_FILES = ("glances.csv", "glances.eaf", "glances.boris", "glances.tsv")

#: A second coder's coding of the drive, for inter-coder agreement (never trained on): a file of
#: any of the same formats. A second coding inside the drive's own file is named in its own
#: ``annotations.toml`` instead (``second_tier``, ``second_observation``, ``second_subject``).
SECOND_CODER_FILES = tuple(name.replace("glances", "second_coder") for name in ANNOTATION_FILES)

#: Suffixes of a drive's video file, ``video.<suffix>``.
VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov")


def find_video(drive_dir: str | Path) -> Path:
    """Return the single ``video.*`` file of a drive folder.

    Raises
    ------
    FileNotFoundError
        If the folder has no ``video.<mp4|avi|mkv|mov>``, or more than one.
    """
    drive_dir = Path(drive_dir)
    found = sorted(p for p in drive_dir.glob("video.*") if p.suffix.lower() in VIDEO_SUFFIXES)
    if len(found) != 1:
        what = "no" if not found else f"{len(found)}"
        raise FileNotFoundError(
            f"{drive_dir}: {what} video file(s) named video.{{{','.join(s[1:] for s in VIDEO_SUFFIXES)}}}; "
            "a drive folder holds exactly one"
        )
    return found[0]


DRIVER_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def data_dir() -> Path:
    """The data root: ``$GAZE_DATA_DIR``, else ``data/`` in the project checkout, else ``./data``."""
    if os.environ.get("GAZE_DATA_DIR"):
        return Path(os.environ["GAZE_DATA_DIR"]).expanduser().resolve()
    project = Path(__file__).resolve().parents[2]  # gaze_pipeline/warehouse/drives.py
    if (project / "pyproject.toml").is_file() and (project / "workspace.yaml").is_file():
        return project / "data"
    return Path.cwd().resolve() / "data"


def check_driver_id(key: str, what: str = "partition key") -> str:
    """``key`` if it is a valid driver id (1-64 letters, digits, ``_`` and ``-``), else DriveError.

    Every place where a driver id or partition key becomes a path calls this first, so a key such
    as ``../outside`` (added by hand through the UI or the API) never leaves the data root.
    """
    if not isinstance(key, str) or not DRIVER_ID.match(key):
        raise DriveError(
            f"{what} {key!r} is not a valid driver id (1-64 letters, digits, _ and -); delete that "
            "partition (Dagster UI: the asset's Partitions tab) and name drive folders with valid ids"
        )
    return key


def drive_folder(root: str | Path, driver_id: str) -> Path:
    """``root/<driver_id>``, after checking the id (:func:`check_driver_id`)."""
    return Path(root) / check_driver_id(driver_id)


def content_hash(paths: list[Path]) -> str:
    """SHA-256 over each file's name and bytes, in order.

    Raises
    ------
    DriveError
        If a file cannot be read (names it).
    """
    digest = hashlib.sha256()
    for path in paths:
        digest.update(path.name.encode())
        try:
            with path.open("rb") as f:
                for chunk in iter(lambda: f.read(1 << 20), b""):
                    digest.update(chunk)
        except OSError as err:
            raise DriveError(f"{path}: cannot read it ({err.strerror or err}); fix its permissions") from err
    return digest.hexdigest()


@dataclass(frozen=True)
class Drive:
    """A valid drive folder: its video and, on an annotated drive, its glance annotations
    (``glances.csv``, or one of :data:`ANNOTATION_FILES` and the ``annotations.toml`` settings that
    say where in it the glances are).

    A drive without annotations is *unannotated* (``glances`` is ``None``): it gets gaze from the
    model trained on the annotated drives, and is not used for training or evaluation.

    A drive may also be *coded twice* (:meth:`second_coding`): a second coder's coding only measures
    agreement, and is not one of the drive's :attr:`files`, so adding or correcting it reruns nothing
    and a fault in it leaves the drive's first coding, the one trained on and scored against, in use.
    """

    driver_id: str
    folder: Path
    video: Path
    glances: Path | None
    settings_files: tuple[Path, ...] = ()

    @property
    def annotated(self) -> bool:
        return self.glances is not None

    @property
    def files(self) -> list[Path]:
        """The files that make the drive: the video, then its annotations and their settings."""
        return [self.video] + ([self.glances, *self.settings_files] if self.glances is not None else [])

    @property
    def settings(self) -> ImportSettings:
        return load_settings(*self.settings_files)

    def read_glances(self, duration_s: float | None = None, scheme: CodingScheme = DEFAULT_SCHEME) -> Glances:
        """The drive's glances, from whichever annotation file it has (GlanceError if it has none or
        it does not read; ``duration_s``: the video's length, past which annotations are refused;
        ``scheme``: the coding scheme whose labels and aliases the codes must be)."""
        if self.glances is None:
            raise GlanceError(f"{self.folder}: unannotated (no {' or '.join(ANNOTATION_FILES)})")
        return read_annotations(self.glances, self.settings, scheme, video=self.video, duration_s=duration_s)

    def second_coding(self) -> Path | None:
        """The file of a second coder's coding of an annotated drive, ``None`` if it was coded once:
        its ``second_coder.*`` file (one of :data:`SECOND_CODER_FILES`), else its own annotation file
        when the drive's own ``annotations.toml`` names a second tier, observation or subject in it
        (the drives folder's ``annotations.toml`` says how every ``second_coder.*`` file is read, so
        its ``second_*`` keys do not make every drive coded twice).

        Raises
        ------
        DriveError
            On two second coders' files, or ``second_*`` keys that name no second coding (the first
            file is a ``glances.csv``, which holds one, or the key names the first's own tier).
        """
        if self.glances is None:
            return None
        found = [self.folder / n for n in SECOND_CODER_FILES if (self.folder / n).exists()]
        if len(found) > 1:
            raise DriveError(
                f"{self.folder}: {len(found)} second coders' files ({', '.join(p.name for p in found)}); a "
                "drive holds one: move the others away"
            )
        if found:
            return found[0]
        own = self.folder / SETTINGS_FILE
        mine = load_settings(own) if own.is_file() else ImportSettings()
        if not mine.names_second:
            return None
        if self.glances.suffix.lower() == ".csv":
            raise DriveError(
                f"{own}: second_* keys, but {self.glances.name} holds one coding: put the second coder's in "
                f"{SECOND_CODER_FILES[0]} (or another of {', '.join(SECOND_CODER_FILES[1:])})"
            )
        first, second = self.settings, self.settings.second()
        if (first.tier, first.observation, first.subject) == (
            second.tier,
            second.observation,
            second.subject,
        ):
            raise DriveError(
                f"{own}: the second coding is the first (tier {first.tier!r}, observation "
                f"{first.observation!r}, subject {first.subject!r}): name the second coder's"
            )
        return self.glances

    def read_second_coding(
        self, duration_s: float | None = None, scheme: CodingScheme | None = DEFAULT_SCHEME
    ) -> Glances | None:
        """The second coder's glances (``None`` on a drive coded once), read as :meth:`read_glances`
        with :meth:`ImportSettings.second` (``scheme`` ``None``: the codes as written).

        Raises
        ------
        DriveError
            As :meth:`second_coding`, or on a file that does not read (the line names it).
        """
        path = self.second_coding()
        if path is None:
            return None
        try:
            return read_annotations(
                path, self.settings.second(), scheme, video=self.video, duration_s=duration_s
            )
        except GlanceError as err:
            raise DriveError(str(err)) from err

    def content_hash(self) -> str:
        """SHA-256 of the video and the glance annotations: changes when either changes, and when
        an unannotated drive gains its ``glances.csv``.

        Raises DriveError (naming the file) if either cannot be read."""
        return content_hash(self.files)

    def fingerprint(self) -> list[int]:
        """Size and modification time (ns) of the video and the glances: cheap to read, and changed
        whenever the files are rewritten (or ``glances.csv`` appears), so the content hash is
        recomputed only then."""
        out = []
        for path in self.files:
            try:
                st = path.stat()
            except OSError as err:
                raise DriveError(f"{path}: cannot read it ({err.strerror or err})") from err
            out += [st.st_size, st.st_mtime_ns]
        return out


def open_drive(folder: str | Path, scheme: CodingScheme = DEFAULT_SCHEME) -> Drive:
    """Validate a drive folder; its annotations must be coded in ``scheme`` (default the paper's).

    Raises
    ------
    DriveError
        On a folder name that is not a valid driver id, a missing or ambiguous video, or a
        malformed ``glances.csv`` (with the file and line). Without ``glances.csv`` the drive is
        valid and unannotated.
    """
    folder = Path(folder)
    if not DRIVER_ID.match(folder.name) or ".." in folder.parts:
        raise DriveError(
            f"{folder}: '{folder.name}' is not a valid driver id (1-64 letters, digits, _ and -); "
            "rename the folder"
        )
    if not folder.is_dir():
        raise DriveError(f"{folder}: no such drive folder")
    try:
        video = find_video(folder)
    except (FileNotFoundError, OSError) as err:
        raise DriveError(str(err)) from err
    if not video.is_file():
        raise DriveError(f"{video}: is not a regular file; a drive folder holds one video file")
    try:
        with video.open("rb") as f:
            empty = not f.read(1)
    except OSError as err:
        raise DriveError(f"{video}: cannot read it ({err.strerror or err}); fix its permissions") from err
    if empty:
        raise DriveError(f"{video}: the video file is empty (0 bytes); copy the drive again")

    # A dangling link is an error, below.
    found = [folder / n for n in ANNOTATION_FILES if (folder / n).exists() or (folder / n).is_symlink()]
    if not found:
        return Drive(folder.name, folder, video, None)
    if len(found) > 1:
        raise DriveError(
            f"{folder}: {len(found)} annotation files ({', '.join(p.name for p in found)}); a drive holds "
            "one: move the others away"
        )
    settings = tuple(p for p in (folder.parent / SETTINGS_FILE, folder / SETTINGS_FILE) if p.is_file())
    drive = Drive(folder.name, folder, video, found[0], settings)
    try:
        drive.read_glances(scheme=scheme)
    except GlanceError as err:
        raise DriveError(str(err)) from err
    return drive


def scan_drives(
    root: str | Path, scheme: CodingScheme = DEFAULT_SCHEME
) -> tuple[list[Drive], list[tuple[Path, str]]]:
    """All drive folders under ``root``: the valid ones, and (folder, reason) for the others; the
    annotations are read in ``scheme`` (default the paper's).

    Hidden folders (a drive still being copied or rendered, ``.name``) are ignored. Each folder is
    judged on its own: whatever is wrong with one (an unreadable file, text that is not UTF-8, ...)
    puts it among the invalid ones with the reason, and the others go on.

    Raises
    ------
    DriveError
        If ``root`` exists but cannot be listed (a file, or no permission).
    """
    root = Path(root)
    valid, invalid = [], []
    if not root.exists():
        return valid, invalid
    try:
        entries = sorted(root.iterdir())
    except OSError as err:
        raise DriveError(
            f"{root}: cannot list the drives folder ({err.strerror or err}); it must be a readable folder"
        ) from err
    for folder in entries:
        if folder.name.startswith(".") or not folder.is_dir():
            continue
        try:
            valid.append(open_drive(folder, scheme))
        except DriveError as err:
            invalid.append((folder, str(err)))
        except Exception as err:  # one folder never stops the scan of the others
            invalid.append((folder, f"{folder}: cannot be read as a drive ({type(err).__name__}: {err})"))
    return valid, invalid


def driver_roster(
    features: pd.DataFrame,
    min_frames_per_region: int = 120,
    annotated: dict[str, bool | None] | None = None,
    regions: tuple[str, ...] = REGIONS,
) -> pd.DataFrame:
    """Per driver, usable frames per region and eligibility for training.

    Parameters
    ----------
    features : DataFrame
        Columns ``driver`` and ``region`` (usable frames only, as in the ``features`` table), and
        ``label`` if known.
    min_frames_per_region : int, default 120
        The paper's threshold: a driver needs this many usable frames in every one of the 6 regions.
    annotated : dict, optional
        Per driver, whether its drive has a ``glances.csv`` (the tables' stamps record it). A driver
        missing here, or ``None``, is annotated when some frame of it has a label.
    regions : tuple of str, default the paper's 6
        The coding scheme's regions, in order: a driver needs the frames in every one.

    Returns
    -------
    DataFrame
        One row per driver: ``driver``, ``frames_<region>`` for each region, ``usable_frames``,
        ``min_region_frames``, ``annotated`` (some frame has a glance label), ``eligible``
        (annotated, with enough frames in every region).
    """
    counts = (
        features.dropna(subset=["region"]).groupby(["driver", "region"]).size().unstack(fill_value=0)
        if len(features)
        else pd.DataFrame()
    )
    drivers = sorted(features.driver.unique()) if len(features) else []
    counts = counts.reindex(index=drivers, columns=list(regions), fill_value=0).astype(np.int64)
    out = counts.add_prefix("frames_").reset_index().rename(columns={"index": "driver"})
    out.insert(0, "driver", out.pop("driver"))
    out["usable_frames"] = (
        features.groupby("driver").size().reindex(drivers).to_numpy(np.int64) if len(features) else 0
    )
    out["min_region_frames"] = counts.min(axis=1).to_numpy() if len(counts) else np.array([], np.int64)
    labelled = features.label.notna() if "label" in features else features.region.notna()
    has_labels = labelled.groupby(features.driver).any() if len(features) else pd.Series(dtype=bool)
    has_labels = has_labels.reindex(drivers, fill_value=False)
    known = annotated or {}
    out["annotated"] = [bool(known[d]) if known.get(d) is not None else bool(has_labels[d]) for d in drivers]
    out["eligible"] = out.annotated & (out.min_region_frames >= min_frames_per_region)
    return out


def roster_annotated(roster: pd.DataFrame) -> pd.Series:
    """The roster's ``annotated`` column, by driver.

    Raises
    ------
    TableSetError
        If the roster lacks it (written by an older gaze-pipeline), saying to rematerialize it.
    """
    if "annotated" not in roster:
        raise TableSetError(
            "driver_roster has no annotated column (an older gaze-pipeline wrote it): materialize "
            "driver_roster again"
        )
    return pd.Series(roster.annotated.astype(bool).to_numpy(), index=roster.driver.astype(str))


#: Leave-one-driver-out needs a driver to hold out and at least one to train on.
MIN_ELIGIBLE = 2


def eligible_drivers(roster: pd.DataFrame, at_least: int = 0) -> list[str]:
    """The drivers :func:`driver_roster` marks eligible, sorted.

    Raises
    ------
    ValueError
        If fewer than ``at_least`` are (saying how to get more).
    """
    eligible = sorted(roster.driver[roster.eligible.astype(bool)].astype(str))
    if len(eligible) < at_least:
        raise ValueError(
            f"{len(eligible)} eligible driver(s) in driver_roster; leave-one-driver-out needs at least "
            f"{at_least} (add drives, or lower driver_roster's min_frames_per_region)"
        )
    return eligible


def why_not_eligible(roster: pd.DataFrame, driver: str) -> str | None:
    """Why ``driver`` is not eligible (not in the roster, unannotated, or too few frames in a
    region), or ``None``."""
    row = roster[roster.driver.astype(str) == driver]
    if row.empty:
        return (
            "not in driver_roster (no usable frame, no face with both pupils; or the roster is older than "
            "the drive: materialize driver_roster)"
        )
    if bool(row.eligible.iloc[0]):
        return None
    if "annotated" in row and not bool(row.annotated.iloc[0]):
        return (
            "unannotated (no glances.csv): not trained on or scored; its gaze comes from the forest "
            "of every eligible driver"
        )
    return f"{int(row.min_region_frames.iloc[0])} usable frames in its sparsest region"
