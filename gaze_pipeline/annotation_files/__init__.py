"""A lab's own annotation files: ELAN ``.eaf``, BORIS projects (``.boris``) and BORIS tabular event
exports (``.tsv``/``.csv``), read into the same :class:`~gaze_pipeline.annotations.Glances` as a
``glances.csv``, and the model's glances written back out for a coder to correct.

Which tier (ELAN), or which observation, subject and behaviours (BORIS) hold the glances, and how a
tool's codes map to the scheme's labels, is :class:`ImportSettings`; a drives folder keeps them in
``annotations.toml`` (:func:`load_settings`), set once by the operator. Every time becomes seconds
of the video: ELAN's milliseconds plus the linked video's ``TIME_ORIGIN``, BORIS's seconds minus the
observation's time offset. BORIS's state events, START and STOP, become intervals.

Everything that stops a file from being read raises :class:`~gaze_pipeline.errors.GlanceError`
with one line that names the file, the tier or observation, and what to change.
"""

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gaze_pipeline.annotations import LABELS, Glances, read_glances
from gaze_pipeline.errors import GlanceError
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme

#: The suffixes of the annotation files a drive may hold, besides ``glances.csv``.
SUFFIXES = (".eaf", ".boris", ".tsv", ".csv")

#: Annotations may end this far past the video's last frame (a coder's last click past the end).
END_TOLERANCE_S = 0.5


@dataclass(frozen=True)
class ImportSettings:
    """Where a file's glances are, and how its codes map to the scheme's labels.

    Attributes
    ----------
    tier : str, optional
        ELAN: the tier of glances; default the file's only tier with annotations.
    observation : str, optional
        BORIS: the observation id; default the only one, else the one whose media file has the
        video's name.
    subject : str, optional
        BORIS: the subject whose events are the glances (``""`` for "no focal subject"); default the
        only subject in the observation's events.
    behaviours : tuple of str, optional
        BORIS: the behaviour codes that are glances; default every state event of the ethogram.
    aliases : dict of str to str
        A tool's code -> the scheme's label (``"Forward" = "road"``); a code that is a label needs
        none.
    check_media : bool, default True
        Refuse a file linked to a video of another name than the drive's.
    second_tier, second_observation, second_subject : str, optional
        Where a second coder's coding of the drive is: in the drive's own file (its settings set one
        of these), or in its ``second_coder.*`` file (where they override ``tier``, ``observation``,
        ``subject``). See :meth:`second`.
    """

    tier: str | None = None
    observation: str | None = None
    subject: str | None = None
    behaviours: tuple[str, ...] | None = None
    aliases: dict[str, str] = field(default_factory=dict)
    check_media: bool = True
    second_tier: str | None = None
    second_observation: str | None = None
    second_subject: str | None = None

    @property
    def names_second(self) -> bool:
        """Whether these settings say where a second coding is (a ``second_*`` key is set)."""
        return any(v is not None for v in (self.second_tier, self.second_observation, self.second_subject))

    def second(self) -> "ImportSettings":
        """The settings that read the second coder's coding: ``second_tier``, ``second_observation``
        and ``second_subject`` in place of ``tier``, ``observation`` and ``subject`` where set."""
        values = {
            k: getattr(self, f"second_{k}") if getattr(self, f"second_{k}") is not None else getattr(self, k)
            for k in ("tier", "observation", "subject")
        }
        return ImportSettings(
            **values, behaviours=self.behaviours, aliases=self.aliases, check_media=self.check_media
        )


#: The name of the settings file in a drives folder (and, to override it, in one drive's folder).
SETTINGS_FILE = "annotations.toml"
_KEYS = {
    "tier": str, "observation": str, "subject": str, "behaviours": list, "aliases": dict,
    "second_tier": str, "second_observation": str, "second_subject": str,
}  # fmt: skip


def load_settings(*paths: str | Path) -> ImportSettings:
    """:class:`ImportSettings` from ``annotations.toml`` files, later ones overriding earlier ones;
    absent files are skipped.

    Raises
    ------
    GlanceError
        On TOML that does not parse, an unknown key, or a value of the wrong type.
    """
    values: dict = {}
    for path in map(Path, paths):
        if not path.is_file():
            continue
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
            raise GlanceError(f"{path}: not valid TOML ({err}); fix the file") from err
        for key, value in data.items():
            kind = bool if key == "check_media" else _KEYS.get(key)
            if kind is None:
                known = ", ".join([*_KEYS, "check_media"])
                raise GlanceError(f"{path}: unknown key {key!r}; the keys are {known}")
            if not isinstance(value, kind) or (
                kind in (list, dict) and not all(isinstance(v, str) for v in value)
            ):
                raise GlanceError(f"{path}: {key} must be {kind.__name__} of text, got {value!r}")
            if key == "aliases" and not all(isinstance(v, str) for v in value.values()):
                raise GlanceError(f"{path}: every alias maps a code to a label (text), got {value!r}")
            values[key] = tuple(value) if key == "behaviours" else value
    return ImportSettings(**values)


def glances_from_intervals(
    path: Path,
    where: str,
    start_s,
    end_s,
    codes,
    settings: ImportSettings,
    scheme: CodingScheme | None = DEFAULT_SCHEME,
    duration_s: float | None = None,
) -> Glances:
    """Check one coding's intervals and map its codes to the scheme's labels.

    Parameters
    ----------
    path : the file, for messages
    where : str
        The tier or observation, for messages (``tier 'Gaze'``).
    start_s, end_s : array-like of shape (n,), seconds of the video
    codes : sequence of str, length n
    scheme : CodingScheme, optional
        Its labels are the codes allowed, its aliases (then ``settings.aliases``) map codes to
        them; ``None`` keeps the codes as written (agreement needs no scheme).
    duration_s : float, optional
        The video's length: an interval past it is refused.

    Raises
    ------
    GlanceError
        On a code outside the scheme's labels (after the aliases), an empty or reversed interval, two that
        overlap, or one past the video's end.
    """
    start = np.asarray(start_s, dtype=np.float64)
    end = np.asarray(end_s, dtype=np.float64)
    aliases = (scheme.aliases if scheme is not None else {}) | settings.aliases
    mapped = [aliases.get(c, c) for c in codes]
    if scheme is not None:
        labels = scheme.labels
        for code, label, t in zip(codes, mapped, start):
            if label not in labels:
                listed = ", ".join(f"{k} = {v}" for k, v in aliases.items()) or "none"
                raise GlanceError(
                    f"{path}: {where}: code {code!r} (at {t:.3f} s) is not in the coding scheme "
                    f"{scheme.name!r}; recode it "
                    f"with one of the labels ({', '.join(labels)}) or map it with an alias under [aliases] "
                    f"in {SETTINGS_FILE} ('{code}' = \"<label>\"); aliases now: {listed}"
                )
    bad = ~(np.isfinite(start) & np.isfinite(end) & (end > start))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise GlanceError(
            f"{path}: {where}: annotation {codes[i]!r} [{start[i]:.3f}, {end[i]:.3f}) s is empty or "
            "reversed; give it a length, or delete it"
        )
    order = np.argsort(start, kind="stable")
    start, end = start[order], end[order]
    mapped = [mapped[i] for i in order]
    over = np.flatnonzero(start[1:] < end[:-1] - 1e-9)
    if len(over):
        i = int(over[0])
        raise GlanceError(
            f"{path}: {where}: annotations {mapped[i]!r} [{start[i]:.3f}, {end[i]:.3f}) s and "
            f"{mapped[i + 1]!r} [{start[i + 1]:.3f}, {end[i + 1]:.3f}) s overlap; a tier of glances codes "
            "one glance at a time: shorten one of them (or make the behaviours mutually exclusive in BORIS)"
        )
    if len(start) and start[0] < -1e-9:
        raise GlanceError(
            f"{path}: {where}: an annotation starts at {start[0]:.3f} s, before the video; check the time "
            "origin (ELAN) or the time offset (BORIS)"
        )
    if duration_s is not None and len(end) and end[-1] > duration_s + END_TOLERANCE_S:
        raise GlanceError(
            f"{path}: {where}: annotations reach {end[-1]:.3f} s, past the video's end at {duration_s:.3f} "
            "s: were milliseconds taken for seconds, or is this the coding of another video?"
        )
    return Glances(np.maximum(start, 0.0), end, tuple(mapped))


def read_annotations(
    path: str | Path,
    settings: ImportSettings | None = None,
    scheme: CodingScheme | None = DEFAULT_SCHEME,
    video: str | Path | None = None,
    duration_s: float | None = None,
) -> Glances:
    """A drive's glances from any supported file: ``glances.csv``, ``.eaf``, ``.boris`` or a BORIS
    tabular export (``.tsv``, or a ``.csv`` other than the project's own format).

    Parameters
    ----------
    path : the annotation file
    settings : ImportSettings, optional
    scheme : CodingScheme, optional
        The labels and aliases codes are read against; ``None`` keeps codes as written.
    video : path, optional
        The video the annotations code: a file linked to another video is refused, and a BORIS
        project's observation is found by its name.
    duration_s : float, optional
        The video's length, seconds: annotations past it are refused.

    Raises
    ------
    GlanceError
        One line naming the file (and tier, observation or line) and what to change.
    """
    from gaze_pipeline.annotation_files import boris, elan

    path = Path(path)
    settings = settings or ImportSettings()
    suffix = path.suffix.lower()
    if suffix == ".csv" and (not path.is_file() or _is_glances_csv(path)):  # its reader says what is wrong
        return read_glances(path, scheme.labels if scheme is not None else None)
    reader = {".eaf": elan.read_eaf, ".boris": boris.read_boris_project}.get(suffix)
    if reader is None and suffix in (".tsv", ".csv", ".txt"):
        reader = boris.read_boris_tabular
    if reader is None:
        raise GlanceError(
            f"{path}: not an annotation file this project reads; give glances.csv, an ELAN .eaf, a BORIS "
            ".boris project or a BORIS tabular events export (.tsv or .csv)"
        )
    video_name = Path(video).name if video is not None else None
    return reader(path, settings, scheme=scheme, video_name=video_name, duration_s=duration_s)


def _is_glances_csv(path: Path) -> bool:
    try:
        with path.open("rb") as f:
            first = f.readline().decode("utf-8-sig", "replace").strip()
    except OSError as err:
        raise GlanceError(f"{path}: cannot read it ({err.strerror or err})") from err
    # BORIS's exports open with "Observation id" (its header block) or "Time" (its columns).
    return not first.lower().lstrip('"').startswith(("observation", "time"))


def codings(path: str | Path) -> list[str]:
    """The names of the codings a file holds: an ``.eaf``'s tiers, or a BORIS file's observations
    (``observation id``); ``[]`` for a ``glances.csv``."""
    from gaze_pipeline.annotation_files import boris, elan

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".eaf":
        return elan.tier_names(path)
    if suffix == ".boris":
        return boris.observation_ids(path)
    return []


def glances_of_table(table, scheme: CodingScheme = DEFAULT_SCHEME) -> Glances:
    """A glance table's rows (``region``, ``start_s``, ``end_s``, as ``predicted_glances`` and
    ``classify`` write them) as :class:`~gaze_pipeline.annotations.Glances`, in time order, each
    region written as its label in ``scheme`` (:meth:`~gaze_pipeline.scheme.CodingScheme.label_of_region`;
    the paper's regions are their own labels), so a corrected file imports in the scheme."""
    table = table.sort_values("start_s")
    labels = tuple(scheme.label_of_region(r) for r in table.region.astype(str))
    return Glances(table.start_s.to_numpy(np.float64), table.end_s.to_numpy(np.float64), labels)


def write_for_correction(
    eaf_path: str | Path,
    boris_path: str | Path,
    codings: dict[str, Glances],
    video: str | Path | None,
    fps: float,
    duration_s: float,
    vocabulary: tuple[str, ...] = LABELS,
) -> dict[str, Path]:
    """The model's glances as files a coder opens with the video and corrects: an ``.eaf`` with a
    tier per coding and a BORIS project with a subject per coding, both with ``vocabulary`` as
    the codes to choose from and the video linked. Each file is written atomically.

    Once corrected and saved as the drive's ``glances.eaf`` (or ``glances.boris``), with ``tier``
    (or ``subject``) naming the corrected coding in ``annotations.toml``, the drive is annotated.
    """
    from gaze_pipeline.annotation_files.boris import write_boris_project
    from gaze_pipeline.annotation_files.elan import write_eaf

    return {
        "eaf": write_eaf(eaf_path, codings, vocabulary, video),
        "boris": write_boris_project(boris_path, codings, vocabulary, video, fps, duration_s),
    }
