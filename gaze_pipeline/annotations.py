"""Glance annotations: the study's 11 labels, their intervals, and the paper's 6 gaze regions
(the default coding scheme's, :mod:`gaze_pipeline.scheme`).

A drive's ``glances.csv`` has a header ``start_s,end_s,label`` and one row per glance interval,
in seconds from the start of the video; intervals are half-open ``[start_s, end_s)``, sorted and
non-overlapping. Frames outside every interval have no label.
"""

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaze_pipeline.errors import GlanceError
from gaze_pipeline.scheme import DEFAULT_SCHEME

#: The study's 11 annotation labels, from the default coding scheme (``schemes/paper.toml``).
LABELS = DEFAULT_SCHEME.labels

#: The paper's 6 gaze regions, in its order.
REGIONS = DEFAULT_SCHEME.regions

#: The paper's 11 -> 6 mapping; labels absent here (uncodable, other) are excluded.
DEFAULT_REGION_OF_LABEL = dict(DEFAULT_SCHEME.region_of_label)


@dataclass(frozen=True)
class Glances:
    """Parsed glance intervals.

    Attributes
    ----------
    start_s, end_s : ndarray of shape (n,), float64
    label : tuple of str, length n
    """

    start_s: np.ndarray
    end_s: np.ndarray
    label: tuple[str, ...]

    def label_at(self, timestamps_s: np.ndarray) -> np.ndarray:
        """The label of each timestamp (``None`` outside every interval), as an object array."""
        timestamps_s = np.asarray(timestamps_s, dtype=np.float64)
        out = np.full(timestamps_s.shape, None, dtype=object)
        if not len(self.label):
            return out
        i = np.searchsorted(self.start_s, timestamps_s, side="right") - 1
        inside = (i >= 0) & (timestamps_s < self.end_s[np.clip(i, 0, None)])
        labels = np.array(self.label, dtype=object)
        out[inside] = labels[i[inside]]
        return out


def read_glances(path: str | Path, allowed: tuple[str, ...] | None = LABELS) -> Glances:
    """Read and validate a ``glances.csv`` (``allowed``: the labels allowed, default the study's;
    ``None`` allows any).

    Raises
    ------
    GlanceError
        On a missing column, a label outside :data:`LABELS`, a non-numeric or negative time, an
        empty or reversed interval, or an interval that overlaps the one before it.
    """
    path = Path(path)
    if path.is_dir():
        raise GlanceError(f"{path}: is a folder, not a glance annotation file (start_s,end_s,label)")
    try:
        raw = path.read_bytes()
    except FileNotFoundError as err:
        raise GlanceError(f"{path}: no such glance annotation file") from err
    except OSError as err:
        raise GlanceError(f"{path}: cannot read it ({err.strerror or err}); fix its permissions") from err
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark, as spreadsheets write, is fine
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise GlanceError(
            f"{path}:{line}: not UTF-8 text (byte 0x{raw[err.start]:02x}); save the file as UTF-8 CSV"
        ) from err
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise GlanceError(f"{path}:{line}: contains NUL bytes, so it is not a CSV text file")
    rows = csv.reader(text.splitlines())
    header = [h.strip() for h in next(rows, [])]
    if header != ["start_s", "end_s", "label"]:
        raise GlanceError(f"{path}:1: header must be 'start_s,end_s,label', got {','.join(header)!r}")
    starts, ends, labels = [], [], []
    for line_no, row in enumerate(rows, start=2):
        if not row or not "".join(row).strip():
            continue
        if len(row) != 3:
            raise GlanceError(f"{path}:{line_no}: expected 3 fields start_s,end_s,label, got {len(row)}")
        try:
            start, end = float(row[0]), float(row[1])
        except ValueError as err:
            raise GlanceError(f"{path}:{line_no}: start_s and end_s must be numbers, got {row[:2]}") from err
        label = row[2].strip()
        if allowed is not None and label not in allowed:
            raise GlanceError(f"{path}:{line_no}: unknown label {label!r}; use one of {', '.join(allowed)}")
        if not (0 <= start < end) or not np.isfinite(end):
            raise GlanceError(f"{path}:{line_no}: interval [{start}, {end}) is empty, reversed or negative")
        if ends and start < ends[-1] - 1e-9:
            raise GlanceError(
                f"{path}:{line_no}: interval starts at {start} s, before the previous one ends "
                f"({ends[-1]} s); intervals must be sorted and must not overlap"
            )
        starts.append(start)
        ends.append(end)
        labels.append(label)
    return Glances(np.array(starts, dtype=np.float64), np.array(ends, dtype=np.float64), tuple(labels))


#: Below this share of the video covered by glance intervals, the CLI warns and the warehouse's
#: ``glance_coverage`` check fails: the drive would give (almost) no labelled frames.
MIN_COVERAGE = 0.5


def coverage(glances: Glances, duration_s: float) -> float:
    """Share of ``[0, duration_s)`` that the intervals cover (0 for an empty video)."""
    if duration_s <= 0 or not len(glances.label):
        return 0.0
    covered = np.clip(glances.end_s, 0, duration_s) - np.clip(glances.start_s, 0, duration_s)
    return float(covered.sum() / duration_s)


def coverage_problem(glances: Glances, duration_s: float, path: str | Path) -> str | None:
    """A one-line warning when the intervals cover less than :data:`MIN_COVERAGE` of the video, or
    reach far past its end (times in another unit, or glances of another video), with the likely
    cause; ``None`` when they fit the video."""
    share = coverage(glances, duration_s)
    last = float(glances.end_s.max()) if len(glances.label) else 0.0
    beyond = last > 1.5 * duration_s + 1.0
    if share >= MIN_COVERAGE and not beyond:
        return None
    if not len(glances.label):
        why = "it has no intervals (only a header?)"
    elif glances.start_s.min() >= duration_s:
        why = (
            f"every interval starts after the video ends (the first at {glances.start_s.min():g} s); "
            "are the times in milliseconds instead of seconds?"
        )
    elif beyond:
        why = f"the intervals reach {last:g} s; are the times in milliseconds, or for another video?"
    else:
        why = "most frames fall outside every interval"
    return (
        f"{path}: glances cover {share:.1%} of the {duration_s:.1f}-s video (need {MIN_COVERAGE:.0%}, "
        f"within its length): {why}; frames outside every interval get no label and no region"
    )


def write_glances(path: str | Path, glances: Glances) -> None:
    """Write intervals in the ``glances.csv`` format."""
    lines = ["start_s,end_s,label"]
    lines += [f"{s:.3f},{e:.3f},{lab}" for s, e, lab in zip(glances.start_s, glances.end_s, glances.label)]
    Path(path).write_text("\n".join(lines) + "\n")


def region_of(labels: np.ndarray, mapping: dict[str, str] | None = None) -> np.ndarray:
    """Map study labels to the paper's regions; labels without a region (and ``None``) give ``None``."""
    mapping = DEFAULT_REGION_OF_LABEL if mapping is None else mapping
    return np.array([mapping.get(lab) if lab is not None else None for lab in labels], dtype=object)
