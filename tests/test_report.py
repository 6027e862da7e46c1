"""The gaze report's text: undefined numbers as a dash, never ``nan``; every figure written."""

import re

import numpy as np
import pandas as pd
import pytest

from gaze_pipeline import evaluation as ev
from gaze_pipeline.annotations import REGIONS
from gaze_pipeline.learning import PRESETS, RESULT_COLUMNS
from gaze_pipeline.report import BLANK, ReportInputs, markdown_table, write_report

DRIVERS = [f"d{i:03d}" for i in range(1, 7)]


def _results(rng: np.random.Generator) -> pd.DataFrame:
    rows = []
    for driver in DRIVERS:
        for repeat in range(2):
            for features in ("head", "head_eye"):
                row = {c: float(rng.uniform(0.3, 1.0)) for c in RESULT_COLUMNS}
                row |= {"driver": driver, "repeat": repeat, "features": features}
                row |= {f"confusion_{t}__{p}": int(rng.integers(0, 20)) for t in REGIONS for p in REGIONS}
                rows.append(row)
    results = pd.DataFrame(rows, columns=list(RESULT_COLUMNS))
    # d001 never kept a head-pose decision: its accuracy there, and its increase, are undefined.
    results.loc[(results.driver == "d001") & (results.features == "head"), "accuracy"] = np.nan
    return results


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    rng = np.random.default_rng(0)
    results = _results(rng)
    accuracy = ev.per_driver_accuracy(results)
    owl = pd.DataFrame({"driver": DRIVERS, "owlness": rng.uniform(0.1, 0.6, len(DRIVERS))})
    # Equal thresholds leave the mixed group without drivers.
    middle = float(owl.owlness.median())
    groups, summary = ev.owl_lizard_groups(owl, accuracy, middle, middle)
    screen = ev.correlation_screen(groups[["driver", "owlness", "increase"]])
    out = tmp_path_factory.mktemp("report")
    preset = PRESETS["quick"].as_dict()
    inputs = ReportInputs(results, accuracy, groups, summary, screen, (middle, middle), preset)
    return write_report(out, inputs)


def test_undefined_numbers_show_as_a_dash(report):
    text = report.read_text()
    assert "nan" not in text
    mixed = next(line for line in text.splitlines() if line.startswith("| mixed"))
    assert mixed.split("|")[2].strip() == "0" and mixed.count(BLANK) == 4
    assert "left out, with no confident head-pose or head + eye decision in any repeat: d001" in text


def test_every_figure_the_report_names_is_written(report):
    names = [
        line[line.index("(") + 1 : -1] for line in report.read_text().splitlines() if line.startswith("![")
    ]
    assert len(names) == 6
    for name in names:
        assert (report.parent / name).stat().st_size > 1000


def test_markdown_table_right_aligns_numbers_and_blanks_missing_values():
    df = pd.DataFrame({"group": ["owl", None], "drivers": [2, 0], "increase": [0.12345, np.nan]})
    lines = markdown_table(df, ".2f").splitlines()
    assert lines[1] == "|:--------|----------:|-----------:|"
    assert lines[2] == "| owl     |         2 |       0.12 |"
    assert lines[3] == f"| {BLANK}       |         0 |          {BLANK} |"


def test_the_report_says_how_many_repeats_the_stopping_rule_ran(tmp_path):
    rng = np.random.default_rng(1)
    results = _results(rng)
    results = results[~((results.driver == "d002") & (results.repeat == 1) & (results.features == "head"))]
    accuracy = ev.per_driver_accuracy(results)
    owl = pd.DataFrame({"driver": DRIVERS, "owlness": rng.uniform(0.1, 0.6, len(DRIVERS))})
    groups, summary = ev.owl_lizard_groups(owl, accuracy, 0.3, 0.4)
    screen = ev.correlation_screen(groups[["driver", "owlness", "increase"]])
    preset = PRESETS["paper_stop"].as_dict()
    inputs = ReportInputs(results, accuracy, groups, summary, screen, (0.3, 0.4), preset)
    text = write_report(tmp_path, inputs).read_text()
    assert "1-2 repeats per driver and feature set (median 2;" in text
    assert "under 0.5 points, from 5 to 100)" in text
    assert "100 repeats" not in text
    # How precise: the drivers' standard error beside the forests' (d002's one head repeat: none yet).
    se = ev.per_driver_accuracy(results).accuracy_head_eye.std(ddof=1) / np.sqrt(len(DRIVERS))
    assert (
        f"{100 * se:.2f}/" in text.split("Standard error from the drivers")[1].split("(head + eye pose)")[0]
    )
    assert f"/{BLANK} (head pose)" in text
    inputs = ReportInputs(
        results, accuracy, groups, summary, screen, (0.3, 0.4), PRESETS["table_stop"].as_dict()
    )
    text = write_report(tmp_path, inputs).read_text()
    assert "under 0.2 of the spread between drivers of each figure of the table it enters" in text


def test_confusion_weighs_each_driver_by_a_repeat_whatever_its_repeats():
    rng = np.random.default_rng(2)
    results = _results(rng)
    cols = [c for c in RESULT_COLUMNS if c.startswith("confusion_")]
    head = results[results.features == "head"]
    # d002 runs one more repeat, with other counts: its mean over three repeats is what counts.
    extra = head[head.driver == "d002"].iloc[[0]].assign(repeat=2)
    extra[cols] = 7
    more = pd.concat([results, extra], ignore_index=True)
    expected = head.groupby("driver")[cols].mean()
    expected.loc["d002"] = pd.concat([head[head.driver == "d002"][cols], extra[cols]]).mean()
    got = ev.confusion(more, "head")
    assert got.to_numpy().ravel().tolist() == pytest.approx(expected.sum().to_numpy().tolist())
    assert got.to_numpy().sum() != pytest.approx(more[more.features == "head"][cols].to_numpy().sum())


def test_a_seven_zone_report_shows_its_zones(tmp_path):
    from pathlib import Path

    from gaze_pipeline.learning import result_columns
    from gaze_pipeline.scheme import read_scheme

    scheme = read_scheme(Path(__file__).resolve().parents[1] / "gaze_pipeline" / "schemes" / "vtti7.toml")
    rng = np.random.default_rng(1)
    columns = result_columns(scheme.regions)
    rows = []
    for driver in DRIVERS:
        for features in ("head", "head_eye"):
            row = {c: float(rng.uniform(0.3, 1.0)) for c in columns}
            row |= {"driver": driver, "repeat": 0, "features": features}
            row |= {
                f"confusion_{t}__{p}": int(rng.integers(0, 20))
                for t in scheme.regions
                for p in scheme.regions
            }
            rows.append(row)
    results = pd.DataFrame(rows, columns=columns)
    assert ev.regions_of(results) == scheme.regions
    assert ev.confusion(results, "head").shape == (7, 7)
    assert list(ev.overall(results).columns[-7:]) == [f"accuracy_{r}" for r in scheme.regions]
    accuracy = ev.per_driver_accuracy(results)
    owl = pd.DataFrame({"driver": DRIVERS, "owlness": rng.uniform(0.1, 0.6, len(DRIVERS))})
    groups, summary = ev.owl_lizard_groups(owl, accuracy)
    screen = ev.correlation_screen(groups[["driver", "owlness", "increase"]])
    thresholds = (float(groups.lizard_below.iloc[0]), float(groups.owl_above.iloc[0]))
    inputs = ReportInputs(
        results, accuracy, groups, summary, screen, thresholds, PRESETS["quick"].as_dict(), scheme=scheme
    )
    text = write_report(tmp_path, inputs).read_text()
    assert f"Coding scheme 'vtti-7' (fingerprint {scheme.fingerprint()}): regions forward, " in text
    # The paper's figures are on its 6 regions: no column of them beside 7 zones, a sentence instead.
    assert "| head pose | head + eye pose |\n" in text and "| paper |" not in text
    assert "are on its 6 regions; this scheme's regions are another task" in text
    assert (tmp_path / "confusion.png").stat().st_size > 1000


def test_the_coders_table_keeps_a_drive_whose_kappa_is_undefined():
    from gaze_pipeline.agreement import AGREEMENT_COLUMNS
    from gaze_pipeline.report.report import _coders_lines

    pairs = [("coder 1", "coder 2", "codes"), ("coder 1", "coder 2", "regions"),
             ("model", "coder 1", "regions"), ("model", "coder 2", "regions")]  # fmt: skip
    rows = [[d, "second_coder.csv", *pair, k, 90.0, 300, 1.0] for d, k in (("d001", 0.8), ("d002", np.nan))
            for pair in pairs]  # fmt: skip
    table = pd.DataFrame(rows, columns=["driver", "second_coding", *AGREEMENT_COLUMNS])
    text = "\n".join(_coders_lines(table))
    assert "2 eligible drives coded twice" in text
    assert re.search(rf"\|\s*d002\s*\|\s*{BLANK}\s*\|", text), text
    assert re.search(r"\|\s*median\s*\|\s*0\.800\s*\|", text), text
    assert _coders_lines(table.iloc[:0]) == []
