"""A lab's own annotation files: ELAN and BORIS read (the real files in ../shared, and every bad
input of issue 46 with one line and nothing written), drive folders annotated in them."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gaze_pipeline.annotation_files import ImportSettings, codings, load_settings, read_annotations
from gaze_pipeline.annotation_files.boris import read_boris_project, read_boris_tabular
from gaze_pipeline.annotation_files.elan import read_eaf
from gaze_pipeline.annotations import LABELS, Glances, read_glances
from gaze_pipeline.cli import main
from gaze_pipeline.errors import DriveError, GlanceError
from gaze_pipeline.scheme import DEFAULT_SCHEME
from gaze_pipeline.warehouse.drives import open_drive

from .conftest import requires_realdata, write_video


def eaf_text(tiers: dict[str, list[tuple[int, int, str]]], media: str | None = None, origin: int = 0) -> str:
    """An EAF 3.0 document as ELAN writes it: one time slot per boundary, tiers of aligned
    annotations (ms, value), an optional linked video with a time origin."""
    slots, tier_xml, n = [], [], 0
    for tier, rows in tiers.items():
        anns = []
        for t1, t2, value in rows:
            slots += [f'<TIME_SLOT TIME_SLOT_ID="ts{n + 1}" TIME_VALUE="{t1}"/>',
                      f'<TIME_SLOT TIME_SLOT_ID="ts{n + 2}" TIME_VALUE="{t2}"/>']  # fmt: skip
            anns.append(
                f'<ANNOTATION><ALIGNABLE_ANNOTATION ANNOTATION_ID="a{n}" TIME_SLOT_REF1="ts{n + 1}" '
                f'TIME_SLOT_REF2="ts{n + 2}"><ANNOTATION_VALUE>{value}</ANNOTATION_VALUE>'
                "</ALIGNABLE_ANNOTATION></ANNOTATION>"
            )
            n += 2
        tier_xml.append(f'<TIER LINGUISTIC_TYPE_REF="default-lt" TIER_ID="{tier}">{"".join(anns)}</TIER>')
    descriptor = (
        f'<MEDIA_DESCRIPTOR MEDIA_URL="file:///study/{media}" MIME_TYPE="video/mp4" '
        f'RELATIVE_MEDIA_URL="./{media}" TIME_ORIGIN="{origin}"/>'
        if media
        else ""
    )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ANNOTATION_DOCUMENT AUTHOR="" DATE="2026-01-01T00:00:00+00:00" '
        'FORMAT="3.0" VERSION="3.0" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
        'xsi:noNamespaceSchemaLocation="http://www.mpi.nl/tools/elan/EAFv3.0.xsd">\n'
        f'<HEADER MEDIA_FILE="" TIME_UNITS="milliseconds">{descriptor}</HEADER>\n'
        f"<TIME_ORDER>{''.join(slots)}</TIME_ORDER>\n{''.join(tier_xml)}\n"
        '<LINGUISTIC_TYPE GRAPHIC_REFERENCES="false" LINGUISTIC_TYPE_ID="default-lt" '
        'TIME_ALIGNABLE="true"/>\n'
        "</ANNOTATION_DOCUMENT>\n"
    )


def boris_text(events: list, files=("video.avi",), offset: float = 0.0) -> str:
    """A BORIS 7.0 project with state events road / left / 'Left Mirror' and point event p, one
    observation 'drive' of ``files`` (player 1)."""
    behaviours = {
        str(i): {"type": kind, "key": str(i), "code": code, "description": "", "category": "",
                 "modifiers": {}, "excluded": "", "coding map": ""}
        for i, (code, kind) in enumerate([("road", "State event"), ("left", "State event"),
                                          ("Left Mirror", "State event"), ("p", "Point event")])
    }  # fmt: skip
    obs = {"file": {"1": list(files), "2": []}, "type": "MEDIA", "time offset": offset, "events": events}
    return json.dumps({"project_format_version": "7.0", "behaviors_conf": behaviours,
                       "subjects_conf": {}, "observations": {"drive": obs}})  # fmt: skip


GOOD = {"Gaze": [(0, 200, "road"), (200, 400, "left")]}
TSV_HEADER = (
    "Time\tMedia file path\tTotal length\tFPS\tSubject\tBehavior\tBehavioral category\tComment\tStatus"
)


def _tsv(rows: list[tuple[float, str, str]], offset: float = 0.0) -> str:
    block = f"Observation id\tdrive\n\nPlayer #1\tvideo.avi\n\nTime offset (s)\t{offset}\n\n"
    body = [f"{t:.3f}\tvideo.avi\t0.4\t30.0\t\t{code}\t\t\t{status}" for t, code, status in rows]
    return block + TSV_HEADER + "\n" + "\n".join(body) + "\n"


# --- reading what the tools write ------------------------------------------------------------------


def test_eaf_reads_the_tier_with_its_time_origin_and_aliases(tmp_path):
    path = tmp_path / "glances.eaf"
    path.write_text(eaf_text({"Gaze": [(1000, 1500, "Forward"), (1500, 2250, "left")], "notes": []},
                             media="video.mp4", origin=250))  # fmt: skip
    glances = read_eaf(path, ImportSettings(aliases={"Forward": "road"}), video_name="video.mp4")
    np.testing.assert_allclose(glances.start_s, [1.25, 1.75])  # ELAN time + TIME_ORIGIN, in s
    np.testing.assert_allclose(glances.end_s, [1.75, 2.5])
    assert glances.label == ("road", "left")


def test_boris_project_pairs_state_events_and_takes_the_offset_off(tmp_path):
    path = tmp_path / "glances.boris"
    events = [[10.0, "", "road", "", ""], [10.5, "", "p", "", ""], [11.0, "", "road", "", ""],
              [11.0, "", "Left Mirror", "", ""], [12.5, "", "Left Mirror", "", ""]]  # fmt: skip
    path.write_text(boris_text(events, offset=10.0))
    glances = read_boris_project(
        path, ImportSettings(aliases={"Left Mirror": "left"}), video_name="video.avi"
    )
    np.testing.assert_allclose(glances.start_s, [0.0, 1.0])
    np.testing.assert_allclose(glances.end_s, [1.0, 2.5])
    assert glances.label == ("road", "left")


def test_boris_tabular_by_header_in_any_column_order(tmp_path):
    old = tmp_path / "old.tsv"
    old.write_text(_tsv([(5.0, "road", "START"), (5.4, "road", "STOP"), (5.4, "left", "START"),
                         (6.0, "left", "STOP")], offset=5.0))  # fmt: skip
    # Newer BORIS: other names, other order, comma-separated, the offset as a column.
    new = tmp_path / "new.csv"
    new.write_text(
        "Observation id,Time offset (s),Subject,Behavior,Behavior type,Time,Media file name\n"
        "drive,5.0,,road,START,5.0,video.avi\ndrive,5.0,,road,STOP,5.4,video.avi\n"
        "drive,5.0,,left,START,5.4,video.avi\ndrive,5.0,,left,STOP,6.0,video.avi\n"
    )
    for path in (old, new):
        glances = read_annotations(path, video="video.avi")
        np.testing.assert_allclose(glances.start_s, [0.0, 0.4])
        np.testing.assert_allclose(glances.end_s, [0.4, 1.0])
        assert glances.label == ("road", "left")


def test_settings_file_is_checked(tmp_path):
    path = tmp_path / "annotations.toml"
    path.write_text('tier = "Gaze"\nbehaviours = ["road"]\n[aliases]\nForward = "road"\n')
    assert load_settings(path) == ImportSettings(
        tier="Gaze", behaviours=("road",), aliases={"Forward": "road"}
    )
    path.write_text('teir = "Gaze"\n')
    with pytest.raises(GlanceError, match="unknown key 'teir'"):
        load_settings(path)


# --- the real files in ../shared/realdata/annotations ---------------------------------------------

REAL = ["elan/MaureenMarvinRobin.eaf", "elan/speach_test.eaf", "boris/test.boris",
        "boris/test_export_events_tabular.tsv"]  # fmt: skip


def _each_coding(path: Path):
    """(settings, what) for each tier or observation of a real file, and each subject."""
    if path.suffix == ".eaf":
        return [(ImportSettings(tier=t), t) for t in codings(path)]
    if path.suffix == ".boris":
        return [
            (ImportSettings(observation=o, subject=s), o) for o in codings(path) for s in (None, "subject1")
        ]
    return [(ImportSettings(subject=s), "observation #1") for s in (None, "subject1", "subject2")]


@pytest.mark.parametrize("name", REAL)
def test_every_real_tier_and_observation_reads_or_says_what_to_change(name, tmp_path):
    path = requires_realdata("annotations") / name
    read = 0
    for settings, what in _each_coding(path):
        for scheme in (None, DEFAULT_SCHEME):  # codes as written (agreement), and against the scheme
            try:
                glances = read_annotations(path, settings, scheme)
            except GlanceError as err:
                message = str(err)
                assert "\n" not in message and str(path) in message and what in message, message
                assert any(w in message for w in ("name", "add", "keep", "recode", "pick", "give")), message
            else:
                read += 1
                assert np.all(np.diff(glances.start_s) >= 0) and np.all(glances.end_s > glances.start_s)
                _round_trips(glances, tmp_path)
    assert read, f"nothing of {name} read"


def _round_trips(glances: Glances, folder: Path) -> None:
    """What was read goes out as .eaf and .boris and comes back the same within 1 ms (an empty tier
    has nothing to send: BORIS refuses an observation without a state event)."""
    from gaze_pipeline.annotation_files import write_for_correction

    if not glances.label:
        return

    codes = tuple(sorted(set(glances.label)))
    paths = write_for_correction(
        folder / "rt.eaf", folder / "rt.boris", {"coder": glances}, None, 25.0, 0.0, codes
    )
    for kind, key in (("eaf", "tier"), ("boris", "subject")):
        back = read_annotations(paths[kind], ImportSettings(**{key: "coder"}), scheme=None)
        assert back.label == glances.label
        assert np.abs(back.start_s - glances.start_s).max(initial=0) <= 0.001
        assert np.abs(back.end_s - glances.end_s).max(initial=0) <= 0.001


def test_real_files_read_as_written():
    root = requires_realdata("annotations")
    mmr = root / "elan/MaureenMarvinRobin.eaf"
    maureen = read_annotations(mmr, ImportSettings(tier="Maureen"), scheme=None)
    np.testing.assert_allclose(maureen.start_s, [1.006, 3.738])
    np.testing.assert_allclose(maureen.end_s, [1.896, 4.926])
    assert read_annotations(mmr, ImportSettings(tier="default"), scheme=None).label == ()
    # The symbolic tier under an Included_In tier, where pympi-ling 1.71's own look-up raises KeyError.
    chunk = read_annotations(
        root / "elan/speach_test.eaf", ImportSettings(tier="Person1 (ChunkLanguage)"), None
    )
    parent = read_annotations(root / "elan/speach_test.eaf", ImportSettings(tier="Person1 (Chunk)"), None)
    assert len(chunk.label) == 12 and set(chunk.label) == {"en", "jp"}
    np.testing.assert_array_equal(chunk.start_s, parent.start_s)
    # The tabular export of observation #1 gives the project's own intervals.
    for subject in ("subject1", "subject2"):
        settings = ImportSettings(observation="observation #1", subject=subject)
        project = read_boris_project(root / "boris/test.boris", settings, scheme=None)
        tabular = read_boris_tabular(root / "boris/test_export_events_tabular.tsv", settings, scheme=None)
        np.testing.assert_allclose(project.start_s, tabular.start_s)
        np.testing.assert_allclose(project.end_s, tabular.end_s)
    with pytest.raises(GlanceError, match="'live not paired'.*START at 26.862 s has no STOP"):
        read_boris_project(root / "boris/test.boris", ImportSettings(observation="live not paired"), None)


# --- the bad inputs of issue 46: one line each, nothing written -----------------------------------

MIRROR = {"Gaze": [(0, 200, "road"), (200, 400, "Left Mirror")]}
UNKNOWN = {"Gaze": [(0, 200, "road"), (200, 400, "Over the Shoulder")]}
TWO_MEDIA = boris_text(
    [[0.0, "", "road", "", ""], [0.4, "", "road", "", ""]], files=("video.avi", "cabin.avi")
)
NO_STOP = boris_text([[0.0, "", "road", "", ""], [0.2, "", "road", "", ""], [0.2, "", "left", "", ""]])
BAD = {  # kind: (file name, content, options, what the one line says)
    "tier not there": ("glances.eaf", eaf_text(GOOD), ["--tier", "Gazes"],
                       "no tier 'Gazes'; its tiers are 'Gaze'"),
    "code outside the scheme": ("glances.eaf", eaf_text(UNKNOWN), [],
                                "code 'Over the Shoulder' (at 0.200 s) is not in the coding scheme"),
    "overlapping annotations": ("glances.eaf", eaf_text({"Gaze": [(0, 300, "road"), (200, 400, "left")]}), [],
                                "overlap"),
    "START with no STOP": ("glances.boris", NO_STOP, [], "'left': the START at 0.200 s has no STOP"),
    "tabular START with no STOP": ("glances.tsv", _tsv([(0.0, "road", "START")]), [],
                                   "'road': the START at 0.000 s has no STOP"),
    "times past the video's end": ("glances.eaf", eaf_text({"Gaze": [(0, 200000, "road")]}), [],
                                   "past the video's end at 0.400 s: were milliseconds taken for seconds"),
    "eaf linked to another video": ("glances.eaf", eaf_text(GOOD, media="P07_drive2.mp4"), [],
                                    "linked to P07_drive2.mp4, not to this drive's video video.avi"),
    "BORIS observation with several media files": ("glances.boris", TWO_MEDIA, [],
                                                   "has 2 media files (video.avi, cabin.avi)"),
    "XML that does not parse": ("glances.eaf", eaf_text(GOOD)[:-40], [], "not well-formed XML"),
    "JSON that does not parse": ("glances.boris", boris_text([])[:-3], [], ":1: not valid JSON"),
    "several tiers, none named": ("glances.eaf", eaf_text(GOOD | {"Coder 2": [(0, 400, "road")]}), [],
                                  "2 tiers hold annotations ('Gaze', 'Coder 2')"),
    "a point event named as glances": ("glances.boris", boris_text([[0.1, "", "p", "", ""]]),
                                       ["--behaviours", "p"], "behaviour 'p' is a point event"),
}  # fmt: skip


@pytest.fixture(scope="module")
def video(tmp_path_factory, astronaut_frames) -> Path:
    """A 12-frame video (0.4 s at 30 frames/s)."""
    return write_video(tmp_path_factory.mktemp("clip") / "video.avi", astronaut_frames, fourcc="MJPG")


@pytest.mark.parametrize("kind", BAD)
def test_bad_annotation_file_one_line_and_nothing_written(kind, video, tmp_path, capsys):
    name, content, options, message = BAD[kind]
    path = tmp_path / name
    path.write_text(content)
    out = tmp_path / "out"
    status = main(["extract", str(video), "--out", str(out), "--glances", str(path), "--quiet", *options])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert "\n" not in err and str(path) in err and message in err, err
    assert not out.exists()


def test_code_outside_the_scheme_lists_labels_and_aliases(tmp_path):
    path = tmp_path / "glances.eaf"
    path.write_text(eaf_text(MIRROR))
    mirror = {"Gaze": [(0, 200, "road"), (200, 400, "Left Side Mirror")]}
    path.write_text(eaf_text(mirror))
    with pytest.raises(GlanceError) as err:
        read_eaf(path, ImportSettings(aliases={"Forward": "road"}))
    message = str(err.value)
    assert "code 'Left Side Mirror' (at 0.200 s) is not in the coding scheme 'owl-and-lizard'" in message
    assert ", ".join(LABELS) in message and "Forward = road" in message and "Left Mirror = left" in message
    glances = read_eaf(path, ImportSettings(aliases={"Left Side Mirror": "left"}))
    assert glances.label == ("road", "left")
    # The default scheme's aliases are the SHRP2 / VTTI locations.
    path.write_text(eaf_text(MIRROR))
    assert read_eaf(path).label == ("road", "left")


# --- drive folders annotated in ELAN or BORIS ------------------------------------------------------


def test_a_drive_annotated_in_elan_reads_like_its_glances_csv(video, tmp_path):
    drives = tmp_path / "drives"
    csv_drive, eaf_drive = drives / "d001", drives / "d002"
    for folder in (csv_drive, eaf_drive):
        folder.mkdir(parents=True)
        (folder / "video.avi").write_bytes(video.read_bytes())
    (csv_drive / "glances.csv").write_text("start_s,end_s,label\n0.0,0.2,road\n0.2,0.4,left\n")
    (eaf_drive / "glances.eaf").write_text(eaf_text({"Gaze": [(0, 200, "Forward"), (200, 400, "left")],
                                                     "Coder 2": []}, media="video.avi"))  # fmt: skip
    (drives / "annotations.toml").write_text('tier = "Gaze"\n[aliases]\nForward = "road"\n')
    a, b = open_drive(csv_drive), open_drive(eaf_drive)
    assert b.files == [eaf_drive / "video.avi", eaf_drive / "glances.eaf", drives / "annotations.toml"]
    ga, gb = a.read_glances(0.4), b.read_glances(0.4)
    np.testing.assert_allclose(ga.start_s, gb.start_s)
    np.testing.assert_allclose(ga.end_s, gb.end_s)
    assert ga.label == gb.label
    # The warehouse tables the vision pass writes label the frames the same way.
    outs = []
    for drive in (a, b):
        out = tmp_path / f"out_{drive.driver_id}"
        assert main(["extract", str(drive.video), "--out", str(out), "--glances", str(drive.glances),
                     "--settings", str(drives / "annotations.toml"), "--quiet"]) == 0  # fmt: skip
        outs.append(pd.read_parquet(out / "pruning_flags.parquet"))
    pd.testing.assert_frame_equal(outs[0], outs[1])
    (eaf_drive / "glances.csv").write_text("start_s,end_s,label\n0.0,0.4,road\n")
    with pytest.raises(DriveError, match="2 annotation files"):
        open_drive(eaf_drive)


def test_a_drive_coded_twice_keeps_its_second_coding_apart(video, tmp_path):
    drives = tmp_path / "drives"
    folder = drives / "d001"
    folder.mkdir(parents=True)
    (folder / "video.avi").write_bytes(video.read_bytes())
    coder_1 = [(0, 200, "Forward"), (200, 400, "left")]
    coder_2 = [(0, 250, "Forward"), (250, 400, "left_blindspot")]
    (folder / "glances.eaf").write_text(eaf_text({"Coder 1": coder_1, "Coder 2": coder_2}, media="video.avi"))
    (drives / "annotations.toml").write_text('tier = "Coder 1"\n')
    once = open_drive(folder)
    assert once.second_coding() is None and once.read_second_coding() is None
    # A second tier of the drive's own file, named in the drive's own settings.
    (folder / "annotations.toml").write_text('second_tier = "Coder 2"\n')
    twice = open_drive(folder)
    assert twice.second_coding() == folder / "glances.eaf"
    assert twice.read_glances(0.4).label == ("road", "left")  # still coder 1's: the one trained on
    second = twice.read_second_coding(0.4)
    assert second.label == ("road", "left_blindspot") and second.end_s[0] == pytest.approx(0.25)
    # The same key in the drives folder's settings only says how second_coder.* files are read.
    (folder / "annotations.toml").unlink()
    (drives / "annotations.toml").write_text('tier = "Coder 1"\nsecond_tier = "Coder 2"\n')
    assert open_drive(folder).second_coding() is None
    (folder / "second_coder.eaf").write_text(eaf_text({"Coder 2": coder_2, "Other": []}))
    assert open_drive(folder).read_second_coding(0.4).label == ("road", "left_blindspot")
    (folder / "second_coder.eaf").unlink()
    (drives / "annotations.toml").write_text('tier = "Coder 1"\n')
    # A second coder's own file, of any format. It is not one of the drive's files (its content hash):
    # adding or correcting it reruns nothing.
    hashed = open_drive(folder).content_hash()
    (folder / "second_coder.csv").write_text("start_s,end_s,label\n0.0,0.3,road\n0.3,0.4,left\n")
    twice = open_drive(folder)
    assert twice.second_coding() == folder / "second_coder.csv" and twice.content_hash() == hashed
    assert twice.read_second_coding(0.4).label == ("road", "left")
    # Each fault names the file and says what to do, and leaves the first coding in use.
    (folder / "second_coder.csv").write_text("start_s,end_s,label\n0.0,0.3,road\n0.3,0.4,phone\n")
    assert open_drive(folder).read_glances(0.4).label == ("road", "left")
    with pytest.raises(DriveError, match="second_coder.csv"):
        open_drive(folder).read_second_coding(0.4)
    (folder / "second_coder.eaf").write_text(eaf_text({"Coder 2": coder_2}))
    with pytest.raises(DriveError, match="2 second coders' files"):
        open_drive(folder).second_coding()
    for name in ("second_coder.eaf", "second_coder.csv"):
        (folder / name).unlink()
    (folder / "annotations.toml").write_text('second_tier = "Coder 1"\n')
    with pytest.raises(DriveError, match="the second coding is the first"):
        open_drive(folder).second_coding()
    # A glances.csv holds one coding: second_* keys beside it name nothing.
    (folder / "glances.eaf").unlink()
    (folder / "glances.csv").write_text("start_s,end_s,label\n0.0,0.4,road\n")
    (drives / "annotations.toml").unlink()
    (folder / "annotations.toml").write_text('second_tier = "Coder 2"\n')
    with pytest.raises(
        DriveError, match="glances.csv holds one coding: put the second coder's in second_coder.csv"
    ):
        open_drive(folder).second_coding()


def test_glances_csv_reads_as_before(tmp_path):
    path = tmp_path / "glances.csv"
    path.write_text("start_s,end_s,label\n0.0,0.5,road\n0.5,0.75,left\n")
    mine, before = read_annotations(path), read_glances(path)
    np.testing.assert_array_equal(mine.end_s, before.end_s)
    assert mine.label == before.label == ("road", "left")


# --- export for correction, and the round trips -----------------------------------------------------


def _random_glances(seed: int, n: int = 60) -> Glances:
    """Glances with times to the microsecond (not on the millisecond grid the files keep), some
    adjacent, some with a gap between them."""
    rng = np.random.default_rng(seed)
    durations = rng.uniform(0.1, 2.5, n)
    gaps = np.where(rng.random(n) < 0.2, rng.uniform(0.01, 0.5, n), 0.0)
    start = np.cumsum(np.r_[rng.uniform(0, 1), (durations + gaps)[:-1]])
    labels = rng.choice(LABELS, n)
    return Glances(start, start + durations, tuple(str(x) for x in labels))


@pytest.mark.parametrize("kind", ["eaf", "boris"])
def test_round_trip_within_a_millisecond(kind, tmp_path):
    from gaze_pipeline.annotation_files import write_for_correction

    video = tmp_path / "drive" / "video.mp4"
    video.parent.mkdir()
    video.write_bytes(b"not decoded here")
    codings = {"posterior": _random_glances(0), "kept": _random_glances(1)}
    out = tmp_path / "out"
    paths = write_for_correction(out / "g.eaf", out / "g.boris", codings, video, 30.0, 200.0)
    for name, glances in codings.items():
        key = {"eaf": {"tier": name}, "boris": {"subject": name}}[kind]
        back = read_annotations(paths[kind], ImportSettings(**key), video=video)
        assert back.label == glances.label
        assert np.abs(back.start_s - glances.start_s).max() <= 0.0005 + 1e-9
        assert np.abs(back.end_s - glances.end_s).max() <= 0.0005 + 1e-9


def test_exports_carry_the_vocabulary_and_the_video(tmp_path):
    from pympi import Elan

    from gaze_pipeline.annotation_files import write_for_correction

    video = tmp_path / "drive" / "video.mp4"
    video.parent.mkdir()
    video.write_bytes(b"x")
    paths = write_for_correction(tmp_path / "g.eaf", tmp_path / "g.boris", {"posterior": _random_glances(2)},
                                 video, 30.0, 200.0)  # fmt: skip
    eaf = Elan.Eaf(str(paths["eaf"]))
    (cv,) = eaf.controlled_vocabularies.values()
    assert sorted(v[0][0][0] for v in cv[1].values()) == sorted(LABELS)
    assert eaf.linguistic_types["gaze-glance"]["CONTROLLED_VOCABULARY_REF"] == "gaze-scheme"
    assert eaf.media_descriptors[0]["RELATIVE_MEDIA_URL"] == "./drive/video.mp4"
    project = json.loads(paths["boris"].read_text())
    assert sorted(b["code"] for b in project["behaviors_conf"].values()) == sorted(LABELS)
    assert {b["type"] for b in project["behaviors_conf"].values()} == {"State event"}
    (observation,) = project["observations"].values()
    assert observation["file"]["1"] == [str(video.resolve())]


def test_a_corrected_export_annotates_the_drive(video, tmp_path):
    from gaze_pipeline.annotation_files import write_for_correction

    drive = tmp_path / "drives" / "d001"
    drive.mkdir(parents=True)
    (drive / "video.avi").write_bytes(video.read_bytes())
    predicted = _random_glances(3, 3)
    codings = {"posterior": predicted, "kept": predicted}
    w = tmp_path / "w"
    paths = write_for_correction(
        w / "_glances.eaf", w / "_glances.boris", codings, drive / "video.avi", 30.0, 0.4
    )
    # The coder corrects it in ELAN and saves it into the drive folder; the operator named the tier once.
    (drive / "glances.eaf").write_bytes(paths["eaf"].read_bytes())
    (tmp_path / "drives" / "annotations.toml").write_text('tier = "posterior"\n')
    back = open_drive(drive).read_glances()
    assert back.label == predicted.label
    np.testing.assert_allclose(back.start_s, predicted.start_s, atol=0.0005)
