import json

import cv2
import numpy as np
import pandas as pd
import pytest

from gaze_pipeline.cli import main
from gaze_pipeline.features import extract_features, normalize_landmarks
from gaze_pipeline.markup import LEFT_EYE, RIGHT_EYE
from gaze_pipeline.vision.extract import FrameColumns, FrameResult, build_tables, extract_video
from gaze_pipeline.vision.face import FaceDetector
from gaze_pipeline.vision.pupil import Pupil
from gaze_pipeline.warehouse.schema import TABLES

from .conftest import write_video


def test_astronaut_one_face_68_points_pupils_inside_eyes(astronaut, vision):
    result = vision(astronaut)
    assert result.face is not None
    assert result.landmarks.shape == (68, 2)
    for eye, pupil in ((RIGHT_EYE, result.right), (LEFT_EYE, result.left)):
        assert pupil.found
        polygon = result.landmarks[eye].astype(np.float32)
        assert cv2.pointPolygonTest(polygon, (pupil.x, pupil.y), False) >= 0
    # The person's right eye is on the image's left.
    assert result.right.x < result.left.x


def test_only_the_largest_face_is_kept(astronaut):
    small = cv2.resize(astronaut, None, fx=0.6, fy=0.6)
    canvas = np.full((600, 1000), 90, np.uint8)
    canvas[50:562, 0:512] = astronaut
    canvas[100 : 100 + small.shape[0], 600 : 600 + small.shape[1]] = small
    face = FaceDetector(upsample=1)(canvas)
    assert face is not None and face.right < 512


@pytest.mark.parametrize("scale,shift", [(1.7, (30.0, -12.5)), (0.45, (-100.0, 250.0))])
def test_features_invariant_to_translation_and_scale(astronaut, vision, scale, shift):
    r = vision(astronaut)
    lm = r.landmarks[None]
    pr = np.array([[r.right.x, r.right.y]])
    pl = np.array([[r.left.x, r.left.y]])
    base = extract_features(lm, pr, pl)
    moved = extract_features(lm * scale + shift, pr * scale + shift, pl * scale + shift)
    for name in base:
        np.testing.assert_allclose(moved[name], base[name], atol=1e-6, err_msg=name)


def test_eyes_and_nose_fill_the_unit_square(astronaut, vision):
    norm = normalize_landmarks(vision(astronaut).landmarks)
    box = norm[27:48]
    np.testing.assert_allclose(box.min(axis=0), [0, 0], atol=1e-12)
    np.testing.assert_allclose(box.max(axis=0), [1, 1], atol=1e-12)


def test_extract_writes_documented_tables(tmp_path, astronaut_frames):
    video = write_video(tmp_path / "video.mp4", astronaut_frames)
    (tmp_path / "glances.csv").write_text("start_s,end_s,label\n0,0.2,road\n0.2,1,left_blindspot\n")
    out = tmp_path / "out"
    assert (
        main(
            ["extract", str(video), "--out", str(out), "--glances", str(tmp_path / "glances.csv"), "--quiet"]
        )
        == 0
    )
    for name, cols in TABLES.items():
        df = pd.read_parquet(out / f"{name}.parquet")
        assert list(df.columns) == [c[0] for c in cols], name
    flags = pd.read_parquet(out / "pruning_flags.parquet")
    assert len(flags) == len(astronaut_frames) and flags.face_found.all()
    feats = pd.read_parquet(out / "features.parquet")
    assert len(feats) == flags.usable.sum() > 0
    assert set(feats.region) == {"road", "left"}  # left_blindspot maps to left


def test_tracking_follows_the_face_like_full_detection(tmp_path, astronaut_frames):
    video = write_video(tmp_path / "video.mp4", astronaut_frames)
    tables = extract_video(video, progress=False)
    assert tables.landmarks.face_found.all()
    # The face moved 3 px right per frame; the fitted nose tip follows within 2 px.
    dx = np.diff(tables.landmarks.x30.to_numpy())
    assert np.all(np.abs(dx - 3) <= 2)


def test_locate_prints_json_and_draws(tmp_path, astronaut, capsys):
    path = tmp_path / "astronaut.png"
    cv2.imwrite(str(path), astronaut)
    assert (
        main(["locate", str(path), "--draw", str(tmp_path / "draw"), "--vision", "dlib", "--method", "cdf"])
        == 0
    )
    record = json.loads(capsys.readouterr().out.strip())
    assert record["image"] == str(path)
    (face,) = record["faces"]
    assert len(face["box"]) == 4 and len(face["landmarks"]) == 68
    assert face["pupils"]["right"]["found"] and face["pupils"]["right"]["reason"] is None
    picture = cv2.imread(str(tmp_path / "draw" / "astronaut.png"))
    assert picture is not None and picture.shape[1] == 720


def test_locate_reports_unreadable_image(tmp_path, capsys):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    assert main(["locate", str(bad)]) == 1
    assert "bad.png" in capsys.readouterr().err


def test_table_problems_catch_bad_tables(tmp_path, astronaut_frames):
    from gaze_pipeline.warehouse.schema import table_problems

    tables = extract_video(write_video(tmp_path / "v.mp4", astronaut_frames[:4]), progress=False)
    assert table_problems("features", tables.features) == []
    bad = tables.features.copy()
    bad.loc[bad.index[0], "label"] = "sky"
    bad.loc[bad.index[1], "x3"] = np.inf
    bad["frame"] = bad.frame.to_numpy()[::-1]
    problems = " | ".join(table_problems("features", bad))
    assert "sky" in problems and "non-finite" in problems and "strictly increasing" in problems
    assert "columns differ" in table_problems("pupils", tables.pupils.drop(columns="left_x"))[0]


def test_a_frame_needs_both_pupils(astronaut, vision):
    """Eye pose is both pupils: a frame whose left eye is closed does not go on to classification."""
    seen = vision(astronaut)
    cols = FrameColumns(3)
    cols.store(0, 0.0, seen)
    cols.store(1, 1 / 30, FrameResult(seen.face, seen.landmarks, seen.right, Pupil.missing("closed", 0.05)))
    cols.store(2, 2 / 30, FrameResult(seen.face, seen.landmarks, Pupil.missing("no_blob", 0.3), seen.left))
    tables = build_tables(cols, None, 30.0)
    flags = tables.pruning_flags
    assert flags.usable.tolist() == [True, False, False]
    assert flags.eye_closed.tolist() == [False, True, False]
    assert flags.alignment_failure.tolist() == [False, False, True]
    assert tables.features.frame.tolist() == [0]


def test_frame_columns_grow_past_the_declared_count(astronaut, vision):
    """Containers declare a frame count a frame or more off: the arrays grow, nothing is lost."""
    seen = vision(astronaut)
    lost = FrameResult(None, None, Pupil.missing("no_face"), Pupil.missing("no_face"))
    cols = FrameColumns(1)
    for i in range(5):
        cols.store(i, i / 30, seen if i % 2 == 0 else lost)
    tables = build_tables(cols, None, 30.0)
    assert cols.frames == 5 and len(tables.landmarks) == 5
    assert tables.landmarks.face_found.tolist() == [True, False, True, False, True]
    assert np.allclose(tables.landmarks.timestamp_s, np.arange(5) / 30)
    assert tables.landmarks.x36.iloc[4] == seen.landmarks[36, 0]
