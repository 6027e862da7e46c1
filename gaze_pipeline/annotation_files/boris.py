"""BORIS projects (``.boris``, JSON) and BORIS tabular event exports (``.tsv``/``.csv``).

A project's observation holds events ``[time_s, subject, code, modifier, comment(, frame)]``. State
events are not marked START or STOP there: the n-th event of one (subject, code, modifier) is a
START when n is odd. A tabular export has a START/STOP column (``Status``, or ``Behavior type`` in
newer versions) and is read by its header's column names, whose order changes between versions.
BORIS records ``media time + time offset``: the observation's time offset is taken off.
"""

import csv
import json
from datetime import UTC, datetime
from pathlib import Path

from gaze_pipeline.annotation_files import SETTINGS_FILE, ImportSettings, glances_from_intervals
from gaze_pipeline.annotations import LABELS, Glances
from gaze_pipeline.errors import GlanceError
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme
from gaze_pipeline.warehouse.atomic import write_atomic


def _load(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError as err:
        raise GlanceError(f"{path}: no such BORIS file") from err
    except (OSError, UnicodeDecodeError) as err:
        raise GlanceError(f"{path}: cannot read it as UTF-8 text ({err}); is it a .boris project?") from err
    try:
        project = json.loads(text)
    except json.JSONDecodeError as err:
        raise GlanceError(
            f"{path}:{err.lineno}: not valid JSON (column {err.colno}: {err.msg}); the project is damaged: "
            "open it in BORIS, or take its last backup"
        ) from err
    if not isinstance(project, dict) or not isinstance(project.get("observations"), dict):
        raise GlanceError(f"{path}: JSON, but not a BORIS project (no 'observations'); save it from BORIS")
    return project


def observation_ids(path: str | Path) -> list[str]:
    """The observation ids of a BORIS project."""
    return list(_load(Path(path))["observations"])


def _media_files(observation: dict) -> list[str]:
    files = observation.get("file") or {}
    lists = files.values() if isinstance(files, dict) else [files]
    return [f for group in lists for f in (group if isinstance(group, list) else [group]) if f]


def _state_behaviours(project: dict) -> dict[str, str]:
    """Behaviour code -> its type (``State event`` / ``Point event``) from the ethogram."""
    conf = project.get("behaviors_conf") or {}
    return {b.get("code"): b.get("type", "") for b in conf.values() if isinstance(b, dict)}


def _choose(path: Path, where: str, options: list[str], key: str) -> str:
    if len(options) == 1:
        return options[0]
    listed = ", ".join(repr(o) for o in options) or "none"
    raise GlanceError(
        f'{path}: {where}{len(options)} {key}s ({listed}); name the one of glances ({key} = "..." in '
        f"{SETTINGS_FILE}, or --{key})"
    )


def _subject_of(path: Path, where: str, events_subjects: list[str], settings: ImportSettings) -> str:
    present = sorted(set(events_subjects))
    if settings.subject is not None:
        if settings.subject not in present:
            listed = ", ".join(repr(s) for s in present) or "none"
            raise GlanceError(
                f"{path}: {where}: no event of subject {settings.subject!r}; the subjects coded are {listed} "
                "('' is no focal subject): name one of them"
            )
        return settings.subject
    return _choose(path, f"{where}: ", present, "subject")


def _pair(
    path: Path, where: str, events: list[tuple[float, str, str, str | None]]
) -> tuple[list[float], list[float], list[str]]:
    """START/STOP events ``(time, code, modifier, status)`` in time order to intervals; a status of
    ``None`` alternates (the project's state events)."""
    open_at: dict[tuple[str, str], float] = {}
    start, end, codes = [], [], []
    for t, code, modifier, status in sorted(events, key=lambda e: e[0]):
        key = (code, modifier)
        starting = key not in open_at if status is None else status == "START"
        if starting:
            if key in open_at:
                raise GlanceError(
                    f"{path}: {where}: behaviour {code!r} STARTs at {t:.3f} s while started at "
                    f"{open_at[key]:.3f} s; add the STOP between them in BORIS"
                )
            open_at[key] = t
        else:
            if key not in open_at:
                raise GlanceError(
                    f"{path}: {where}: behaviour {code!r} STOPs at {t:.3f} s with no START; add its START in "
                    "BORIS or delete the STOP"
                )
            start.append(open_at.pop(key))
            end.append(t)
            codes.append(code)
    if open_at:
        (code, _), t = next(iter(open_at.items()))
        raise GlanceError(
            f"{path}: {where}: behaviour {code!r}: the START at {t:.3f} s has no STOP; add the STOP in BORIS "
            "(stopping every state event at the end of the observation does it)"
        )
    return start, end, codes


def _check_media(path: Path, where: str, media: list[str], video_name: str | None, settings) -> None:
    if len(media) > 1:
        raise GlanceError(
            f"{path}: {where} has {len(media)} media files ({', '.join(media)}); glances code one video: "
            "keep only the driver's video in the observation (BORIS: Observations > Edit), or export this "
            "observation's events with its one video"
        )
    if video_name and media and settings.check_media and Path(media[0].replace("\\", "/")).name != video_name:
        raise GlanceError(
            f"{path}: {where} codes {media[0]}, not this drive's video {video_name}: is it the coding of "
            f"another drive? Set check_media = false in {SETTINGS_FILE} if it is the same video under "
            "another name"
        )


def read_boris_project(
    path: str | Path,
    settings: ImportSettings | None = None,
    scheme: CodingScheme | None = DEFAULT_SCHEME,
    video_name: str | None = None,
    duration_s: float | None = None,
) -> Glances:
    """The glances of one observation and subject of a BORIS project, in seconds of the video.

    ``settings.observation`` (default: the only one, else the one coding ``video_name``),
    ``subject`` (default the only one coded), ``behaviours`` (default every state event).

    Raises
    ------
    GlanceError
        On JSON that does not parse, an observation, subject or behaviour that is not there (the
        message lists those that are), several media files, a point event named as a glance, a START
        without its STOP, and the checks of
        :func:`~gaze_pipeline.annotation_files.glances_from_intervals`.
    """
    path = Path(path)
    settings = settings or ImportSettings()
    project = _load(path)
    observations = project["observations"]
    oid = settings.observation
    if oid is None:
        ids = list(observations)
        if len(ids) > 1 and video_name:
            ids = [
                o for o in ids if video_name in [Path(m).name for m in _media_files(observations[o])]
            ] or ids
        oid = _choose(path, "", ids, "observation")
    elif oid not in observations:
        listed = ", ".join(repr(o) for o in observations) or "none"
        raise GlanceError(f"{path}: no observation {oid!r}; its observations are {listed}")
    observation = observations[oid]
    where = f"observation {oid!r}"
    _check_media(path, where, _media_files(observation), video_name, settings)
    kinds = _state_behaviours(project)
    if settings.behaviours is not None:
        for code in settings.behaviours:
            if code not in kinds:
                raise GlanceError(
                    f"{path}: no behaviour {code!r} in the ethogram; its behaviours are "
                    f"{', '.join(repr(k) for k in kinds)}"
                )
            if "state" not in kinds[code].lower():
                raise GlanceError(
                    f"{path}: behaviour {code!r} is a {kinds[code].lower() or 'point event'}; a glance "
                    "lasts: make it a State event in the ethogram and code its START and STOP"
                )
        chosen = set(settings.behaviours)
    else:
        chosen = {c for c, kind in kinds.items() if "state" in kind.lower()}
    events = [e for e in observation.get("events") or [] if len(e) >= 3 and e[2] in chosen]
    if not events:
        raise GlanceError(
            f"{path}: {where} has no state event of "
            f"{', '.join(sorted(map(repr, chosen))) or 'any behaviour'}; glances are state events (START and "
            "STOP): pick the observation and behaviours that hold them"
        )
    subject = _subject_of(path, where, [str(e[1]) for e in events], settings)
    where += f", subject {subject!r}"
    offset = float(observation.get("time offset") or 0.0)
    pairs = [
        (float(e[0]) - offset, str(e[2]), str(e[3]) if len(e) > 3 else "", None)
        for e in events
        if str(e[1]) == subject
    ]
    start, end, codes = _pair(path, where, pairs)
    return glances_from_intervals(path, where, start, end, codes, settings, scheme, duration_s)


#: Column names of BORIS tabular exports across versions: what -> accepted headers.
_COLUMNS = {
    "time": ("Time",),
    "subject": ("Subject",),
    "behaviour": ("Behavior", "Behaviour"),
    "status": ("Status", "Behavior type"),
    "modifiers": ("Modifiers", "Modifier"),
    "media": ("Media file path", "Media file name", "Media file", "Source"),
    "observation": ("Observation id",),
    "offset": ("Time offset (s)",),
}


def read_boris_tabular(
    path: str | Path,
    settings: ImportSettings | None = None,
    scheme: CodingScheme | None = DEFAULT_SCHEME,
    video_name: str | None = None,
    duration_s: float | None = None,
) -> Glances:
    """The glances of a BORIS tabular events export (tab- or comma-separated), in seconds of the
    video, its columns found by their header; the header block's (or column's) time offset is
    taken off.

    Raises
    ------
    GlanceError
        On a file with no header row of BORIS's columns, a non-numeric time (with its line), a
        status other than START/STOP/POINT, and the checks of :func:`read_boris_project`.
    """
    path = Path(path)
    settings = settings or ImportSettings()
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError as err:
        raise GlanceError(f"{path}: no such BORIS export") from err
    except (OSError, UnicodeDecodeError) as err:
        raise GlanceError(f"{path}: cannot read it as UTF-8 text ({err})") from err
    lines = text.splitlines()
    delimiter = "\t" if any("\t" in line for line in lines[:50]) else ","
    rows = list(csv.reader(lines, delimiter=delimiter))
    header_at, block = None, {}
    for i, row in enumerate(rows):
        cells = [c.strip() for c in row]
        if (
            "Time" in cells
            and {"Behavior", "Behaviour"} & set(cells)
            and {"Status", "Behavior type"} & set(cells)
        ):
            header_at = i
            break
        if cells and cells[0]:
            block.setdefault(cells[0], next((c for c in cells[1:] if c), ""))
    if header_at is None:
        raise GlanceError(
            f"{path}: no header row with BORIS's columns Time, Behavior and Status (or Behavior type); "
            "export the events from BORIS as tabular events (TSV or CSV)"
        )
    header = [c.strip() for c in rows[header_at]]
    col = {k: next((header.index(n) for n in names if n in header), None) for k, names in _COLUMNS.items()}
    block_offset = float(block.get("Time offset (s)") or 0.0)
    observation = settings.observation
    records = []
    for line_no, row in enumerate(rows[header_at + 1 :], start=header_at + 2):
        if not "".join(row).strip():
            continue
        records.append(
            (
                line_no,
                lambda k, row=row: row[col[k]].strip() if col[k] is not None and col[k] < len(row) else "",
            )
        )
    obs_ids = sorted({c("observation") for _, c in records if c("observation")})
    if observation is None and len(obs_ids) > 1:
        observation = _choose(path, "", obs_ids, "observation")
    if observation is not None and obs_ids:
        if observation not in obs_ids:
            raise GlanceError(
                f"{path}: no observation {observation!r}; it holds {', '.join(map(repr, obs_ids))}"
            )
        records = [(n, c) for n, c in records if c("observation") == observation]
    oid = observation or block.get("Observation id") or (obs_ids[0] if obs_ids else path.name)
    where = f"observation {oid!r}"
    players = [v for k, v in block.items() if k.lower().startswith("player #") and v]
    media = sorted(set(players) | {c("media") for _, c in records if c("media")})
    _check_media(path, where, media, video_name, settings)
    if settings.behaviours is not None:
        records = [(n, c) for n, c in records if c("behaviour") in settings.behaviours]
    events, subjects = [], []
    for line_no, c in records:
        status = c("status").upper()
        if status == "POINT":
            if settings.behaviours is not None:
                raise GlanceError(
                    f"{path}:{line_no}: behaviour {c('behaviour')!r} is a point event; a glance lasts: make "
                    "it a State event in the ethogram"
                )
            continue
        if status not in ("START", "STOP"):
            raise GlanceError(f"{path}:{line_no}: status {status!r}; BORIS writes START, STOP or POINT")
        try:
            t = float(c("time")) - (float(c("offset")) if c("offset") else block_offset)
        except ValueError as err:
            raise GlanceError(f"{path}:{line_no}: time {c('time')!r} is not a number of seconds") from err
        events.append((c("subject"), (t, c("behaviour"), c("modifiers"), status)))
        subjects.append(c("subject"))
    if not events:
        raise GlanceError(f"{path}: {where} has no state event (START/STOP); glances are state events")
    subject = _subject_of(path, where, subjects, settings)
    start, end, codes = _pair(path, f"{where}, subject {subject!r}", [e for s, e in events if s == subject])
    return glances_from_intervals(
        path, f"{where}, subject {subject!r}", start, end, codes, settings, scheme, duration_s
    )


def write_boris_project(
    path: str | Path,
    subjects: dict[str, Glances],
    vocabulary: tuple[str, ...] = LABELS,
    video: str | Path | None = None,
    fps: float | None = None,
    duration_s: float | None = None,
) -> Path:
    """Write glances as a BORIS project a coder opens to correct: the scheme's labels as the
    ethogram's state events (mutually exclusive, as glances are), one subject per name, one
    observation of the video (linked by its absolute path) with each glance a START and a STOP.
    Atomic: a temporary file in the same folder, renamed.
    """
    path = Path(path)
    keys = "abcdefghijklmnopqrstuvwxyz0123456789"
    behaviours = {
        str(i): {
            "type": "State event", "key": keys[i % len(keys)], "code": label, "description": "",
            "category": "", "modifiers": {}, "excluded": ",".join(v for v in vocabulary if v != label),
            "coding map": "",
        }
        for i, label in enumerate(vocabulary)
    }  # fmt: skip
    events = []
    for name, glances in subjects.items():
        for s, e, label in zip(glances.start_s, glances.end_s, glances.label):
            events += [[round(float(s), 3), name, label, "", ""], [round(float(e), 3), name, label, "", ""]]
    events.sort(key=lambda ev: ev[0])
    media = str(Path(video).resolve()) if video is not None else None
    observation = {
        "file": {"1": [media] if media else [], "2": []},
        "type": "MEDIA" if media else "LIVE",
        "date": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S"),
        "description": "gaze-pipeline's pre-annotation: correct it, then save the project",
        "time offset": 0.0,
        "events": events,
        "independent_variables": {},
        "visualize_spectrogram": False,
        "close_behaviors_between_videos": False,
        "media_info": {
            "length": {media: duration_s} if media and duration_s else {},
            "fps": {media: fps} if media and fps else {},
            "hasVideo": {media: True} if media else {},
            "hasAudio": {media: False} if media else {},
            "offset": {"1": 0.0},
        },
    }
    project = {
        "time_format": "s",
        "project_name": path.stem,
        "project_date": observation["date"],
        "project_description": "written by gaze-pipeline",
        "project_format_version": "7.0",
        "subjects_conf": {str(i): {"key": "", "name": n, "description": ""} for i, n in enumerate(subjects)},
        "behaviors_conf": behaviours,
        "behavioral_categories": [],
        "coding_map": {},
        "independent_variables": {},
        "converters": {},
        "observations": {Path(video).stem if video is not None else path.stem: observation},
    }
    return write_atomic(path, lambda tmp: tmp.write_text(json.dumps(project, indent=1), encoding="utf-8"))
