"""The benchmark scripts start and explain themselves, and their own arithmetic is right."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from .conftest import BENCHMARKS

SCRIPTS = sorted(p for p in BENCHMARKS.glob("*.py") if not p.name.startswith("_"))


@pytest.mark.slow
def test_every_benchmark_answers_help():
    # All at once: each is mostly imports, and a broken import or argument table fails here.
    procs = {
        p.name: subprocess.Popen(
            [sys.executable, str(p), "--help"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        for p in SCRIPTS
    }
    failed = {}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=300)
        if proc.returncode != 0 or b"usage:" not in out:
            failed[name] = err.decode()[-500:]
    assert not failed, failed
    assert len(procs) >= 20


def test_similarity_to_recovers_a_rotation_and_scale(bench):
    similarity_to = bench("normalisation_variants").similarity_to
    rng = np.random.default_rng(0)
    shape = rng.normal(size=(68, 2))
    angle = np.radians(12.0)
    rotation = np.array([[np.cos(angle), np.sin(angle)], [-np.sin(angle), np.cos(angle)]])
    target = 0.7 * shape @ rotation + [3.0, -1.0]
    scale, found = similarity_to(shape, target)
    assert scale == pytest.approx(0.7)
    np.testing.assert_allclose(found, rotation, atol=1e-12)
    # A mirror image is not a rotation: the best proper rotation is returned, not the reflection.
    _, proper = similarity_to(shape, shape * [-1.0, 1.0])
    assert np.linalg.det(proper) == pytest.approx(1.0)


def test_procrustes_maps_each_driver_onto_the_mean_shape(bench):
    nv = bench("normalisation_variants")
    from gaze_pipeline.features import HEAD_FEATURES

    rng = np.random.default_rng(1)
    base = rng.normal(size=(68, 2))
    rows = []
    for driver, scale in (("a", 1.0), ("b", 2.0)):
        for _ in range(5):
            frame = scale * (base + rng.normal(scale=0.01, size=base.shape))
            rows.append(dict(zip(HEAD_FEATURES, frame.ravel(), strict=True)) | {"driver": driver})
    aligned = nv.procrustes(pd.DataFrame(rows))
    medians = aligned.groupby("driver")[list(HEAD_FEATURES)].median()
    # Both drivers end at one size: the mean shape's, 1.5 times the base.
    np.testing.assert_allclose(medians.loc["a"], medians.loc["b"], atol=0.05)
    assert np.std(medians.loc["a"].to_numpy()) == pytest.approx(
        1.5 * np.std(base - base.mean(0), axis=None), rel=0.05
    )


def test_identity_share_separates_a_driver_offset_from_gaze(bench):
    identity_share = bench("identity_sources").identity_share
    rng = np.random.default_rng(2)
    drivers = np.repeat(np.array(list("abcdefgh")), 200)
    road = np.tile(np.arange(200) < 150, 8)
    gaze = np.where(road, 0.0, rng.choice([-1.0, 1.0], size=len(road)))
    offset = pd.Series(rng.normal(scale=3.0, size=8), index=list("abcdefgh"))[drivers].to_numpy()
    values = pd.DataFrame({"identity": offset + 0.01 * gaze, "gaze": gaze + 0.01 * offset})
    share = identity_share(values, drivers, road)
    assert share["identity"] > 0.8
    assert share["gaze"] < 0.05


def test_the_readme_lists_every_benchmark():
    readme = (BENCHMARKS.parent / "README.md").read_text()
    block = readme.split("## Benchmarks", 1)[1].split("```", 2)[1]
    missing = [p.name for p in SCRIPTS if f"python benchmarks/{p.name}" not in block]
    assert not missing, f"add these to the README's Benchmarks list: {missing}"


def _fold_rows(drivers):
    return pd.DataFrame(
        [{"driver": d, "repeat": r, "features": fs, "accuracy": 0.9, "kept_share": 0.2, "accuracy_all": 0.7}
         for d in drivers for r in range(2) for fs in ("head", "head_eye")]
    )  # fmt: skip


def test_the_fold_record_resumes_only_what_it_was_grown_on(bench, tmp_path):
    ids = bench("identities")
    settings = {"preset": "paper_stop", "normalisation": "driver_median", "n_jobs": 2}
    population = {"d001": [1800, 1500, 123.456, 789.0], "d002": [1700, 1400, -5.0, 99.0]}
    meta = {"settings": settings, "population": population, "seconds": {"d001": 600.0}}
    # d002's rows as a crash between the two writes would leave them: not listed in the json. The
    # repeats of folds not ended: d003's part-way, and d001's from before it ended (not kept).
    ids.save_record(tmp_path, meta, _fold_rows(["d001", "d002"]), _fold_rows(["d001", "d003"]))

    again = {d: [v * (1 + 1e-9) for v in values] for d, values in population.items()}
    loaded, rows, repeats = ids.load_record(tmp_path, settings, again)  # another CPU's rounding
    assert loaded["seconds"] == {"d001": 600.0}
    assert set(rows.driver) == {"d001"} and len(rows) == 4
    assert set(repeats.driver) == {"d003"} and len(repeats) == 4
    table = ids.fold_table(rows, loaded)
    assert table.loc["d001", "head repeats"] == 2 and table.loc["d001", "s per forest"] == 150.0
    assert table["load, 15 min"].isna().all()  # not recorded for this fold

    with pytest.raises(ValueError, match="identities_folds_driver_median.json.*grown with"):
        ids.load_record(tmp_path, settings | {"n_jobs": 1}, population)
    moved = population | {"d002": [1700, 1400, -5.01, 99.0]}
    with pytest.raises(ValueError, match="another population"):
        ids.load_record(tmp_path, settings, moved)
    with pytest.raises(ValueError, match="another population"):
        ids.load_record(tmp_path, settings, {"d001": population["d001"]})
    fresh, none, no_repeats = ids.load_record(tmp_path, settings | {"normalisation": "paper"}, population)
    assert fresh["seconds"] == {} and none.empty and no_repeats.empty
    ids.save_record(tmp_path, meta, _fold_rows(["d001"]), _fold_rows([]))  # every fold ended
    assert not (tmp_path / "identities_repeats_driver_median.parquet").exists()
    assert ids.load_record(tmp_path, settings, population)[2].empty


def test_the_paper_table_comes_from_a_records_rows_and_owlness(bench):
    ids = bench("identities")
    from gaze_pipeline.annotations import REGIONS

    # Six drivers: the three lowest in owlness gain 30 points from eye pose, the others 5; d6 keeps
    # no head decision, so its kept increase is undefined and the kept r is over the other five.
    owlness = {"d1": 0.1, "d2": 0.15, "d3": 0.2, "d4": 0.5, "d5": 0.55, "d6": 0.6}
    rows = []
    for d, m in owlness.items():
        gain = 0.3 if m < 0.3 else 0.05
        for repeat in range(2):
            for fs, every in (("head", 0.6), ("head_eye", 0.6 + gain)):
                none = d == "d6" and fs == "head"
                rows.append(
                    {"driver": d, "repeat": repeat, "features": fs, "accuracy_all": every,
                     "accuracy": np.nan if none else min(every + 0.1, 1.0),
                     "kept_decisions": 0 if none else 40, "kept_share": 0.0 if none else 0.1,
                     "natural_kept_share": 0.1,
                     "decision_rate_detected_hz": 3.0, "decision_rate_all_hz": 2.5}
                    | {f"accuracy_{r}": every for r in REGIONS}
                )  # fmt: skip
    owl = pd.DataFrame({"driver": list(owlness), "owlness": list(owlness.values())})
    table = ids.paper_table(pd.DataFrame(rows), owl)
    assert table["every decision, head"] == pytest.approx(0.6)
    assert table["every decision, head + eye"] == pytest.approx(0.6 + (3 * 0.3 + 3 * 0.05) / 6)
    assert table["drivers keeping no decision, head"] == 1
    assert table["drivers keeping no decision, head + eye"] == 0
    # Terciles: d1, d2 lizards; d5, d6 owls.
    assert table["lizard increase, every decision"] == pytest.approx(0.3)
    assert table["owl increase, every decision"] == pytest.approx(0.05)
    assert table["r(owlness, increase), every decision"] < -0.9
    assert table["r(owlness, increase), kept"] < -0.9  # d6 left out
    assert table["repeats per fold, head: max"] == 2
    assert table["forests grown"] == 24


def test_front_ends_are_compared_on_the_drivers_both_evaluated(bench, tmp_path):
    paired = bench("front_ends_paired")
    rng = np.random.default_rng(45)
    rows = [
        {"driver": d, "features": fs, "repeat": r, "accuracy": rng.uniform(0.6, 1.0),
         "accuracy_all": rng.uniform(0.3, 0.9), "kept_decisions": 10}
        for d in ("d001", "d002", "d003", "d004") for fs in ("head", "head_eye") for r in range(3)
    ]  # fmt: skip
    dlib = pd.DataFrame(rows)
    # The mesh: every decision 5 points better on d002-d004; d001 not evaluated, d005 only by it.
    mesh = dlib[dlib.driver != "d001"].assign(accuracy_all=lambda df: df.accuracy_all + 0.05)
    mesh = pd.concat([mesh, dlib[dlib.driver == "d004"].assign(driver="d005")])
    for folder, table in (("data", dlib), ("data-mesh", mesh)):
        (tmp_path / "pop" / folder / "warehouse").mkdir(parents=True)
        table.to_parquet(tmp_path / "pop" / folder / "warehouse" / "loso_results.parquet")
    drivers = paired.per_driver(tmp_path / "pop")
    assert sorted(drivers.index) == [f"pop/d00{i}" for i in range(1, 6)]
    table = paired.paired_table(drivers)
    every = table.loc["every decision, head + eye"]
    assert every["drivers in both"] == 3 and every["mesh better / worse"] == "3 / 0"
    assert every["mesh - dlib"] == pytest.approx(0.05)
    assert every["95% interval"] == "+0.050 .. +0.050"
    kept = table.loc["kept accuracy, head"]
    assert kept["mesh - dlib"] == pytest.approx(0.0) and kept["mesh better / worse"] == "0 / 0"
    own = dlib.groupby(["driver", "features"]).accuracy_all.mean().unstack()["head"].mean()
    assert table.loc["every decision, head", "dlib, own drivers"] == pytest.approx(own)
