"""The coding scheme file: the default is the paper's, bad files get one line, and classify refuses
a model trained on another scheme before the pass over the video."""

import pytest

from gaze_pipeline.annotations import DEFAULT_REGION_OF_LABEL, LABELS, REGIONS
from gaze_pipeline.cli import main
from gaze_pipeline.glances.metrics import OFF_ROAD
from gaze_pipeline.scheme import DEFAULT_SCHEME, SchemeError, read_scheme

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
