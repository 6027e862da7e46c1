"""The bad-input battery: each kind of bad input through a real entry point (the CLI's ``main``,
``scan_drives``, the ``new_drives`` sensor and the schedules, the ``process_driver`` job, the readers)
ends with a clear message naming the file or argument and no traceback; good outputs stay
byte-identical and other drivers go on."""

import json
import os
import shutil
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import cv2
import dagster as dg
import pandas as pd
import pyarrow.parquet as pq
import pytest

from assets.automation import new_drives, rerun_all_drivers
from assets.definitions import defs
from assets.resources import Warehouse, warehouse_resources
from assets.vision import features, vision_tables
from gaze_pipeline.cli import main
from gaze_pipeline.errors import TableSetError
from gaze_pipeline.vision.extract import read_tables
from gaze_pipeline.warehouse.atomic import write_parquet_atomic
from gaze_pipeline.warehouse.drives import DriveError, scan_drives
from gaze_pipeline.warehouse.partitions import partition_file, read_partitions
from gaze_pipeline.warehouse.stamps import STAMP_KEY, read_stamp
from gaze_pipeline.warehouse.table_sets import SET_TABLES

from .conftest import write_video

GOOD_GLANCES = "start_s,end_s,label\n0.0,0.2,road\n0.2,0.4,left\n"


@pytest.fixture(scope="module")
def clip(tmp_path_factory, astronaut_frames):
    """A 12-frame video with glances, and the tables extract wrote for it (the good output)."""
    root = tmp_path_factory.mktemp("clip")
    video = write_video(root / "video.avi", astronaut_frames, fourcc="MJPG")
    (root / "glances.csv").write_text(GOOD_GLANCES)
    assert main(["extract", str(video), "--out", str(root / "good"), "--glances", str(root / "glances.csv"),
                 "--quiet"]) == 0  # fmt: skip
    return root


def _bytes(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.suffix == ".parquet"}


def _cli(argv, capsys) -> tuple[int, str]:
    try:
        status = main(argv)
    except SystemExit as exit_:  # argparse: usage and one error line
        status = exit_.code
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return status, err


# --- the command line: arguments checked by the parser --------------------------------------------

PARSER = {
    "synth --drivers 0": (["synth", "--drivers", "0"], "--drivers"),
    "synth --drivers negative": (["synth", "--drivers", "-3"], "--drivers"),
    "synth --drivers not a number": (["synth", "--drivers", "many"], "--drivers"),
    "synth --seconds 0": (["synth", "--seconds", "0"], "--seconds"),
    "synth --seconds negative": (["synth", "--seconds", "-5"], "--seconds"),
    "synth --seconds nan": (["synth", "--seconds", "nan"], "--seconds"),
    "synth --seconds inf": (["synth", "--seconds", "inf"], "--seconds"),
    "synth --seed negative": (["synth", "--seed", "-1"], "--seed"),
    "synth --jobs 0": (["synth", "--jobs", "0"], "--jobs"),
    "demo --drivers 0": (["demo", "--drivers", "0"], "--drivers"),
    "demo --seconds negative": (["demo", "--seconds", "-1"], "--seconds"),
    "demo --jobs 0": (["demo", "--jobs", "0"], "--jobs"),
    "demo --preset unknown": (["demo", "--preset", "fast"], "--preset"),
    "locate --upsample negative": (["locate", "x.png", "--upsample", "-1"], "--upsample"),
    "locate --threshold nan": (["locate", "x.png", "--threshold", "nan"], "--threshold"),
    "extract --method unknown": (["extract", "v.mp4", "--out", "o", "--method", "magic"], "--method"),
    "extract without --out": (["extract", "v.mp4"], "--out"),
    "extract unknown option": (["extract", "v.mp4", "--out", "o", "--fast"], "--fast"),
    "unknown command": (["train"], "train"),
    # A dlib front end's option on a mesh run (the default front end) would be ignored: refused.
    "locate --method on the mesh": (
        ["locate", "x.png", "--method", "cdf"],
        "--method: only the dlib front end",
    ),
    "locate --cnn on the mesh": (["locate", "x.png", "--vision", "mesh", "--cnn"], "add --vision dlib"),
    "extract --profile-every on the mesh": (
        ["extract", "v.mp4", "--out", "o", "--profile-every", "5"],
        "--profile-every: only the dlib",
    ),
}


@pytest.mark.parametrize("kind", PARSER)
def test_parser_refuses(kind, capsys):
    argv, named = PARSER[kind]
    status, err = _cli(argv, capsys)
    assert status == 2
    assert named in err and "error" in err


# --- the command line: paths and files, checked before any work ------------------------------------


def _not_utf8(p: Path) -> None:
    p.write_bytes("start_s,end_s,label\n0,1,road\n1,2,caf\xe9\n".encode("latin-1"))


GLANCES = {
    "glances missing": (None, "no such glance annotation file"),
    "glances is a folder": ("dir", "is a folder"),
    "glances not UTF-8": (_not_utf8, ":3: not UTF-8"),
    "glances bad header": ("start,end,label\n0,1,road\n", ":1: header must be"),
    "glances unknown label": ("start_s,end_s,label\n0,1,sky\n", ":2: unknown label 'sky'"),
    "glances time not a number": (
        "start_s,end_s,label\n0,one,road\n",
        ":2: start_s and end_s must be numbers",
    ),
    "glances reversed interval": ("start_s,end_s,label\n2,1,road\n", ":2: interval [2.0, 1.0)"),
    "glances negative time": ("start_s,end_s,label\n-1,1,road\n", ":2: interval [-1.0, 1.0)"),
    "glances nan time": ("start_s,end_s,label\nnan,1,road\n", ":2: interval [nan, 1.0)"),
    "glances overlap": ("start_s,end_s,label\n0,2,road\n1,3,left\n", ":3: interval starts at 1.0 s"),
    "glances wrong field count": ("start_s,end_s,label\n0,1\n", ":2: expected 3 fields"),
    "glances NUL bytes": ("start_s,end_s,label\n0,1,ro\x00ad\n", ":2: contains NUL bytes"),
}


@pytest.mark.parametrize("kind", GLANCES)
def test_extract_bad_glances_changes_nothing(kind, clip, tmp_path, capsys):
    content, message = GLANCES[kind]
    glances = tmp_path / "glances.csv"
    if content == "dir":
        glances.mkdir()
    elif callable(content):
        content(glances)
    elif content is not None:
        glances.write_text(content)
    out = tmp_path / "out"
    shutil.copytree(clip / "good", out)
    before = _bytes(out)
    status, err = _cli(
        ["extract", str(clip / "video.avi"), "--out", str(out), "--glances", str(glances)], capsys
    )
    assert status == 2
    assert str(glances) in err and message in err
    assert _bytes(out) == before  # the previous good tables are untouched


def _video(kind: str, tmp_path: Path) -> Path:
    path = tmp_path / "video.mp4"
    if kind == "video missing":
        pass
    elif kind == "video is a folder":
        path.mkdir()
    elif kind == "video empty":
        path.write_bytes(b"")
    elif kind == "video random bytes":
        path.write_bytes(os.urandom(50_000))
    elif kind == "video is text":
        path.write_text("this is not a video\n" * 100)
    return path


VIDEOS = {
    "video missing": "no such video file",
    "video is a folder": "no such video file",
    "video empty": "OpenCV cannot open this video",
    "video random bytes": "OpenCV cannot open this video",
    "video is text": "OpenCV cannot open this video",
}


@pytest.mark.parametrize("kind", VIDEOS)
def test_extract_bad_video_names_it_and_changes_nothing(kind, clip, tmp_path, capsys):
    video = _video(kind, tmp_path)
    out = tmp_path / "out"
    shutil.copytree(clip / "good", out)
    before = _bytes(out)
    status, err = _cli(["extract", str(video), "--out", str(out)], capsys)
    assert status == 2 and str(video) in err and VIDEOS[kind] in err
    assert "moov atom" not in err  # FFmpeg's own line names no file: kept quiet
    assert _bytes(out) == before


# --- classify: a model that fits the run, or a clear refusal before any work -----------------------


@pytest.fixture(scope="module")
def model(clip):
    """A small forest over the head + eye features saved as gaze_model saves it (the pupil method,
    the glance prior at the clip's 30 frames/s), and classify's good output on the clip with it."""
    import numpy as np
    from sklearn.ensemble import RandomForestClassifier

    from gaze_pipeline.annotations import REGIONS
    from gaze_pipeline.glances import TemporalPrior
    from gaze_pipeline.learning import FEATURE_SETS
    from gaze_pipeline.learning.forest_store import save_forest

    rng = np.random.default_rng(0)
    columns = FEATURE_SETS["head_eye"]
    forest = RandomForestClassifier(n_estimators=5, max_depth=4, random_state=0)
    forest.fit(rng.normal(size=(120, len(columns))), np.array(REGIONS * 20))
    k = len(REGIONS)
    prior = TemporalPrior(np.full(k, 1 / k), np.eye(k) * 0.88 + 0.02, np.full(k, 0.1), np.ones(k, int), 30.0)
    about = {"preset": {"confidence_threshold": 10.0}, "vision": {"pupil_method": "vote"},
             "glance_prior": prior.as_dict(), "drivers": ["a", "b"]}  # fmt: skip
    path = save_forest(clip / "model.forest", forest, columns, about)
    assert main(["classify", str(clip / "video.avi"), "--out", str(clip / "classified"), "--model", str(path),
                 "--quiet"]) == 0  # fmt: skip
    return path


def test_classify_writes_decisions_glances_and_a_timeline(model, clip, capsys):
    out = clip / "classified"
    decisions = pd.read_parquet(out / "decisions.parquet")
    assert list(decisions.columns[:5]) == ["frame", "timestamp_s", "region", "confidence", "kept"]
    assert [c for c in decisions.columns if c.startswith("proba_")] == [
        f"proba_{r}"
        for r in ("road", "center_stack", "instrument_cluster", "rearview_mirror", "left", "right")
    ]
    assert len(decisions) > 0 and decisions.frame.is_monotonic_increasing
    glances = pd.read_parquet(out / "glances.parquet")
    assert list(glances.columns) == ["region", "start_s", "end_s", "duration_s"]
    assert (out / "timeline.png").stat().st_size > 1000
    # The same glances for a coder to correct, in ELAN and BORIS, linked to the video (issue 46).
    from gaze_pipeline.annotation_files import ImportSettings, read_annotations

    for name, key in (("glances.eaf", "tier"), ("glances.boris", "subject")):
        back = read_annotations(out / name, ImportSettings(**{key: "posterior"}), video=clip / "video.avi")
        assert back.label == tuple(glances.region)
        assert abs(back.start_s - glances.start_s.to_numpy()).max(initial=0) <= 0.0005 + 1e-9
        assert abs(back.end_s - glances.end_s.to_numpy()).max(initial=0) <= 0.0005 + 1e-9
    capsys.readouterr()
    assert (
        main(["classify", str(clip / "video.avi"), "--out", str(out), "--model", str(model), "--quiet"]) == 0
    )
    printed = capsys.readouterr().out
    assert "12 frames" in printed and "eyes off road:" in printed and "model trained on 2 drivers" in printed
    assert str(out / "decisions.parquet") in printed and str(out / "timeline.png") in printed
    assert str(out / "glances.eaf") in printed and str(out / "glances.boris") in printed


def test_classify_without_a_model_says_how_to_make_one(clip, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("GAZE_DATA_DIR", str(tmp_path / "data"))
    status, err = _cli(["classify", str(clip / "video.avi"), "--out", str(tmp_path / "out")], capsys)
    expected = tmp_path / "data" / "warehouse" / "gaze_model" / "model.forest"
    assert status == 2 and str(expected) in err and "no trained gaze model" in err
    assert "annotating at least 2 drives" in err and "gaze-pipeline demo" in err and "--model" in err
    assert not any((tmp_path / "out").glob("*"))  # nothing written


def _bad_model(kind: str, model: Path, tmp_path: Path) -> tuple[list[str], str]:
    """A model (or run) that does not fit; returns the extra arguments and what the error must say."""
    from gaze_pipeline.learning.forest_store import load_forest, read_header, save_forest

    path = tmp_path / "model.forest"
    if kind == "another pupil method":
        return ["--model", str(model), "--method", "cdf"], "trained on features from pupil method 'vote'"
    if kind == "another front end":
        return ["--model", str(model), "--vision", "mesh"], "trained on features from the 'dlib' front end"
    if kind == "a mesh model on the dlib front end":
        header = read_header(model)
        about = header["metadata"] | {"vision": {"front_end": "mesh", "pupil_method": "iris"}}
        save_forest(path, load_forest(model), header["features"], about)
        return ["--model", str(path), "--vision", "dlib"], "trained on features from the 'mesh' front end"
    if kind == "saved without its vision settings":
        header = read_header(model)
        about = {k: v for k, v in header["metadata"].items() if k != "vision"}
        save_forest(path, load_forest(model), header["features"], about)
        return ["--model", str(path)], "does not record its vision"
    if kind == "truncated":
        path.write_bytes(model.read_bytes()[:-100])
        return ["--model", str(path)], "truncated or padded"
    if kind == "not a model":
        path.write_text("hello\n")
        return ["--model", str(path)], "not a gaze-forest file"
    if kind == "a centring window for a model without centring":
        return ["--model", str(model), "--centre-first-s", "10"], "leave --centre-first-s out"
    raise AssertionError(kind)


MODEL_KINDS = [
    "another pupil method", "another front end", "a mesh model on the dlib front end",
    "saved without its vision settings", "truncated", "not a model",
    "a centring window for a model without centring",
]  # fmt: skip


@pytest.mark.parametrize("kind", MODEL_KINDS)
def test_classify_refuses_a_model_that_does_not_fit_and_changes_nothing(kind, model, clip, tmp_path, capsys):
    extra, message = _bad_model(kind, model, tmp_path)
    out = tmp_path / "out"
    shutil.copytree(clip / "classified", out)
    before = _bytes(out)
    status, err = _cli(["classify", str(clip / "video.avi"), "--out", str(out), "--quiet", *extra], capsys)
    assert status == 2 and message in err and extra[1] in err  # names the model file
    assert _bytes(out) == before


def test_classify_refuses_a_video_at_another_frame_rate(model, astronaut_frames, tmp_path, capsys):
    video = write_video(tmp_path / "slow.avi", astronaut_frames, fps=15.0, fourcc="MJPG")
    status, err = _cli(["classify", str(video), "--out", str(tmp_path / "o"), "--model", str(model)], capsys)
    assert status == 2 and "15 frames/s" in err and "at 30" in err
    assert not (tmp_path / "o" / "decisions.parquet").exists()


@pytest.mark.parametrize("kind", VIDEOS)
def test_classify_bad_video_names_it_and_changes_nothing(kind, model, clip, tmp_path, capsys):
    video = _video(kind, tmp_path)
    out = tmp_path / "out"
    shutil.copytree(clip / "classified", out)
    before = _bytes(out)
    status, err = _cli(["classify", str(video), "--out", str(out), "--model", str(model)], capsys)
    assert status == 2 and str(video) in err and VIDEOS[kind] in err
    assert _bytes(out) == before


def _outputs(tmp_path: Path, clip: Path) -> dict[str, tuple[list[str], str, str]]:
    afile = tmp_path / "afile"
    afile.write_text("x")
    image = clip / "frame.png"
    if not image.exists():
        import cv2

        cv2.imwrite(str(image), cv2.imread(str(clip / "good" / "..")) if False else _frame(clip))
    video = str(clip / "video.avi")
    return {
        "extract --out is a file": (["extract", video, "--out", str(afile)], str(afile), "is a file"),
        "extract --out inside a file": (
            ["extract", video, "--out", str(afile / "x")], str(afile), "is a file"),
        "extract --out unwritable": (["extract", video, "--out", "/proc/gaze-out"], "/proc", "cannot write"),
        "classify --out is a file": (["classify", video, "--out", str(afile)], str(afile), "is a file"),
        "locate --draw is a file": (["locate", str(image), "--draw", str(afile)], str(afile), "is a file"),
        "locate --draw unwritable": (["locate", str(image), "--draw", "/proc/gaze"], "/proc", "cannot write"),
        "synth --out is a file": (["synth", "--out", str(afile), "--drivers", "1"], str(afile), "is a file"),
        "synth --out unwritable": (
            ["synth", "--out", "/proc/gaze", "--drivers", "1"], "/proc", "cannot write"),
        "synth --faces not a folder": (
            ["synth", "--out", str(tmp_path / "d"), "--faces", str(afile)], str(afile), "not a folder"),
        "synth --faces without photos": (
            ["synth", "--out", str(tmp_path / "d"), "--faces", str(tmp_path)], str(tmp_path), "no .jpg"),
    }  # fmt: skip


def _frame(clip: Path):
    import cv2

    capture = cv2.VideoCapture(str(clip / "video.avi"))
    ok, frame = capture.read()
    capture.release()
    return frame


OUTPUT_KINDS = [
    "extract --out is a file", "extract --out inside a file", "extract --out unwritable",
    "classify --out is a file",
    "locate --draw is a file", "locate --draw unwritable", "synth --out is a file", "synth --out unwritable",
    "synth --faces not a folder", "synth --faces without photos",
]  # fmt: skip


@pytest.mark.parametrize("kind", OUTPUT_KINDS)
def test_output_paths_checked_first(kind, clip, tmp_path, capsys):
    argv, named, message = _outputs(tmp_path, clip)[kind]
    status, err = _cli(argv, capsys)
    assert status == 2 and named in err and message in err
    assert not (tmp_path / "d").exists()  # refused before any work


def test_locate_unreadable_image(tmp_path, capsys):
    text = tmp_path / "notes.png"
    text.write_text("not an image")
    status, err = _cli(["locate", str(text), str(tmp_path / "missing.png")], capsys)
    assert status == 1
    assert f"{text}: not an image" in err and f"{tmp_path / 'missing.png'}: not an image" in err


def test_locate_says_a_jpeg_is_truncated(tmp_path, astronaut, capsys):
    whole = tmp_path / "whole.jpg"
    assert cv2.imwrite(str(whole), astronaut)
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    assert cv2.imread(str(cut), cv2.IMREAD_GRAYSCALE) is not None  # OpenCV alone would go on
    status = main(["locate", str(whole), str(cut)])
    out, err = capsys.readouterr()
    lines = [json.loads(line) for line in out.splitlines()]
    assert status == 1 and "Traceback" not in err
    assert f"{cut}: the image is truncated" in err
    assert [line["image"] for line in lines] == [str(whole), str(cut)]
    assert len(lines[0]["faces"]) == 1 and "error" not in lines[0]
    assert lines[1]["faces"] == [] and "truncated" in lines[1]["error"]


@pytest.mark.parametrize("kind", ["data folder is a file", "drives folder is a file"])
def test_demo_bad_data_folder(kind, tmp_path, monkeypatch, capsys):
    target = tmp_path / "data"
    if kind == "data folder is a file":
        target.write_text("x")
        named = target
    else:
        target.mkdir()
        (target / "drives").write_text("x")
        named = target / "drives"
    monkeypatch.setenv("GAZE_DATA_DIR", str(target))
    status, err = _cli(["demo", "--quiet"], capsys)
    assert status == 2 and str(named) in err


# --- glances that miss the video: a loud warning, not silence -------------------------------------

COVERAGE = {
    "glances header only": ("start_s,end_s,label\n", "no intervals"),
    "glances in milliseconds": ("start_s,end_s,label\n0,200,road\n200,400,left\n", "no label"),
    "glances all after the end": ("start_s,end_s,label\n100,200,road\n", "milliseconds"),
}


@pytest.mark.parametrize("kind", COVERAGE)
def test_extract_warns_when_glances_miss_the_video(kind, clip, tmp_path, capsys):
    content, message = COVERAGE[kind]
    glances = tmp_path / "glances.csv"
    glances.write_text(content)
    status, err = _cli(
        [
            "extract",
            str(clip / "video.avi"),
            "--out",
            str(tmp_path / "o"),
            "--glances",
            str(glances),
            "--quiet",
        ],
        capsys,
    )
    assert status == 0  # the tables are valid; the warning says why they are useless for training
    assert f"WARNING: {glances}: glances cover" in err and message in err


# --- scan_drives: every folder judged on its own ---------------------------------------------------


def _break(kind: str, folder: Path) -> str:
    """Make ``folder`` (a copy of a good drive) bad in one way; returns what the reason must say."""
    video, glances = folder / "video.mp4", folder / "glances.csv"
    if kind == "no video":
        video.unlink()
        return "no video file(s)"
    if kind == "two videos":
        shutil.copy(video, folder / "video.avi")
        return "2 video file(s)"
    if kind == "video is a folder":
        video.unlink()
        video.mkdir()
        return "is not a regular file"
    if kind == "video is a named pipe":
        video.unlink()
        os.mkfifo(video)
        return "is not a regular file"
    if kind == "video empty":
        video.write_bytes(b"")
        return "empty (0 bytes)"
    if kind == "video dangling symlink":
        video.unlink()
        video.symlink_to(folder / "gone.mp4")
        return "is not a regular file"
    if kind == "glances dangling symlink":
        glances.unlink()
        glances.symlink_to(folder / "gone.csv")
        return "no such glance annotation file"
    if kind == "glances not UTF-8":
        _not_utf8(glances)
        return "glances.csv:3: not UTF-8"
    if kind == "glances is a folder":
        glances.unlink()
        glances.mkdir()
        return "is a folder"
    if kind == "glances bad header":
        glances.write_text("begin,end,what\n")
        return "glances.csv:1: header must be"
    if kind == "glances unknown label":
        glances.write_text("start_s,end_s,label\n0,1,Road\n")
        return "glances.csv:2: unknown label 'Road'"
    if kind == "glances overlap":
        glances.write_text("start_s,end_s,label\n0,2,road\n1,3,left\n")
        return "glances.csv:3: interval starts"
    if kind == "glances NUL bytes":
        glances.write_bytes(b"\x00" * 64)
        return "contains NUL bytes"
    raise AssertionError(kind)


SCAN_KINDS = [
    "no video", "two videos", "video is a folder", "video is a named pipe", "video empty",
    "video dangling symlink", "glances dangling symlink", "glances not UTF-8", "glances is a folder",
    "glances bad header", "glances unknown label", "glances overlap", "glances NUL bytes",
]  # fmt: skip


@pytest.mark.parametrize("kind", SCAN_KINDS)
def test_scan_judges_each_folder_alone(kind, data):
    reason_part = _break(kind, data / "drives" / "d002")
    valid, invalid = scan_drives(data / "drives")
    assert [d.driver_id for d in valid] == ["d001"]  # the good drive goes on
    ((folder, reason),) = invalid
    assert folder.name == "d002" and "d002" in reason and reason_part in reason


VIDEO_KINDS = [k for k in SCAN_KINDS if "video" in k]


@pytest.mark.parametrize("kind", VIDEO_KINDS)
def test_scan_judges_an_unannotated_drive_alone_too(kind, data):
    (data / "drives" / "d002" / "glances.csv").unlink()
    reason_part = _break(kind, data / "drives" / "d002")
    valid, invalid = scan_drives(data / "drives")
    assert [d.driver_id for d in valid] == ["d001"]
    ((folder, reason),) = invalid
    assert folder.name == "d002" and reason_part in reason


def test_a_drive_without_glances_is_valid_and_unannotated(data):
    glances = data / "drives" / "d002" / "glances.csv"
    (before,) = [d for d in scan_drives(data / "drives")[0] if d.driver_id == "d002"]
    annotated_hash, stat, text = before.content_hash(), before.fingerprint(), glances.read_text()
    glances.unlink()
    valid, invalid = scan_drives(data / "drives")
    assert not invalid and [d.driver_id for d in valid] == ["d001", "d002"]
    drive = valid[1]
    assert not drive.annotated and drive.glances is None and drive.files == [drive.video]
    assert before.annotated and drive.content_hash() != annotated_hash
    assert len(drive.fingerprint()) == 2 and len(stat) == 4
    glances.write_text(text)  # annotated again: the same hash as before
    assert [d for d in scan_drives(data / "drives")[0] if d.driver_id == "d002"][0].content_hash() == (
        annotated_hash
    )


def test_scan_bad_folder_name(data):
    (data / "drives" / "bad id!").mkdir()
    valid, invalid = scan_drives(data / "drives")
    assert [d.driver_id for d in valid] == ["d001", "d002"]
    assert "'bad id!' is not a valid driver id" in invalid[0][1]


def test_scan_drives_root_is_a_file(tmp_path):
    (tmp_path / "drives").write_text("x")
    with pytest.raises(DriveError, match=rf"{tmp_path / 'drives'}: cannot list the drives folder"):
        scan_drives(tmp_path / "drives")


# --- the sensor and the schedules ------------------------------------------------------------------


@pytest.fixture
def instance():
    with dg.instance_for_test() as inst:
        yield inst


def _tick(instance, monkeypatch, cursor=None):
    ctx = dg.build_sensor_context(instance=instance, cursor=cursor, resources={"warehouse": Warehouse()})
    warnings = []
    monkeypatch.setattr(ctx.log, "warning", warnings.append)
    return new_drives(ctx), "\n".join(warnings)


@pytest.mark.parametrize("kind", ["glances not UTF-8", "video is a named pipe", "video dangling symlink"])
def test_sensor_one_bad_drive_never_stops_the_others(kind, data, instance, monkeypatch):
    reason_part = _break(kind, data / "drives" / "d002")
    result, warnings = _tick(instance, monkeypatch)
    assert [r.partition_key for r in result.run_requests] == ["d001"]
    assert "d002" in warnings and reason_part in warnings


def test_sensor_unreadable_video_while_hashing(data, instance, monkeypatch):
    from gaze_pipeline.warehouse import drives

    real = drives.content_hash

    def deny(paths):
        if "d002" in str(paths[0]):
            raise DriveError(f"{paths[0]}: cannot read it (Permission denied); fix its permissions")
        return real(paths)

    monkeypatch.setattr(drives, "content_hash", deny)
    result, warnings = _tick(instance, monkeypatch)
    assert [r.partition_key for r in result.run_requests] == ["d001"]
    assert "d002/video.mp4: cannot read it (Permission denied)" in warnings


@pytest.mark.parametrize("kind", ["drives folder missing", "drives folder is a file"])
def test_sensor_without_drives_says_why(kind, tmp_path, instance, monkeypatch):
    monkeypatch.setenv("GAZE_DATA_DIR", str(tmp_path))
    if kind == "drives folder is a file":
        (tmp_path / "drives").write_text("x")
    result, _ = _tick(instance, monkeypatch)
    assert isinstance(result, dg.SkipReason) and str(tmp_path / "drives") in result.skip_message


def test_sensor_corrupt_cursor_is_rebuilt(data, instance, monkeypatch):
    result, _ = _tick(instance, monkeypatch, cursor="{not json")
    assert sorted(r.partition_key for r in result.run_requests) == ["d001", "d002"]


def test_schedule_skips_invalid_partition_keys(instance, monkeypatch):
    instance.add_dynamic_partitions("drivers", ["d001", "../outside"])
    ctx = dg.build_schedule_context(instance=instance, scheduled_execution_time=datetime(2026, 12, 13))
    warnings = []
    monkeypatch.setattr(ctx.log, "warning", warnings.append)
    requests = list(rerun_all_drivers(ctx))
    assert [r.partition_key for r in requests] == ["d001"]
    assert "'../outside' is not a valid driver id" in "\n".join(warnings)


# --- partition keys never leave the warehouse ------------------------------------------------------

KEYS = ["../outside", "../../etc/x", "a/b", "d001/../../x", "", "x" * 65, "dot.dot", "sp ace"]


@pytest.mark.parametrize("key", KEYS)
def test_process_driver_refuses_bad_partition_key(key, data, instance):
    (data / "outside").mkdir()
    shutil.copytree(data / "drives" / "d001", data / "outside" / "d001")
    if key:
        instance.add_dynamic_partitions("drivers", [key])
    before = sorted(str(p) for p in data.rglob("*"))
    job = defs.resolve_job_def("process_driver")
    if not key:
        with pytest.raises(Exception, match="partition"):
            job.execute_in_process(partition_key=key, instance=instance)
        return
    result = job.execute_in_process(partition_key=key, instance=instance, raise_on_error=False)
    assert not result.success
    message = result.failure_data_for_node("vision_tables").error.to_string()
    assert f"partition key {key!r} is not a valid driver id" in message
    assert sorted(str(p) for p in data.rglob("*")) == before  # nothing written anywhere


@pytest.mark.parametrize("key", ["../outside", "a/b"])
def test_readers_refuse_bad_driver_keys(key, data):
    with pytest.raises(DriveError, match="not a valid driver id"):
        read_partitions(data / "warehouse", "features", [key])
    with pytest.raises(DriveError, match="not a valid driver id"):
        partition_file(data / "warehouse", "features", key)


def test_reader_refuses_a_stray_partition_folder(tmp_path):
    bad = tmp_path / "features" / "driver=bad id" / "data.parquet"
    write_parquet_atomic(pd.DataFrame({"frame": [0]}), bad)
    with pytest.raises(TableSetError, match="'driver=bad id' is not a driver partition"):
        read_partitions(tmp_path, "features")


# --- one drive's tables are one set ----------------------------------------------------------------


def _restamp(path: Path, **changes) -> None:
    table = pq.read_table(path)
    stamp = read_stamp(path)
    if changes.get("drop"):
        meta = {k: v for k, v in table.schema.metadata.items() if k != STAMP_KEY}
        write_parquet_atomic(table.replace_schema_metadata(meta), path)
    else:
        write_parquet_atomic(table, path, stamp=stamp | changes)


@pytest.mark.parametrize("kind", ["pupils from another pass", "features from another video", "unstamped"])
def test_cli_tables_of_different_sets_are_refused(kind, clip, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(clip / "good", out)
    assert set(read_tables(out)) == set(SET_TABLES)  # the good set reads back
    if kind == "pupils from another pass":
        _restamp(out / "pupils.parquet", set="0" * 16)
        match = "different vision passes"
    elif kind == "features from another video":
        _restamp(out / "features.parquet", set="1" * 16, content_hash="f" * 64)
        match = "different videos or glances"
    else:
        _restamp(out / "landmarks.parquet", drop=True)
        match = "landmarks carry no gaze_pipeline stamp"
    with pytest.raises(TableSetError, match=match):
        read_tables(out)


@pytest.fixture
def materialized(data, instance):
    instance.add_dynamic_partitions("drivers", ["d001"])
    result = dg.materialize(
        [vision_tables, features], partition_key="d001", instance=instance,
        resources=warehouse_resources(Warehouse()),
    )  # fmt: skip
    assert result.success
    return data / "warehouse", result


def test_warehouse_sets_are_stamped_and_checked(materialized, instance):
    warehouse, result = materialized
    stamps = {t: read_stamp(partition_file(warehouse, t, "d001")) for t in SET_TABLES}
    assert len({s["set"] for s in stamps.values()}) == 1
    assert {s["content_hash"] for s in stamps.values()} == {
        result.asset_materializations_for_node("vision_tables")[0].metadata["content_hash"].value
    }
    coverage = [c for c in result.get_asset_check_evaluations() if c.check_name == "glance_coverage"]
    assert coverage and coverage[0].passed
    # A reader refuses features of another pass beside these vision tables ...
    _restamp(partition_file(warehouse, "features", "d001"), set="2" * 16)
    with pytest.raises(TableSetError, match="driver d001: .* run process_driver for partition d001"):
        read_partitions(warehouse, "features")
    # ... and the features asset refuses to join vision tables of different passes.
    _restamp(partition_file(warehouse, "pupils", "d001"), set="3" * 16)
    failed = dg.materialize(
        [vision_tables, features], selection=[features], partition_key="d001", instance=instance,
        resources=warehouse_resources(Warehouse()), raise_on_error=False,
    )  # fmt: skip
    assert not failed.success
    message = failed.failure_data_for_node("features").error.to_string()
    assert "driver d001: tables from different vision passes" in message and "run process_driver" in message


def test_vision_without_features_is_reported_by_readers(materialized):
    warehouse, _ = materialized
    partition_file(warehouse, "features", "d001").unlink()
    with pytest.raises(TableSetError, match="no features for driver.s. d001"):
        read_partitions(warehouse, "features")


def test_glance_coverage_check_fails_loudly(data, instance):
    (data / "drives" / "d002" / "glances.csv").write_text("start_s,end_s,label\n")
    instance.add_dynamic_partitions("drivers", ["d002"])
    result = dg.materialize(
        [vision_tables, features], partition_key="d002", instance=instance,
        resources=warehouse_resources(Warehouse()),
    )  # fmt: skip
    (check,) = [c for c in result.get_asset_check_evaluations() if c.check_name == "glance_coverage"]
    assert not check.passed
    assert "d002/glances.csv: glances cover 0.0%" in check.description and "no intervals" in check.description


def test_relative_data_dir_reaches_the_dagster_processes(tmp_path, monkeypatch):
    from gaze_pipeline.cli import _dagster_env

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("GAZE_DATA_DIR", "rel-data")
    monkeypatch.delenv("DAGSTER_HOME", raising=False)
    env = _dagster_env()
    assert env["GAZE_DATA_DIR"] == str(tmp_path / "rel-data")
    code = "from gaze_pipeline.warehouse.drives import data_dir; print(data_dir())"
    got = subprocess.run([sys.executable, "-c", code], env=env, cwd="/", capture_output=True, text=True)
    assert got.stdout.strip() == str(tmp_path / "rel-data")


def test_the_data_folder_is_the_checkouts_from_any_working_directory(tmp_path, monkeypatch):
    from gaze_pipeline.warehouse.drives import data_dir

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("GAZE_DATA_DIR", raising=False)
    assert data_dir() == Path(__file__).resolve().parents[1] / "data"


def test_every_bad_input_error_shares_one_base_and_keeps_its_own():
    from gaze_pipeline import errors

    seconds = {
        errors.VideoError: RuntimeError,
        errors.ImageError: ValueError,
        errors.ModelNotFoundError: FileNotFoundError,
        errors.GlanceError: ValueError,
        errors.DriveError: ValueError,
        errors.TableSetError: ValueError,
        errors.ForestFileError: ValueError,
        errors.SourcePhotoError: ValueError,
    }
    assert set(seconds) == {getattr(errors, n) for n in errors.__all__} - {errors.GazePipelineError}
    for cls, second in seconds.items():
        assert issubclass(cls, errors.GazePipelineError) and issubclass(cls, second), cls
