"""docs/results/tables.py: the paper-size document is what its record writes, and a record grown in
two passes shows the pass it is in, with a fold's seconds over both passes."""

import importlib.util
import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
RECORD = RESULTS / "paper-size"
FOLDS = "identities_folds_driver_median"

pytestmark = pytest.mark.skipif(not (RECORD / f"{FOLDS}.json").is_file(), reason=f"{RECORD}: no record")


def tables():
    spec = importlib.util.spec_from_file_location("results_tables", RESULTS / "tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def words(text: str) -> str:
    return " ".join(text.split())


def test_the_paper_size_document_is_what_its_record_writes(tmp_path):
    record, doc = tmp_path / "paper-size", tmp_path / "paper-size.md"
    shutil.copytree(RECORD, record, ignore=shutil.ignore_patterns("*.png"))
    shutil.copy(RESULTS / "2026-12-21-paper-size.md", doc)
    tables().main(["--record", str(record), "--doc", str(doc)])
    assert (record / "owlness_increase.png").stat().st_size > 0
    # Only the command in the last sentence names other paths.
    written = words(doc.read_text()).replace(f" --record {record} --doc {doc}", "")
    assert written == words((RESULTS / "2026-12-21-paper-size.md").read_text())


def write_record(folder: Path, meta: dict, rows: pd.DataFrame) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{FOLDS}.json").write_text(json.dumps(meta))
    rows.to_parquet(folder / f"{FOLDS}.parquet")


def test_a_two_pass_record_shows_its_pass_and_both_passes_seconds(tmp_path):
    full = json.loads((RECORD / f"{FOLDS}.json").read_text())
    rows = pd.read_parquet(RECORD / f"{FOLDS}.parquet")
    drivers = sorted(rows.driver.astype(str).unique())[:4]
    population = {d: full["population"][d] for d in drivers}
    settings = full["settings"] | {"preset": "table_stop"}
    first_rows = rows[rows.driver.isin(drivers[:3]) & (rows.repeat < 5)]
    record, doc = tmp_path / "record", tmp_path / "doc.md"
    meta = {"population": population, "load_15min": {d: 2.0 for d in drivers}}
    write_record(
        record / "first-pass",
        meta | {"settings": settings | {"repeats": 5}, "seconds": {d: 500.0 for d in drivers[:3]}},
        first_rows,
    )
    write_record(record, meta | {"settings": settings, "seconds": {}}, rows.iloc[:0])
    doc.write_text("# t\n\n## How far it is\n\nNot finished: nothing. Prose.\n\n## Folds grown so far\n")
    run = tables().main
    run(["--record", str(record), "--doc", str(doc)])
    text = doc.read_text()
    assert "Not finished: the first pass has 3 of 4 folds. Prose." in text
    assert "Every fold ran this pass's 5 repeats per feature set." in text
    assert "the first has 3 of 4 folds (0.42 h); the second has 0 of 4 folds (0.00 h)" in words(text)
    assert f"| {drivers[0]} | 5 / " in text and drivers[3] not in text.split("| fold |")[1]

    # The first pass ends; the second grows two folds on from it.
    shutil.rmtree(record)
    first_rows = rows[rows.driver.isin(drivers) & (rows.repeat < 5)]
    write_record(
        record / "first-pass",
        meta | {"settings": settings | {"repeats": 5}, "seconds": {d: 500.0 for d in drivers}},
        first_rows,
    )
    second = rows[rows.driver.isin(drivers[:2])]
    write_record(record, meta | {"settings": settings, "seconds": {d: 1300.0 for d in drivers[:2]}}, second)
    run(["--record", str(record), "--doc", str(doc)])
    text = doc.read_text()
    assert "Not finished: the second pass has 2 of 4 folds." in text
    assert "the second has 2 of 4 folds (0.72 h); 1.28 h of forests in all so far" in words(text)
    forests = len(second[second.driver == drivers[0]])
    row = next(line for line in text.splitlines() if line.startswith(f"| {drivers[0]} |"))
    assert f"| 1800 | {1800 / forests:.0f} |" in row  # both passes' seconds, over all its forests
    assert f"{len(second)} forests, 1.00 h of folds." in text


def test_the_second_pass_is_projected_from_the_first(tmp_path):
    from gaze_pipeline.learning import PRESETS, driver_means, fold_bounds, projected_repeats

    full = json.loads((RECORD / f"{FOLDS}.json").read_text())
    rows = pd.read_parquet(RECORD / f"{FOLDS}.parquet")
    # Folds paper_stop grew far past where table_stop would stop them: ended ones count as grown.
    *drivers, unseen = ["d012", "d013", "d017", "d018", "d019", "d022", "d023"]
    settings = full["settings"] | {"preset": "table_stop"}
    meta = {"population": {d: full["population"][d] for d in [*drivers, unseen]}}
    first = rows[rows.driver.isin(drivers) & (rows.repeat < 5)]
    record, doc = tmp_path / "record", tmp_path / "doc.md"
    write_record(
        record / "first-pass",
        meta | {"settings": settings | {"repeats": 5}, "seconds": {d: 600.0 for d in drivers}},
        first,
    )
    second = rows[rows.driver.isin(drivers[:5])]
    write_record(record, meta | {"settings": settings, "seconds": {d: 900.0 for d in drivers[:5]}}, second)
    doc.write_text("# t\n\n## How far it is\n\nNot finished: nothing.\n\n## Folds grown so far\n")
    tables().main(["--record", str(record), "--doc", str(doc)])
    # The five the second pass ended as grown, the sixth from its first pass's standard errors.
    preset = PRESETS["table_stop"]
    last = first[first.driver == drivers[5]].to_dict("records")
    bounds = fold_bounds(
        last, driver_means(first).drop(index=drivers[5]), preset.stop_spread, preset.min_folds, preset.stop_se
    )
    forests = len(second) + sum(
        projected_repeats(last, fs, bounds, preset.repeats) for fs in ("head", "head_eye")
    )
    text = words(doc.read_text())
    assert f"these 6 folds end at about {forests} forests" in text
    assert f"at that rate all 7 at about {forests * 7 / 6:.0f}, " in text
    assert "at 60 s a forest (the first pass's median)" in text
