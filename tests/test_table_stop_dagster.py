"""``table_stop`` through Dagster on a small rendered population: each fold reads the folds grown
before it under the same key, and the table's assets materialize from them (issue 48)."""

import json
import shutil

import dagster as dg
import pandas as pd

from assets.evaluation import (
    EvaluationSettings,
    loso_folds,
    loso_results,
    owl_lizard_groups,
    owlness_asset,
    repeats_key,
)
from assets.resources import Warehouse, warehouse_resources
from assets.vision import driver_roster_asset, features, vision_tables

from .conftest import render_drives

DRIVERS = ["d001", "d002", "d003"]
#: table_stop with tiny forests; two drivers define a spread, so the third fold uses it.
SETTINGS = dict(preset="table_stop", n_estimators=8, repeats=6, min_repeats=2, min_folds=2,
                confidence_threshold=2.0)  # fmt: skip


def test_table_stop_through_dagster(tmp_path, face_model, monkeypatch):
    render_drives(tmp_path / "drives", face_model, len(DRIVERS), 6.0, 11)
    monkeypatch.setenv("GAZE_DATA_DIR", str(tmp_path))
    warehouse = tmp_path / "warehouse"
    store = Warehouse(base_dir=str(warehouse))

    def resources(**over):
        return warehouse_resources(Warehouse()) | {"evaluation": EvaluationSettings(**(SETTINGS | over))}

    with dg.instance_for_test() as instance:
        instance.add_dynamic_partitions("drivers", DRIVERS)
        for d in DRIVERS:
            assert dg.materialize(
                [vision_tables, features], partition_key=d, instance=instance, resources=resources()
            ).success
        assert dg.materialize(
            [driver_roster_asset], instance=instance, resources=resources(),
            run_config={"ops": {"driver_roster": {"config": {"min_frames_per_region": 0}}}},
        ).success  # fmt: skip
        # d003's fold grown first with another preset: not a fold of this table, so not seen.
        assert dg.materialize(
            [loso_folds], partition_key="d003", instance=instance, resources=resources(stop_spread=0.5)
        ).success
        seen = {}
        for d in DRIVERS:
            result = dg.materialize([loso_folds], partition_key=d, instance=instance, resources=resources())
            assert result.success
            (event,) = result.asset_materializations_for_node("loso_folds")
            seen[d] = event.metadata["other_folds_seen"].value
        assert seen == {"d001": 0, "d002": 1, "d003": 2}
        # Each fold says what it was grown with (the stamp reads back as JSON).
        preset = resources()["evaluation"].resolve()
        key = json.loads(json.dumps(repeats_key(store.read_partitions("features", DRIVERS), DRIVERS, preset)))
        assert all(store.stamp("loso_folds", d) == key for d in DRIVERS)
        assert dg.materialize(
            [loso_results, owlness_asset, owl_lizard_groups], instance=instance, resources=resources()
        ).success
    results = pd.read_parquet(warehouse / "loso_results.parquet")
    repeats = results.groupby(["driver", "features"]).repeat.nunique()
    assert sorted(results.driver.unique()) == DRIVERS and repeats.between(2, 6).all()
    assert set(pd.read_parquet(warehouse / "owl_lizard_groups.parquet").driver) == set(DRIVERS)

    # Two passes: every fold's first min_repeats repeats, then each fold on from its own with the
    # other drivers' first repeats as the spread; the forests are the one-pass run's, repeat for repeat.
    one_pass = store.read_partitions("loso_folds", DRIVERS)
    shutil.rmtree(warehouse / "loso_folds")
    with dg.instance_for_test() as instance:
        instance.add_dynamic_partitions("drivers", DRIVERS)

        def fold(d, **over):
            result = dg.materialize(
                [loso_folds], partition_key=d, instance=instance, resources=resources(**over)
            )
            assert result.success
            (event,) = result.asset_materializations_for_node("loso_folds")
            return {k: event.metadata[k].value for k in ("other_folds_seen", "forests_resumed")}

        assert [fold(d, repeats=2)["other_folds_seen"] for d in DRIVERS] == [0, 1, 2]
        first_pass = store.read_partitions("loso_folds", DRIVERS)
        assert first_pass.groupby(["driver", "features"]).repeat.nunique().eq(2).all()
        # The second pass: each fold goes on from its 4 forests, seeing both others from the start.
        assert [fold(d) for d in DRIVERS] == [{"other_folds_seen": 2, "forests_resumed": 4}] * 3
    two_pass = store.read_partitions("loso_folds", DRIVERS)
    key = ["driver", "features", "repeat"]
    both = one_pass.merge(two_pass, on=key, suffixes=("_one", "_two"))
    assert len(both) >= len(first_pass) and (both.accuracy_one == both.accuracy_two).all()
    assert (both.kept_share_one == both.kept_share_two).all()
    mine = first_pass.merge(two_pass, on=key, suffixes=("_first", "_two"))
    assert len(mine) == len(first_pass) and (mine.accuracy_first == mine.accuracy_two).all()
    assert not list((warehouse / "loso_folds").rglob("_repeats.parquet"))
    # A first pass again over a finished fold: the partition holds 2 repeats a set, and the others
    # stay saved, so the second pass grows nothing again.
    longer = two_pass[two_pass.driver == "d001"]
    with dg.instance_for_test() as instance:
        instance.add_dynamic_partitions("drivers", DRIVERS)
        assert fold("d001", repeats=2)["forests_resumed"] == 4
        assert len(store.read_partitions("loso_folds", ["d001"])) == 4
        assert len(pd.read_parquet(store.repeats_path("d001"))) == len(longer)
        assert fold("d001")["forests_resumed"] == len(longer)
    again = store.read_partitions("loso_folds", ["d001"])
    pd.testing.assert_frame_equal(
        again.reset_index(drop=True), longer.reset_index(drop=True), check_dtype=False
    )
    assert not store.repeats_path("d001").exists()
    shutil.rmtree(warehouse)
