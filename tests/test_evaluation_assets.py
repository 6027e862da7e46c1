"""The whole evaluation through Dagster on a tiny rendered population at a tiny preset."""

import re
import shutil
from pathlib import Path

import dagster as dg
import duckdb
import numpy as np
import pandas as pd
import pytest

from assets.automation import EVALUATE
from assets.evaluation import (
    EvaluationSettings,
    gaze_decisions,
    loso_folds,
    loso_results,
    repeats_key,
)
from assets.glances import glance_tables, predicted_glances
from assets.resources import Warehouse, warehouse_resources
from assets.vision import driver_roster_asset, features, vision_tables
from gaze_pipeline import glances as gm
from gaze_pipeline.agreement import shifted_coding
from gaze_pipeline.annotations import REGIONS, read_glances, write_glances
from gaze_pipeline.cli import main
from gaze_pipeline.learning import FEATURE_SETS
from gaze_pipeline.learning.forest_store import load_forest, read_header
from gaze_pipeline.scheme import DEFAULT_SCHEME
from gaze_pipeline.vision.extract import DEFAULT_FRONT_END, vision_settings
from gaze_pipeline.warehouse.drives import why_not_eligible

from .conftest import render_drives

DRIVERS = ["d001", "d002", "d003"]
#: A fourth drive whose glances.csv is moved away: nobody annotated it. Its name sorts first, so
#: hive reads meet its partitions (all-missing true_region) before the others'.
UNANNOTATED = "a000"


@pytest.fixture(scope="module")
def population(tmp_path_factory, face_model):
    return render_drives(tmp_path_factory.mktemp("population"), face_model, 4, 8.0, 9)


def test_evaluation_end_to_end(population, tmp_path, monkeypatch, bench):
    shutil.copytree(population, tmp_path / "drives")
    (tmp_path / "drives" / "d004").rename(tmp_path / "drives" / UNANNOTATED)
    (tmp_path / "drives" / UNANNOTATED / "glances.csv").unlink()
    # d002 was coded twice: a second coder who marks every transition 0.1 s late.
    first = read_glances(tmp_path / "drives" / "d002" / "glances.csv")
    write_glances(tmp_path / "drives" / "d002" / "second_coder.csv", shifted_coding(first, 0.1))
    monkeypatch.setenv("GAZE_DATA_DIR", str(tmp_path))
    resources = warehouse_resources(Warehouse()) | {
        "evaluation": EvaluationSettings(preset="quick", n_estimators=8, repeats=2, confidence_threshold=2.0),
    }
    warehouse = tmp_path / "warehouse"
    with dg.instance_for_test() as instance:
        instance.add_dynamic_partitions("drivers", DRIVERS + [UNANNOTATED])
        for d in DRIVERS + [UNANNOTATED]:
            vision = dg.materialize(
                [vision_tables, features], partition_key=d, instance=instance, resources=resources
            )
            assert vision.success
        (coverage,) = [c for c in vision.get_asset_check_evaluations() if c.check_name == "glance_coverage"]
        assert coverage.passed and "skipped, the drive is unannotated" in coverage.description
        assert dg.materialize(
            [driver_roster_asset],
            instance=instance,
            resources=resources,
            run_config={"ops": {"driver_roster": {"config": {"min_frames_per_region": 0}}}},
        ).success
        roster = pd.read_parquet(warehouse / "driver_roster.parquet")
        eligible = list(roster.driver[roster.eligible].astype(str))
        assert eligible == DRIVERS
        assert list(roster.annotated) == [False, True, True, True]
        assert "unannotated (no glances.csv)" in why_not_eligible(roster, UNANNOTATED)
        for d in DRIVERS + [UNANNOTATED]:
            assert dg.materialize(
                [loso_folds, gaze_decisions, predicted_glances, glance_tables],
                partition_key=d,
                instance=instance,
                resources=resources,
            ).success
        assert not list((warehouse / "loso_folds").rglob("_repeats.parquet"))  # dropped as each fold ends

        # d001's fold stopped after its first repeat: a run goes on from it, only under the same key.
        store = Warehouse(base_dir=str(warehouse))
        grown = pd.read_parquet(warehouse / "loso_folds" / "driver=d001" / "data.parquet")
        preset = resources["evaluation"].resolve()
        key = repeats_key(store.read_partitions("features", DRIVERS), DRIVERS, preset)
        for saved_under, resumed in ((key, 2), (key | {"code_version": "0"}, 0)):
            store.save_repeats("d001", grown[grown.repeat == 0].assign(driver="d001"), saved_under)
            again = dg.materialize([loso_folds], partition_key="d001", instance=instance, resources=resources)
            (event,) = again.asset_materializations_for_node("loso_folds")
            assert event.metadata["forests_resumed"].value == resumed
            pd.testing.assert_frame_equal(pd.read_parquet(store.path("loso_folds", "d001")), grown)
            assert not store.repeats_path("d001").exists()
        assert dg.materialize(list(EVALUATE), instance=instance, resources=resources).success

    results = pd.read_parquet(warehouse / "loso_results.parquet")
    assert sorted(results.driver.unique()) == sorted(eligible)
    assert len(pd.read_parquet(warehouse / "loso_folds" / f"driver={UNANNOTATED}")) == 0  # never scored
    assert {
        "driver",
        "repeat",
        "features",
        "accuracy",
        "accuracy_road",
        "kept_share",
        "decision_rate_all_hz",
        "accuracy_all",
        "kept_share_above_10",
        "confusion_road__left",
    } <= set(results.columns)
    assert len(results) == len(eligible) * 2 * 2  # repeats x feature sets
    assert set(results.features) == {"head", "head_eye"}
    owl = pd.read_parquet(warehouse / "owlness.parquet")
    assert list(owl.driver) == [UNANNOTATED] + DRIVERS and owl.owlness.between(0, 1).all()
    groups = pd.read_parquet(warehouse / "owl_lizard_groups.parquet")
    assert set(groups.group) <= {"owl", "mixed", "lizard"}
    report = (warehouse / "gaze_report" / "report.md").read_text()
    assert "89.2%" in report and "owlness" in report.lower() and "every decision" in report
    assert "## Glances (beyond the paper)" in report and "![glance timelines](glance_timeline.png)" in report
    assert f"Steps 1-3 ran on the {DEFAULT_FRONT_END} front end" in report
    summary = pd.read_parquet(warehouse / "glance_summary.parquet")
    assert list(summary.method) == list(gm.METHODS) and (summary.drivers == 3).all()
    # The model beside the coders on the drive coded twice; its kappa against coder 1 is the glance
    # scores' (two ways to the same frames), and the coders' is below 1 (one of them is late).
    agreement = pd.read_parquet(warehouse / "coder_agreement.parquet")
    assert set(agreement.driver) == {"d002"} and len(agreement) == 4
    scores = pd.read_parquet(warehouse / "glance_scores" / "driver=d002" / "data.parquet")
    scored = scores[(scores.method == gm.DEFAULT_METHOD) & (scores.region == "all")].kappa.iloc[0]
    kappa = agreement.set_index(["a", "b", "compared"]).kappa
    assert kappa["model", "coder 1", "regions"] == pytest.approx(scored, abs=1e-9)
    assert 0.5 < kappa["coder 1", "coder 2", "codes"] < 1
    assert "### The model beside the coders (drives coded twice)" in report
    assert re.search(r"\|\s*d002\s*\|\s*0\.\d{3}\s*\|", report)
    glances = pd.read_parquet(warehouse / "predicted_glances")  # hive read: the picture beside is skipped
    frames = {
        d: len(pd.read_parquet(warehouse / "pruning_flags" / f"driver={d}")) for d in DRIVERS + [UNANNOTATED]
    }
    assert (glances.end_frame <= glances.driver.astype(str).map(frames)).all()
    for png in (
        "confusion.png",
        "region_increase.png",
        "per_driver_accuracy.png",
        "owlness_increase.png",
        "confidence_tradeoff.png",
        "groups.png",
        "glance_timeline.png",
    ):
        assert (warehouse / "gaze_report" / png).stat().st_size > 1000
    model = warehouse / "gaze_model" / "model.forest"
    header = read_header(model)
    assert header["features"] == FEATURE_SETS["head_eye"]
    assert header["metadata"]["vision"] == vision_settings(DEFAULT_FRONT_END)
    assert header["metadata"]["drivers"] == DRIVERS
    assert set(load_forest(model).classes_) <= set(REGIONS)

    # The unannotated drive: decisions from gaze_model's forest, glances, metrics, its report section.
    unannotated = pd.read_parquet(warehouse / "gaze_decisions" / f"driver={UNANNOTATED}" / "data.parquet")
    assert len(unannotated) > 0 and unannotated.true_region.isna().all()
    every = pd.read_parquet(warehouse / "gaze_decisions")  # one table over all drivers, this one first
    assert every.driver.astype(str).iloc[0] == UNANNOTATED and every.true_region.notna().any()
    query = f"SELECT count(*) FROM read_parquet('{warehouse}/gaze_decisions/*/*.parquet')"
    assert duckdb.sql(query).fetchall() == [(len(every),)]
    mine = glances[glances.driver.astype(str) == UNANNOTATED]
    assert "annotated" not in set(mine.source) and (mine.source == gm.DEFAULT_METHOD).any()
    metrics = pd.read_parquet(warehouse / "glance_metrics" / f"driver={UNANNOTATED}" / "data.parquet")
    share = metrics[(metrics.method == gm.DEFAULT_METHOD) & (metrics.metric == "eyes_off_road_share")]
    assert share.annotated.isna().all() and share.predicted.between(0, 1).all()
    assert "## Drives outside the evaluation: gaze from the model" in report
    assert (
        re.search(rf"\|\s*{UNANNOTATED}\s*\|\s*unannotated\s*\|", report) and "outside_timeline.png" in report
    )
    assert (warehouse / "gaze_report" / "outside_timeline.png").stat().st_size > 1000
    # What to annotate next: the one unannotated drive, with the forest's doubt on it (issue 46).
    ranking = pd.read_parquet(warehouse / "annotation_ranking.parquet")
    assert list(ranking.driver) == [UNANNOTATED] and 0 < ranking.mean_entropy.iloc[0] < 1
    assert ranking.decisions.iloc[0] == len(unannotated)
    # classify on its video with the saved model gives the warehouse's decisions, probability for
    # probability: the same vision pass, and the same forest (gaze_model's draws).
    out = tmp_path / "classified"
    video = tmp_path / "drives" / UNANNOTATED / "video.mp4"
    assert main(["classify", str(video), "--out", str(out), "--quiet"]) == 0
    classified = pd.read_parquet(out / "decisions.parquet")
    pd.testing.assert_frame_equal(classified, unannotated.drop(columns="true_region"))
    written = pd.read_parquet(out / "glances.parquet")
    assert list(written.columns) == ["region", "start_s", "end_s", "duration_s"]
    posterior = mine[mine.source == gm.DEFAULT_METHOD]
    assert written.region.tolist() == posterior.region.tolist()
    assert (out / "timeline.png").stat().st_size > 1000
    # The README's DuckDB query over the unannotated drives' glances gives the glance_metrics figures.
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme[readme.index("## Drives nobody annotated") :]
    (block,) = re.findall(r"```python\n(.*?)```", section.split("\n## ")[0], flags=re.S)
    namespace = {}
    exec(block.replace('warehouse = "data/warehouse"', f'warehouse = "{warehouse}"'), namespace)
    queried = namespace["unannotated"]
    assert list(queried.driver) == [UNANNOTATED]
    assert queried.eyes_off_road_share.iloc[0] == pytest.approx(share.predicted.iloc[0])
    decisions = pd.read_parquet(warehouse / "gaze_decisions" / "driver=d001" / "data.parquet")
    assert {"frame", "region", "confidence", "kept"} <= set(decisions.columns)
    # Reproducible: the same preset gives the same fold results.
    fold = pd.read_parquet(warehouse / "loso_folds" / f"driver={eligible[0]}" / "data.parquet")
    with dg.instance_for_test() as instance:
        instance.add_dynamic_partitions("drivers", DRIVERS)
        dg.materialize([loso_folds], partition_key=eligible[0], instance=instance, resources=resources)
    again = pd.read_parquet(warehouse / "loso_folds" / f"driver={eligible[0]}" / "data.parquet")
    pd.testing.assert_frame_equal(again, fold)

    # benchmarks/identities.py on a record holding every fold: it grows none, combines them through
    # Dagster and records the owlness beside them; the record alone then gives the warehouse's table.
    ids = bench("identities")
    settings = resources["evaluation"].model_dump(
        include={"preset", "n_estimators", "repeats", "confidence_threshold", "normalisation"}
    )
    record = tmp_path / "record"
    record.mkdir()
    folds = store.read_partitions("loso_folds", DRIVERS)
    ids.save_record(record, {"settings": settings, "population": ids.fingerprint(warehouse, DRIVERS),
                             "seconds": dict.fromkeys(DRIVERS, 1.0)}, folds, pd.DataFrame())  # fmt: skip
    meta, _ = ids.evaluate(warehouse, DRIVERS, settings, 1, record, hours=None)
    assert meta["seconds"] == dict.fromkeys(DRIVERS, 1.0)  # nothing grown again
    recorded = pd.read_parquet(ids.owlness_path(record))
    pd.testing.assert_frame_equal(recorded, owl)  # as the EVALUATE job wrote it, above
    assert ids.paper_table(folds, recorded) == pytest.approx(ids.warehouse_table(warehouse), nan_ok=True)

    # A label -> region mapping of the operator's (FeaturesConfig): the glance model reads the
    # annotation with the one the features were built with, as gaze_model's prior does.
    flags = pd.read_parquet(warehouse / "pruning_flags" / "driver=d001" / "data.parquet")
    # A label of d001's that shares its region with another, now excluded.
    dropped = next(
        c for c in ("left_blindspot", "right_blindspot", "passenger", "right") if (flags.label == c).any()
    )
    mapping = {k: v for k, v in DEFAULT_SCHEME.region_of_label.items() if k != dropped}
    overridden = {"ops": {"features": {"config": {"region_of_label": mapping}}}}
    with dg.instance_for_test() as instance:
        instance.add_dynamic_partitions("drivers", DRIVERS)
        for d in DRIVERS:
            assert dg.materialize(
                [vision_tables, features],
                selection=[features],
                partition_key=d,
                instance=instance,
                resources=resources,
                run_config=overridden,
            ).success
        assert dg.materialize(
            [predicted_glances], partition_key="d001", instance=instance, resources=resources
        ).success
    excluded = flags.frame[flags.label == dropped].to_numpy()
    annotated = pd.read_parquet(warehouse / "predicted_glances" / "driver=d001" / "data.parquet")
    annotated = annotated[annotated.source == "annotated"]
    covered = np.zeros(len(flags), bool)
    for s, e in zip(annotated.start_frame, annotated.end_frame):
        covered[int(s) : int(e)] = True
    assert not covered[excluded].any() and covered.any()

    # A fold written before accuracy_all existed: loso_results names it and says what to do.
    fold.drop(columns=["accuracy_all"]).to_parquet(
        warehouse / "loso_folds" / f"driver={eligible[0]}" / "data.parquet"
    )
    with dg.instance_for_test() as instance:
        result = dg.materialize([loso_results], instance=instance, resources=resources, raise_on_error=False)
    assert not result.success
    error = result.all_node_events[-1].event_specific_data.error.cause.message
    assert eligible[0] in error and "accuracy_all" in error and "rematerialize" in error
