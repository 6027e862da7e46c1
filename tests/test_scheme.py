"""The coding scheme file: the default is the paper's, bad files get one line, and classify refuses
a model trained on another scheme before the pass over the video."""

import re
from dataclasses import replace
from pathlib import Path

import pytest

from gaze_pipeline.annotations import DEFAULT_REGION_OF_LABEL, LABELS, REGIONS
from gaze_pipeline.cli import main
from gaze_pipeline.glances.metrics import OFF_ROAD
from gaze_pipeline.scheme import (
    DEFAULT_SCHEME,
    SCHEME_VARIABLE,
    SchemeError,
    active_scheme,
    is_default,
    read_scheme,
    versioned,
)

from .test_bad_input import clip, model  # noqa: F401 (fixtures)

GOOD = """name = "vtti-7"
excluded = ["No Eyes Visible"]

[[region]]
name = "forward"
labels = ["Forward"]
on_road = true
direction = [0, 0]

[[region]]
name = "left"
labels = ["Left Window", "Left Mirror"]
direction = [-35, -2]

[[region]]
name = "right"
labels = ["Right Window", "Right Mirror", "Passenger"]
direction = [36, -4]

[aliases]
"forward" = "Forward"
"""


def test_the_default_scheme_is_the_papers():
    assert LABELS == ("road", "center_stack", "instrument_cluster", "rearview_mirror", "left", "right",
                      "left_blindspot", "right_blindspot", "passenger", "uncodable", "other")  # fmt: skip
    assert REGIONS == ("road", "center_stack", "instrument_cluster", "rearview_mirror", "left", "right")
    assert DEFAULT_REGION_OF_LABEL["passenger"] == "right" and "uncodable" not in DEFAULT_REGION_OF_LABEL
    assert DEFAULT_SCHEME.on_road == ("road",) and OFF_ROAD == REGIONS[1:]
    assert DEFAULT_SCHEME.aliases["Left Mirror"] == "left"


def test_a_lab_scheme_reads(tmp_path):
    path = tmp_path / "vtti.toml"
    path.write_text(GOOD)
    scheme = read_scheme(path)
    assert scheme.regions == ("forward", "left", "right") and scheme.off_road == ("left", "right")
    assert scheme.labels[-1] == "No Eyes Visible" and scheme.region_of_label["Passenger"] == "right"
    assert scheme.fingerprint() != DEFAULT_SCHEME.fingerprint()
    assert scheme.with_mapping(scheme.region_of_label).fingerprint() == scheme.fingerprint()


TWO_REGIONS = GOOD.replace('["Right Window", "Right Mirror"', '["Left Mirror", "Right Mirror"')
BAD = {  # kind: (file, what the one line says)
    "one label in two regions": (TWO_REGIONS, "label 'Left Mirror' maps to two regions, 'left' and 'right'"),
    "no on-road region": (GOOD.replace("on_road = true\n", ""), "no on-road region; set on_road = true"),
    "a label both in a region and excluded": (
        GOOD.replace('["No Eyes Visible"]', '["Passenger"]'),
        "label 'Passenger' maps to region 'right' and is also excluded",
    ),
    "an alias to no label": (
        GOOD + '"fwd" = "Straight"\n',
        "alias 'fwd' maps to 'Straight', which is no label",
    ),
    "a region named twice": (GOOD.replace('name = "right"', 'name = "left"'), "region 'left' is named twice"),
    "a direction that is not two numbers": (
        GOOD.replace("[-35, -2]", '"left"'),
        "direction must be [yaw, pitch]",
    ),
    "TOML that does not parse": (GOOD + "[[region\n", "not a readable TOML coding scheme"),
}


@pytest.mark.parametrize("kind", BAD)
def test_a_bad_scheme_gets_one_line(kind, tmp_path, capsys):
    text, message = BAD[kind]
    path = tmp_path / "scheme.toml"
    path.write_text(text)
    with pytest.raises(SchemeError, match="^" + str(path).replace(".", r"\.")):
        read_scheme(path)
    # Through the command line: one line, nothing run.
    coding = tmp_path / "a.csv"
    coding.write_text("start_s,end_s,label\n0,1,Forward\n")
    assert main(["agree", str(coding), str(coding), "--fps", "30", "--scheme", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(path) in err and message in err, err


def test_agree_compares_a_lab_schemes_regions(tmp_path, capsys):
    path = tmp_path / "vtti.toml"
    path.write_text(GOOD)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("start_s,end_s,label\n0,1,Forward\n1,2,Left Window\n")
    b.write_text("start_s,end_s,label\n0,1,Forward\n1,2,Left Mirror\n")
    assert main(["agree", str(a), str(b), "--fps", "10", "--scheme", str(path)]) == 0
    out = capsys.readouterr().out
    assert "kappa 1.0000\n" in out and "regions of scheme 'vtti-7'" in out


def test_classify_refuses_a_model_of_another_scheme(model, clip, tmp_path, capsys):  # noqa: F811
    from gaze_pipeline.learning.forest_store import load_forest, read_header, save_forest

    header = read_header(model)
    other = read_scheme_text(tmp_path, GOOD)
    about = header["metadata"] | {"scheme": other.as_dict()}
    path = save_forest(tmp_path / "other.forest", load_forest(model), header["features"], about)
    out = tmp_path / "out"
    assert (
        main(["classify", str(clip / "video.avi"), "--out", str(out), "--model", str(path), "--quiet"]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "trained on coding scheme 'vtti-7' (regions forward, left, right)" in err
    assert "--scheme FILE" in err and not any(out.glob("*.parquet"))
    # The paper's model on the paper's scheme still runs (test_bad_input's classify tests).
    assert read_header(model)["metadata"].get("scheme", DEFAULT_SCHEME.as_dict()) == DEFAULT_SCHEME.as_dict()


def read_scheme_text(folder, text):
    path = folder / "scheme.toml"
    path.write_text(text)
    return read_scheme(path)


VTTI7 = Path(__file__).resolve().parents[1] / "gaze_pipeline" / "schemes" / "vtti7.toml"
#: The digest of the paper's glances and motion below, from main's code before schemes reached the renderer.
PAPER_DIGEST = "9dc3e12f34544abd"


def test_the_project_scheme_is_gaze_scheme(tmp_path, monkeypatch):
    monkeypatch.delenv(SCHEME_VARIABLE, raising=False)
    assert active_scheme() is DEFAULT_SCHEME
    monkeypatch.setenv(SCHEME_VARIABLE, str(VTTI7))
    scheme = active_scheme()
    assert scheme.name == "vtti-7" and len(scheme.regions) == 7 and scheme.on_road == ("forward",)
    assert scheme.aliases["Over the Shoulder"] == "over_the_shoulder"
    assert "over_the_shoulder" not in scheme.region_of_label  # excluded, not a region
    bad = tmp_path / "bad.toml"
    bad.write_text("[[region\n")
    monkeypatch.setenv(SCHEME_VARIABLE, str(bad))
    with pytest.raises(SchemeError, match=f"^{SCHEME_VARIABLE}: {re.escape(str(bad))}: not a readable TOML"):
        active_scheme()


def test_code_versions_carry_a_scheme_other_than_the_papers():
    vtti = read_scheme(VTTI7)
    assert versioned("3", DEFAULT_SCHEME) == "3"  # what the paper's scheme wrote stays fresh
    assert versioned("3", vtti) == f"3+scheme-{vtti.digest()}" != versioned("3", DEFAULT_SCHEME)
    # The same regions read through other aliases make other tables from the same files.
    aliased = replace(DEFAULT_SCHEME, aliases=DEFAULT_SCHEME.aliases | {"Straight": "road"})
    assert aliased.fingerprint() == DEFAULT_SCHEME.fingerprint() and versioned("3", aliased) != "3"
    # The same content read from another path is the paper's.
    assert is_default(replace(DEFAULT_SCHEME, name="copy", path=None))


@pytest.mark.parametrize("name", ["all", "none"])
def test_a_region_named_as_the_tables_own_rows_is_refused(tmp_path, name):
    path = tmp_path / "scheme.toml"
    path.write_text(GOOD.replace('name = "left"', f'name = "{name}"'))
    with pytest.raises(SchemeError, match=f"region '{name}': the tables use 'all' and 'none'"):
        read_scheme(path)


def test_the_papers_scheme_renders_as_it_always_did():
    from gaze_pipeline.synth.behaviour import OFF_ROAD, PAPER_PLAN, SUB_LABELS, VEHICLES, glance_plan

    assert glance_plan(DEFAULT_SCHEME) is PAPER_PLAN
    assert PAPER_PLAN.away == OFF_ROAD and PAPER_PLAN.sub_labels is SUB_LABELS
    assert PAPER_PLAN.directions["xc60"] is VEHICLES["xc60"]["directions"]
    # A copy of the paper's scheme with its own directions is drawn toward them.
    moved = replace(DEFAULT_SCHEME, directions=DEFAULT_SCHEME.directions | {"left": (-45.0, 0.0)})
    plan = glance_plan(moved)
    assert plan is not PAPER_PLAN and plan.directions["xc60"]["left_blindspot"] == (-45.0, 0.0)


def test_a_seven_zone_drive_is_drawn_in_its_zones_toward_their_directions():
    import numpy as np

    from gaze_pipeline.synth.behaviour import Strategy, glance_plan, glance_sequence, simulate_motion

    vtti = read_scheme(VTTI7)
    plan = glance_plan(vtti)
    glances = glance_sequence(np.random.default_rng(1), 300.0, plan=plan)
    assert set(glances.label) <= set(vtti.labels) and plan.road == "forward"
    seconds = {}
    for start, end, label in zip(glances.start_s, glances.end_s, glances.label):
        region = vtti.region_of_label.get(label)
        seconds[region] = seconds.get(region, 0.0) + end - start
    # Every zone is looked at, and for about as long as the others (the least seen comes next).
    away = [seconds[r] for r in vtti.off_road]
    assert min(away) > 0.6 * max(away) and seconds["forward"] > 0
    assert {"left_window", "left_mirror", "right_window", "right_mirror"} <= set(glances.label)
    # A lizard's eyes do the looking: its gaze in a long glance reaches its zone's direction.
    motion = simulate_motion(
        np.random.default_rng(2), glances, Strategy(owlness=0.0, direction_noise=0.0, head_sway_deg=0.0),
        "equinox", 9000, 30.0, plan=plan,
    )  # fmt: skip
    length = np.where(
        [label in vtti.region_of_label for label in glances.label], glances.end_s - glances.start_s, 0
    )
    i = int(np.argmax(length))
    frame = int((glances.end_s[i] - 0.05) * 30)
    target = vtti.directions[vtti.region_of_label[glances.label[i]]]
    gaze = motion.head_yaw[frame] + motion.eye_yaw[frame], motion.head_pitch[frame] + motion.eye_pitch[frame]
    assert length[i] > 1 and np.allclose(gaze, target, atol=1.5), (glances.label[i], gaze, target)


def test_predicted_glances_go_out_for_correction_in_the_schemes_labels(tmp_path):
    import numpy as np
    import pandas as pd

    from gaze_pipeline.annotation_files import (
        ImportSettings,
        glances_of_table,
        read_annotations,
        write_for_correction,
    )

    vtti = read_scheme(VTTI7)
    table = pd.DataFrame(
        {
            "region": ["forward", "left_window_mirror", "passenger"],
            "start_s": [0.0, 1.0, 2.5],
            "end_s": [1.0, 2.5, 3.0],
        }
    )
    # The paper's regions are their own labels: its files are as they always were.
    assert glances_of_table(table.assign(region=["road", "left", "right"])).label == ("road", "left", "right")
    glances = glances_of_table(table, vtti)
    assert glances.label == ("forward", "left_window", "passenger")  # a zone's first label
    paths = write_for_correction(
        tmp_path / "g.eaf", tmp_path / "g.boris", {"posterior": glances}, None, 30.0, 3.0, vtti.labels
    )
    for kind, key in (("eaf", "tier"), ("boris", "subject")):
        back = read_annotations(paths[kind], ImportSettings(**{key: "posterior"}), vtti, duration_s=3.0)
        assert [vtti.region_of_label[label] for label in back.label] == list(table.region)
        assert np.abs(back.end_s - table.end_s.to_numpy()).max() <= 0.001
    assert "left_window_mirror" not in paths["eaf"].read_text()  # the vocabulary is the scheme's labels


def test_extract_labels_frames_in_the_projects_scheme(clip, tmp_path, monkeypatch, capsys):  # noqa: F811
    import pandas as pd

    glances = tmp_path / "glances.csv"
    glances.write_text("start_s,end_s,label\n0,0.2,forward\n0.2,0.4,left_mirror\n")
    argv = ["extract", str(clip / "video.avi"), "--glances", str(glances), "--quiet"]
    monkeypatch.delenv(SCHEME_VARIABLE, raising=False)
    assert main([*argv, "--out", str(tmp_path / "paper")]) == 2  # not the paper's labels
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{glances}:2: unknown label 'forward'" in err
    monkeypatch.setenv(SCHEME_VARIABLE, str(VTTI7))
    assert main([*argv, "--out", str(tmp_path / "vtti")]) == 0
    flags = pd.read_parquet(tmp_path / "vtti" / "pruning_flags.parquet")
    assert set(flags.label.dropna()) == {"forward", "left_mirror"}
    features = pd.read_parquet(tmp_path / "vtti" / "features.parquet")
    assert (
        set(features.region.dropna()) <= {"forward", "left_window_mirror"} and features.region.notna().any()
    )


def test_the_papers_glances_and_motion_are_those_of_main():
    """The paper's glance sequence and motion, digested: the values gaze-pipeline drew before schemes
    reached the renderer (computed with main's code at the branch point), every label included."""
    import hashlib

    import numpy as np

    from gaze_pipeline.synth.behaviour import Strategy, glance_sequence, simulate_motion

    g = glance_sequence(np.random.default_rng(7), 120.0)
    m = simulate_motion(np.random.default_rng(8), g, Strategy(owlness=0.6), "equinox", 3600, 30.0)
    digest = hashlib.sha256()
    for a in (g.start_s, g.end_s, m.head_yaw, m.head_pitch, m.eye_yaw, m.eye_pitch, m.openness):
        digest.update(np.round(np.asarray(a, dtype=np.float64), 9).tobytes())
    digest.update(repr(g.label).encode())
    assert len(g.label) == 118 and set(g.label) == set(LABELS)
    assert digest.hexdigest()[:16] == PAPER_DIGEST


@pytest.mark.parametrize("command", ["synth", "demo"])
def test_a_bad_scheme_stops_synth_and_demo_before_any_work(command, tmp_path, monkeypatch, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(TWO_REGIONS)
    monkeypatch.setenv("GAZE_DATA_DIR", str(tmp_path / "data"))
    out = ["--out", str(tmp_path / "drives")] if command == "synth" else []
    assert main([command, "--scheme", str(bad), "--drivers", "1", "--seconds", "1", *out]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{bad}: label 'Left Mirror' maps to two regions" in err
    assert not (tmp_path / "drives").exists() and not (tmp_path / "data").exists()
    # The same file named by GAZE_SCHEME: the line names the variable too.
    monkeypatch.setenv(SCHEME_VARIABLE, str(bad))
    assert main([command, "--drivers", "1", "--seconds", "1", *out]) == 2
    assert (
        capsys.readouterr()
        .err.strip()
        .startswith(f"gaze-pipeline {command}: error: {SCHEME_VARIABLE}: {bad}:")
    )


def test_a_good_scheme_option_overrides_a_bad_gaze_scheme(tmp_path, monkeypatch):
    # demo --scheme FILE hands FILE to the Dagster processes; the variable it replaces is not read.
    from gaze_pipeline.cli.orchestration import _dagster_env

    bad = tmp_path / "bad.toml"
    bad.write_text(TWO_REGIONS)
    monkeypatch.setenv("GAZE_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.setenv(SCHEME_VARIABLE, str(bad))
    with pytest.raises(SchemeError, match=f"^{SCHEME_VARIABLE}: "):
        _dagster_env()
    assert _dagster_env(read_scheme(VTTI7))[SCHEME_VARIABLE] == str(VTTI7.resolve())
