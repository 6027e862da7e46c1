import json
from dataclasses import replace

import cv2
import numpy as np
import pandas as pd
import pytest

from gaze_pipeline.annotations import LABELS, read_glances
from gaze_pipeline.cli import main
from gaze_pipeline.features import extract_features, owlness
from gaze_pipeline.markup import N_LANDMARKS, RIGHT_EYE
from gaze_pipeline.synth import TRUTH_COLUMNS, plan_population, render_drive
from gaze_pipeline.synth.render import FPS, HeadRenderer, rotation, simulate_lighting
from gaze_pipeline.vision.extract import extract_video
from gaze_pipeline.vision.video import read_frames


@pytest.fixture(scope="module")
def model(face_model):
    return face_model


def _frames(path):
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, f = cap.read()
        if not ok:
            return np.array(out)
        out.append(f)


def test_same_seed_same_truth_and_frames(tmp_path, model):
    spec = plan_population(2, 5, ["astronaut"])[1]
    a = render_drive(spec, model, 1.0, tmp_path / "a").path
    b = render_drive(spec, model, 1.0, tmp_path / "b").path
    pd.testing.assert_frame_equal(pd.read_parquet(a / "truth.parquet"), pd.read_parquet(b / "truth.parquet"))
    assert np.array_equal(_frames(a / "video.mp4"), _frames(b / "video.mp4"))
    assert (a / "glances.csv").read_text() == (b / "glances.csv").read_text()
    other = render_drive(replace(spec, seed=spec.seed + 1), model, 1.0, tmp_path / "c").path
    assert not pd.read_parquet(other / "truth.parquet").equals(pd.read_parquet(a / "truth.parquet"))


@pytest.mark.slow
def test_cli_synth_writes_valid_drives(tmp_path):
    out = tmp_path / "drives"
    assert (
        main(
            [
                "synth",
                "--drivers",
                "2",
                "--seconds",
                "2",
                "--seed",
                "3",
                "--out",
                str(out),
                "--quiet",
                "--jobs",
                "1",
            ]
        )
        == 0
    )
    drives = sorted(p.name for p in out.iterdir())
    assert drives == ["d001", "d002"]  # and no half-rendered temporary folders
    for d in out.iterdir():
        glances = read_glances(d / "glances.csv")  # validates vocabulary, order and overlap
        assert set(glances.label) <= set(LABELS)
        assert glances.start_s[0] == 0 and glances.end_s[-1] == pytest.approx(2.0)
        assert np.all(glances.end_s > glances.start_s)
        truth = pd.read_parquet(d / "truth.parquet")
        expected = [c for c in TRUTH_COLUMNS if " " not in c and "," not in c]
        assert set(expected) <= set(truth.columns)
        assert {f"x{i}" for i in range(N_LANDMARKS)} <= set(truth.columns)
        assert len(truth) == 60 and truth.frame.is_monotonic_increasing
        assert truth.detectable.dtype == bool
        meta = json.loads((d / "drive.json").read_text())
        assert meta["driver_id"] == d.name and meta["vehicle"] in ("equinox", "xc60")
        assert {"seed", "renderer_version", "strategy", "camera"} <= set(meta)
        assert sum(1 for _ in read_frames(d / "video.mp4")) == 60
        # About 18 MB a minute over a whole drive; 2 s carry the first frame's overhead too.
        # (OpenCV's default rate for mp4v wrote 100 MB a minute.)
        assert (d / "video.mp4").stat().st_size * 30 < 25e6


def test_rotation_is_yaw_then_pitch_then_roll():
    def elementary(yaw, pitch, roll):
        # About camera y (yaw), x (pitch; up is -y, so its sign flips) and z (roll), in that order.
        y, p, r = np.radians([yaw, -pitch, roll])
        ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
        rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
        rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
        return ry @ rx @ rz

    rng = np.random.default_rng(0)
    for yaw, pitch, roll in rng.uniform(-180, 180, (200, 3)):
        np.testing.assert_allclose(
            rotation(yaw, pitch, roll), elementary(yaw, pitch, roll), rtol=0, atol=1e-12
        )
    # Facing the camera (-z), a yaw to the driver's right turns the face to image left (-x), and a
    # pitch up turns it up (-y).
    np.testing.assert_allclose(rotation(90, 0, 0) @ [0, 0, -1], [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rotation(0, 90, 0) @ [0, 0, -1], [0, -1, 0], atol=1e-12)


def test_glance_sequence_uses_the_eleven_labels(tmp_path, model):
    spec = plan_population(1, 11, ["astronaut"])[0]
    from gaze_pipeline.synth.behaviour import glance_sequence

    glances = glance_sequence(np.random.default_rng(0), 600.0)
    assert set(glances.label) == set(LABELS)
    durations = glances.end_s[:-1] - glances.start_s[:-1]
    off_road = np.array([lab != "road" for lab in glances.label[:-1]])
    assert 0.5 <= np.median(durations[off_road]) <= 2.0
    assert spec.strategy.owlness > 0


def _truth_owlness(truth: pd.DataFrame) -> float:
    lm = np.stack([truth[[f"{a}{i}" for i in range(N_LANDMARKS)]].to_numpy() for a in "xy"], axis=2)
    pr = truth[["right_pupil_x", "right_pupil_y"]].to_numpy()
    f = extract_features(lm, pr, truth[["left_pupil_x", "left_pupil_y"]].to_numpy())
    open_ = truth.eye_openness.to_numpy() > 0.6
    nose = np.stack([f["nose_tip_x"], f["nose_tip_y"]], 1)[open_]
    pupil = np.stack([f["right_pupil_x"], f["right_pupil_y"]], 1)[open_]
    return owlness(nose, pupil)


def test_owl_moves_the_head_lizard_moves_the_eyes(tmp_path, model):
    base = plan_population(1, 2, ["astronaut"])[0]
    owl = replace(base, driver_id="owl", strategy=replace(base.strategy, owlness=1.0, owlness_noise=0.0))
    lizard = replace(
        base, driver_id="lizard", strategy=replace(base.strategy, owlness=0.0, owlness_noise=0.0)
    )
    t_owl = pd.read_parquet(render_drive(owl, model, 8.0, tmp_path).path / "truth.parquet")
    t_liz = pd.read_parquet(render_drive(lizard, model, 8.0, tmp_path).path / "truth.parquet")
    # Far targets force even a lizard's head to turn, and an owl's eyes lead its head in every
    # shift, so neither contrast is total.
    assert t_owl.head_yaw.abs().mean() > 2 * t_liz.head_yaw.abs().mean()
    assert t_liz.eye_yaw.abs().mean() > 2 * t_owl.eye_yaw.abs().mean()
    assert _truth_owlness(t_owl) > _truth_owlness(t_liz) + 0.3


def test_vision_path_finds_the_rendered_face(tmp_path, model):
    spec = plan_population(3, 1, ["astronaut"])[0]
    drive = render_drive(spec, model, 2.0, tmp_path).path
    truth = pd.read_parquet(drive / "truth.parquet")
    tables = extract_video(drive / "video.mp4", progress=False)
    found = tables.landmarks.face_found.to_numpy()
    easy = truth.detectable.to_numpy()
    assert found[easy].mean() >= 0.9
    ok = found & easy
    err = np.hypot(tables.landmarks.x30[ok] - truth.x30[ok], tables.landmarks.y30[ok] - truth.y30[ok])
    assert np.median(err) < 5


def test_lids_follow_the_eyes_down_so_the_pupil_stays_between_them(tmp_path, model):
    base = plan_population(1, 2, ["astronaut"])[0]
    lizard = replace(base, strategy=replace(base.strategy, owlness=0.0, owlness_noise=0.0))
    truth = pd.read_parquet(render_drive(lizard, model, 12.0, tmp_path).path / "truth.parquet")
    down = truth[(truth.eye_pitch < -12) & (truth.eye_openness > 0.8)]
    assert len(down) > 10
    for _, row in down.iterrows():
        lids = np.array([[row[f"x{i}"], row[f"y{i}"]] for i in range(N_LANDMARKS)[RIGHT_EYE]], np.float32)
        pupil = (float(row.right_pupil_x), float(row.right_pupil_y))
        assert cv2.pointPolygonTest(lids, pupil, True) > 0  # strictly inside the lid opening


def test_glasses_reflect_in_short_spells_over_the_whole_drive(model):
    # Spells of a second or two take frames from every region alike; long or periodic ones would
    # empty one region of a glasses wearer's drive.
    rng = np.random.default_rng(0)
    n = int(60 * FPS)
    shares, longest = [], []
    for spec in plan_population(8, 3, ["astronaut"]):
        lenses = HeadRenderer(model, replace(spec, glasses=True))
        sway = rng.normal(0, 2.0, (2, n))  # a driver looking at the road
        reflects = lenses.lenses_reflect(sway[0], sway[1], simulate_lighting(rng, n, FPS).sky)
        edges = np.flatnonzero(np.diff(np.r_[0, reflects.astype(int), 0]))
        shares.append(reflects.mean())
        longest.append((edges[1::2] - edges[::2]).max() / FPS)
    assert 0.2 < np.mean(shares) < 0.45 and max(longest) < 8.0, (shares, longest)


@pytest.mark.slow
def test_synth_skips_photos_that_cannot_serve_and_names_them(tmp_path, astronaut, capsys):
    faces = tmp_path / "faces"
    faces.mkdir()
    cv2.imwrite(str(faces / "astronaut.png"), astronaut)
    cv2.imwrite(str(faces / "wall.png"), np.full((300, 300), 128, np.uint8))
    out = tmp_path / "drives"
    args = [
        "synth",
        "--drivers",
        "1",
        "--seconds",
        "0.2",
        "--faces",
        str(faces),
        "--out",
        str(out),
        "--quiet",
    ]
    assert main([*args, "--jobs", "1"]) == 0
    err = capsys.readouterr().err
    assert "wall.png: skipped, no frontal face found" in err and "astronaut.png" not in err
    assert json.loads((out / "d001" / "drive.json").read_text())["photo"] == "astronaut.png"

    (faces / "astronaut.png").unlink()
    assert main([*args, "--out", str(tmp_path / "none")]) == 2
    assert "no photo can serve as a source face (wall.png: no frontal face found" in capsys.readouterr().err
