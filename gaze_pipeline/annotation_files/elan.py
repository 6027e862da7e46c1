"""ELAN ``.eaf`` files, read and written with pympi-ling (made for this format).

ELAN keeps times in integer milliseconds on its own timeline; a linked video's ``TIME_ORIGIN`` (ms)
is the media time at the timeline's 0, so a video time is ``time_ms + TIME_ORIGIN``. Reference
(symbolic) tiers take their times from the aligned annotation their chain of parents ends at;
pympi-ling 1.71's own look-up stops short on a symbolic tier under an ``Included_In`` tier, so the
chain is followed here.
"""

import os
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import unquote, urlparse

from pympi import Elan

from gaze_pipeline.annotation_files import SETTINGS_FILE, ImportSettings, glances_from_intervals
from gaze_pipeline.annotations import LABELS, Glances
from gaze_pipeline.errors import GlanceError
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme
from gaze_pipeline.warehouse.atomic import write_atomic

#: The linguistic type and controlled vocabulary of the tiers the project writes.
LINGUISTIC_TYPE = "gaze-glance"
VOCABULARY = "gaze-scheme"


def open_eaf(path: str | Path) -> Elan.Eaf:
    """Parse an ``.eaf``.

    Raises
    ------
    GlanceError
        If the file is missing, is not well-formed XML (with the line and column), or is not an
        ELAN annotation document.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError as err:
        raise GlanceError(f"{path}: no such ELAN file") from err
    except OSError as err:
        raise GlanceError(f"{path}: cannot read it ({err.strerror or err}); fix its permissions") from err
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as err:
        line, column = err.position
        raise GlanceError(
            f"{path}:{line}: not well-formed XML (column {column}: {err}); the file "
            "is damaged or not an .eaf: open it in ELAN and save it again"
        ) from err
    if root.tag != "ANNOTATION_DOCUMENT":
        raise GlanceError(f"{path}: XML, but not an ELAN annotation document (root <{root.tag}>)")
    units = root.find("HEADER")
    if units is not None and units.get("TIME_UNITS", "milliseconds") != "milliseconds":
        raise GlanceError(
            f"{path}: times in {units.get('TIME_UNITS')!r}; ELAN's .eaf keeps milliseconds: save it from ELAN"
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an unknown EAF version: what is read is checked here
            return Elan.Eaf(str(path), suppress_version_warning=True)
    except Exception as err:  # pympi raises bare KeyError / Exception on documents it cannot take
        raise GlanceError(
            f"{path}: pympi-ling cannot read this .eaf ({type(err).__name__}: {err}); open it in ELAN and "
            "save it again"
        ) from err


def tier_names(path: str | Path) -> list[str]:
    """The tiers of an ``.eaf``, in the file's order."""
    return list(open_eaf(path).tiers)


def _media_name(descriptor: dict) -> str:
    url = descriptor.get("RELATIVE_MEDIA_URL") or descriptor.get("MEDIA_URL") or ""
    return Path(unquote(urlparse(url).path)).name


def _aligned_of(eaf: Elan.Eaf, annotation_id: str) -> tuple:
    """The aligned annotation ``(ts1, ts2, value, svg)`` at the end of a reference chain."""
    seen = set()
    while annotation_id not in seen:
        seen.add(annotation_id)
        aligned, refs, _, _ = eaf.tiers[eaf.annotations[annotation_id]]
        if annotation_id in aligned:
            return aligned[annotation_id]
        annotation_id = refs[annotation_id][0]
    raise KeyError(annotation_id)


def tier_intervals(eaf: Elan.Eaf, tier: str, path: Path) -> tuple[list[int], list[int], list[str]]:
    """A tier's annotations as ``(start_ms, end_ms, value)`` lists on ELAN's timeline."""
    aligned, refs, _, _ = eaf.tiers[tier]
    rows = list(aligned.items())
    try:
        rows += [(aid, _aligned_of(eaf, ref)[:2] + (value,)) for aid, (ref, value, *_) in refs.items()]
    except KeyError as err:
        raise GlanceError(
            f"{path}: tier {tier!r}: annotation {err} refers to no annotation of its parent tier; repair "
            "the tier in ELAN"
        ) from err
    start, end, values = [], [], []
    for aid, (ts1, ts2, value, *_) in rows:
        t1, t2 = eaf.timeslots.get(ts1), eaf.timeslots.get(ts2)
        if t1 is None or t2 is None:
            raise GlanceError(
                f"{path}: tier {tier!r}: annotation {aid} ({value!r}) has an unaligned time slot; give it "
                "a start and an end in ELAN (a glance tier must be time-aligned)"
            )
        start.append(t1)
        end.append(t2)
        values.append((value or "").strip())
    return start, end, values


def read_eaf(
    path: str | Path,
    settings: ImportSettings | None = None,
    scheme: CodingScheme | None = DEFAULT_SCHEME,
    video_name: str | None = None,
    duration_s: float | None = None,
) -> Glances:
    """The glances of one tier of an ``.eaf``, in seconds of the video.

    Parameters
    ----------
    settings : ImportSettings
        ``tier`` (default the only tier with annotations), ``aliases``, ``check_media``.
    scheme : CodingScheme, optional
        The labels and aliases codes are read against; ``None`` keeps the codes as written.
    video_name : str, optional
        The drive's video file name: a file linked to other media is refused (unless
        ``check_media`` is off), and the time origin is that video's.
    duration_s : float, optional

    Raises
    ------
    GlanceError
        On the cases of :func:`open_eaf` and
        :func:`~gaze_pipeline.annotation_files.glances_from_intervals`, a tier that is not there (the
        message lists those that are), several tiers and none chosen, or a link to another video.
    """
    path = Path(path)
    settings = settings or ImportSettings()
    eaf = open_eaf(path)
    tier = settings.tier
    listed = ", ".join(repr(t) for t in eaf.tiers) or "none"
    if tier is None:
        coded = [t for t, (al, ref, *_) in eaf.tiers.items() if al or ref]
        if len(coded) != 1:
            raise GlanceError(
                f"{path}: {len(coded)} tiers hold annotations ({', '.join(map(repr, coded)) or 'none'}); "
                f'name the tier of glances (tier = "..." in {SETTINGS_FILE}, or --tier)'
            )
        tier = coded[0]
    elif tier not in eaf.tiers:
        raise GlanceError(f"{path}: no tier {tier!r}; its tiers are {listed}: name one of them")
    media = eaf.media_descriptors
    chosen = media[0] if media else None
    if video_name is not None and media:
        matching = [m for m in media if _media_name(m) == video_name]
        if matching:
            chosen = matching[0]
        elif settings.check_media:
            names = ", ".join(_media_name(m) or "(no name)" for m in media)
            raise GlanceError(
                f"{path}: linked to {names}, not to this drive's video {video_name}: is it the coding of "
                "another drive? Relink the video in ELAN (Edit > Linked Files), or set check_media = false "
                f"in {SETTINGS_FILE} if it is the same video under another name"
            )
    origin_ms = int(chosen.get("TIME_ORIGIN") or 0) if chosen else 0
    start, end, values = tier_intervals(eaf, tier, path)
    return glances_from_intervals(
        path,
        f"tier {tier!r}",
        [(t + origin_ms) / 1000.0 for t in start],
        [(t + origin_ms) / 1000.0 for t in end],
        values,
        settings,
        scheme,
        duration_s,
    )


def write_eaf(
    path: str | Path,
    tiers: dict[str, Glances],
    vocabulary: tuple[str, ...] = LABELS,
    video: str | Path | None = None,
) -> Path:
    """Write glances as an ``.eaf`` a coder opens in ELAN to correct: one tier per name, each of
    the linguistic type whose controlled vocabulary is ``vocabulary``, the video linked by its path
    relative to the file (and absolute), times in whole milliseconds. Atomic (a temporary file in
    the same folder, renamed).
    """
    path = Path(path)
    eaf = Elan.Eaf(author="gaze-pipeline")
    eaf.remove_tier("default")
    eaf.add_language("und", None, "undetermined")
    eaf.add_controlled_vocabulary(VOCABULARY)
    eaf.add_cv_description(VOCABULARY, "und", "the coding scheme's labels")
    for i, label in enumerate(vocabulary):
        eaf.add_cv_entry(VOCABULARY, f"cveid_{i}", [(label, "und", None)])
    eaf.add_linguistic_type(LINGUISTIC_TYPE)
    eaf.linguistic_types[LINGUISTIC_TYPE]["CONTROLLED_VOCABULARY_REF"] = VOCABULARY
    if video is not None:
        video = Path(video)
        relative = os.path.relpath(video.resolve(), path.resolve().parent)
        mime = "video/mp4" if video.suffix.lower() == ".mp4" else "video/*"
        eaf.add_linked_file(video.resolve().as_uri(), relpath=f"./{relative}", mimetype=mime)
    for name, glances in tiers.items():
        eaf.add_tier(name, ling=LINGUISTIC_TYPE)
        for s, e, label in zip(glances.start_s, glances.end_s, glances.label):
            s_ms, e_ms = int(round(s * 1000)), int(round(e * 1000))
            if e_ms > s_ms:  # a glance shorter than half a millisecond has no ELAN annotation
                eaf.add_annotation(name, s_ms, e_ms, label)

    def write(tmp: Path) -> None:
        tmp.unlink()  # pympi renames a file already there to .bak
        eaf.to_file(str(tmp))

    return write_atomic(path, write)
