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


def write_record(folder: Path, meta: dict, rows: pd.DataFrame, repeats: pd.DataFrame | None = None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{FOLDS}.json").write_text(json.dumps(meta))
    rows.to_parquet(folder / f"{FOLDS}.parquet")
    if repeats is not None:
        repeats.to_parquet(folder / "identities_repeats_driver_median.parquet")


def paper_size():
    full = json.loads((RECORD / f"{FOLDS}.json").read_text())
    return full, pd.read_parquet(RECORD / f"{FOLDS}.parquet")


DOC = "# t\n\n## How far it is\n\nNot finished: nothing. Prose.\n\n## Folds grown so far\n"


def test_a_two_pass_record_shows_its_pass_and_both_passes_seconds(tmp_path):
    full, rows = paper_size()
    drivers = sorted(rows.driver.astype(str).unique())[:4]
    settings = full["settings"] | {"preset": "table_stop"}
    meta = {
        "population": {d: full["population"][d] for d in drivers},
        "load_15min": dict.fromkeys(drivers, 2.0),
    }
    first = meta | {"settings": settings | {"repeats": 5}}
    record, doc = tmp_path / "record", tmp_path / "doc.md"
    doc.write_text(DOC)

    def run() -> str:
        tables().main(["--record", str(record), "--doc", str(doc)])
        return doc.read_text()

    # The first pass part-way: the second pass has written nothing yet (its json comes with its first
    # save), and the rows of a fold the json does not list yet (a run writes them first) are left out.
    write_record(record / "first-pass", first | {"seconds": dict.fromkeys(drivers[:3], 500.0)},
                 rows[rows.driver.isin(drivers) & (rows.repeat < 5)])  # fmt: skip
    text = run()
    assert "Not finished: the first pass has 3 of 4 folds. Prose." in text
    assert "Every fold ran this pass's 5 repeats per feature set." in text
    assert "the first has 3 of 4 folds (0.42 h); the second has 0 of 4 folds (0.00 h)" in words(text)
    assert f"| {drivers[0]} | 5 / " in text and drivers[3] not in text.split("| fold |")[1]

    # The first pass ended, the second has ended no fold: the first pass's folds stay in view.
    fifth = rows[rows.driver.isin(drivers) & (rows.repeat < 5)]
    write_record(record / "first-pass", first | {"seconds": dict.fromkeys(drivers, 500.0)}, fifth)
    text = run()
    assert "Not finished: the second pass has 0 of 4 folds." in text
    assert f"| {drivers[3]} | 5 / " in text

    # The second pass ended two folds, on from the first: their seconds are both passes'.
    second = rows[rows.driver.isin(drivers[:2])]
    write_record(record, meta | {"settings": settings, "seconds": dict.fromkeys(drivers[:2], 1300.0)}, second)
    text = run()
    assert "Not finished: the second pass has 2 of 4 folds." in text
    assert "the second has 2 of 4 folds (0.72 h); 1.28 h of forests in all so far" in words(text)
    forests = len(second[second.driver == drivers[0]])
    row = next(line for line in text.splitlines() if line.startswith(f"| {drivers[0]} |"))
    assert f"| 1800 | {1800 / forests:.0f} |" in row  # both passes' seconds, over all its forests
    assert f"{len(second)} forests, 1.00 h of folds." in text
    assert "No fold is grown yet." not in text

    # Both passes done: finished, and a fold's machine is that of the pass that took it longer.
    busy = {**first["load_15min"], drivers[0]: 3.5, drivers[1]: 3.5}
    write_record(
        record / "first-pass", first | {"seconds": dict.fromkeys(drivers, 500.0), "load_15min": busy}, fifth
    )
    done = rows[rows.driver.isin(drivers)]
    seconds = dict.fromkeys(drivers, 1300.0) | {drivers[1]: 1.0}  # the second pass grew nothing for it
    write_record(record, meta | {"settings": settings, "seconds": seconds}, done)
    text = run()
    assert "Finished: all 4 folds are grown. Prose." in text
    assert "h of forests in all." in words(text) and "so far" not in text.split("## Folds grown so far")[1]
    machines = {
        line.split(" | ")[0][2:]: line.split(" | ")[-1]
        for line in text.splitlines()
        if line.startswith("| d")
    }
    assert machines[drivers[0]] == "alone, load 2.00 |" and machines[drivers[1]] == "shared, load 3.50 |"


def test_the_second_pass_is_projected_from_the_first(tmp_path):
    from gaze_pipeline.learning import PRESETS, driver_means, fold_bounds, projected_repeats

    full, rows = paper_size()
    # Folds paper_stop grew far past where table_stop would stop them: ended ones count as grown.
    *drivers, unseen = ["d012", "d013", "d017", "d018", "d019", "d022", "d023"]
    settings = full["settings"] | {"preset": "table_stop"}
    meta = {"population": {d: full["population"][d] for d in [*drivers, unseen]}}
    first = rows[rows.driver.isin(drivers) & (rows.repeat < 5)]
    # Seconds per forest 60-110; two folds grown alone, at 70 and 90.
    seconds = {d: 10.0 * (60 + 10 * k) for k, d in enumerate(drivers)}
    loads = {d: 2.0 if d in ("d013", "d018") else 3.5 for d in drivers}
    record, doc = tmp_path / "record", tmp_path / "doc.md"
    write_record(record / "first-pass", meta | {"settings": settings | {"repeats": 5}, "seconds": seconds,
                                                "load_15min": loads}, first)  # fmt: skip
    second = rows[rows.driver.isin(drivers[:4])]
    # d022 is part-way in the second pass: projected from its 12 forests, not its first pass's 10.
    partway = rows[(rows.driver == "d022") & (rows.repeat < 6)]
    write_record(record, meta | {"settings": settings, "seconds": dict.fromkeys(drivers[:4], 900.0)}, second,
                 partway)  # fmt: skip
    doc.write_text(DOC)
    tables().main(["--record", str(record), "--doc", str(doc)])
    preset = PRESETS["table_stop"]
    others = driver_means(first)
    forests = len(second)
    for d, fold in (("d019", first[first.driver == "d019"]), ("d022", partway)):
        fold = fold.to_dict("records")
        bounds = fold_bounds(fold, others.drop(index=d), preset.stop_spread, preset.min_folds, preset.stop_se)
        forests += sum(projected_repeats(fold, fs, bounds, preset.repeats) for fs in ("head", "head_eye"))
    text = words(doc.read_text())
    assert f"these 6 folds end at about {forests} forests" in text
    assert f"at that rate all 7 at about {forests * 7 / 6:.0f}, " in text
    assert "at 80 s a forest (the median of the first pass's folds grown alone)" in text
