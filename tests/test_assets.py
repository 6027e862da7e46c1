"""The Dagster graph on a test instance: partitions, sensor, warehouse, failures."""

import re
import shutil
import signal
import subprocess
import sys

import dagster as dg
import duckdb
import pandas as pd
import pytest

from assets.automation import new_drives
from assets.definitions import defs
from assets.resources import Warehouse, warehouse_resources
from assets.vision import driver_roster_asset, features, vision_tables

# Every test here materializes assets through Dagster.
pytestmark = pytest.mark.slow

PER_DRIVER = [vision_tables, features]


@pytest.fixture
def instance():
    with dg.instance_for_test() as inst:
        yield inst


def _materialize(instance, driver, **kw):
    instance.add_dynamic_partitions("drivers", [driver])
    return dg.materialize(
        PER_DRIVER,
        partition_key=driver,
        instance=instance,
        resources=warehouse_resources(Warehouse()),
        **kw,
    )


def test_definitions_load():
    assert {k.to_user_string() for k in defs.resolve_all_asset_keys()} == {
        "landmarks", "pupils", "pruning_flags", "features", "driver_roster", "loso_folds", "loso_results",
        "owlness", "owl_lizard_groups", "correlation_screen", "gaze_report", "gaze_model", "gaze_decisions",
        "predicted_glances", "glance_scores", "glance_metrics", "glance_summary", "annotation_ranking",
        "coder_agreement",
    }  # fmt: skip
    specs = defs.resolve_all_asset_specs()
    assert all(spec.code_version and spec.kinds for spec in specs), [
        s.key.to_user_string() for s in specs if not (s.code_version and s.kinds)
    ]
    assert not [s.key for s in specs if "<" in (s.description or "")]  # the UI reads < as HTML


def test_code_location_loads_without_celery():
    code = (
        "import sys; sys.modules['dagster_celery'] = None\n"  # as if the [celery] extra were absent
        "from assets.definitions import defs\n"
        "print(sorted(j.name for j in defs.jobs))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "evaluate_driver" in out and "evaluate_driver_celery" not in out
    pytest.importorskip("dagster_celery")
    assert defs.resolve_job_def("evaluate_driver_celery").executor_def.name == "celery"


def test_per_driver_assets_in_hive_layout(data, instance):
    result = _materialize(instance, "d001")
    assert result.success
    for asset in ("landmarks", "pupils", "pruning_flags", "features"):
        assert (data / "warehouse" / asset / "driver=d001" / "data.parquet").is_file()
    checks = result.get_asset_check_evaluations()
    assert checks and all(c.passed for c in checks if c.check_name == "valid_table")
    mats = {m.asset_key.to_user_string(): m for m in result.get_asset_materialization_events()}
    meta = mats["pupils"].materialization.metadata
    assert meta["dagster/row_count"].value == 60
    assert {"face_found_rate", "pupil_found_rate", "frames_per_second", "preview", "picture"} <= set(meta)
    # The picture is a file beside the driver's pupils; the metadata has a thumbnail and its path.
    assert meta["picture_file"].value == str(data / "warehouse" / "pupils" / "driver=d001" / "_preview.png")
    assert (data / "warehouse" / "pupils" / "driver=d001" / "_preview.png").stat().st_size > 10_000
    flags = pd.read_parquet(data / "warehouse" / "pruning_flags" / "driver=d001" / "data.parquet")
    feats = pd.read_parquet(data / "warehouse" / "features" / "driver=d001" / "data.parquet")
    assert len(feats) == flags.usable.sum()
    assert (
        feats.region.dropna()
        .isin(["road", "center_stack", "instrument_cluster", "rearview_mirror", "left", "right"])
        .all()
    )


def test_rematerializing_gives_identical_content(data, instance):
    _materialize(instance, "d002")
    path = data / "warehouse" / "features" / "driver=d002" / "data.parquet"
    first = pd.read_parquet(path)
    _materialize(instance, "d002")
    pd.testing.assert_frame_equal(pd.read_parquet(path), first)


def test_broken_drive_fails_alone_with_a_clear_error(data, instance):
    (data / "drives" / "d002" / "video.mp4").write_bytes(b"\x00" * 4096)
    broken = _materialize(instance, "d002", raise_on_error=False)
    assert not broken.success
    message = broken.failure_data_for_node("vision_tables").error.to_string()
    assert "d002/video.mp4" in message and "cannot open" in message
    assert not (data / "warehouse" / "landmarks" / "driver=d002").exists()  # nothing half-written
    assert _materialize(instance, "d001").success


def test_roster_reads_every_driver(data, instance):
    for d in ("d001", "d002"):
        _materialize(instance, d)
    result = dg.materialize(
        [driver_roster_asset],
        instance=instance,
        resources=warehouse_resources(Warehouse()),
        run_config={"ops": {"driver_roster": {"config": {"min_frames_per_region": 5}}}},
    )
    assert result.success
    roster = pd.read_parquet(data / "warehouse" / "driver_roster.parquet")
    assert list(roster.driver) == ["d001", "d002"]
    assert {"frames_road", "frames_right", "usable_frames", "eligible"} <= set(roster.columns)
    # DuckDB reads the hive layout's driver column.
    got = duckdb.sql(
        f"SELECT DISTINCT driver FROM read_parquet('{data}/warehouse/features/*/*.parquet', "
        "hive_partitioning=true) ORDER BY driver"
    ).fetchall()
    assert got == [("d001",), ("d002",)]


def test_sensor_adds_partitions_skips_invalid_and_reruns_changed(data, instance, monkeypatch):
    drives = data / "drives"
    (drives / "bad id!").mkdir()
    (drives / "unannotated").mkdir()
    shutil.copy(drives / "d001" / "video.mp4", drives / "unannotated" / "video.mp4")
    ctx = dg.build_sensor_context(instance=instance, resources={"warehouse": Warehouse()})
    warnings = []
    monkeypatch.setattr(ctx.log, "warning", warnings.append)
    result = new_drives(ctx)
    # A drive without glances.csv is picked up like any other: it gets gaze from the model.
    assert sorted(r.partition_key for r in result.run_requests) == ["d001", "d002", "unannotated"]
    (add,) = result.dynamic_partitions_requests
    assert sorted(add.partition_keys) == ["d001", "d002", "unannotated"]
    logged = "\n".join(warnings)
    assert "bad id!" in logged and "unannotated" not in logged
    instance.add_dynamic_partitions("drivers", ["d001", "d002", "unannotated"])
    keys_before = {r.partition_key: r.run_key for r in result.run_requests}
    glances = drives / "d002" / "glances.csv"
    glances.write_text(glances.read_text().replace("road", "other", 1))
    shutil.copy(drives / "d001" / "glances.csv", drives / "unannotated" / "glances.csv")  # annotated later
    again = new_drives(
        dg.build_sensor_context(instance=instance, cursor=result.cursor, resources={"warehouse": Warehouse()})
    )
    keys_after = {r.partition_key: r.run_key for r in again.run_requests}
    assert "d001" not in keys_after  # unchanged: not requested again
    assert keys_after["d002"] != keys_before["d002"]  # changed glances: a new run
    assert keys_after["unannotated"] != keys_before["unannotated"]  # gained glances.csv: a new run
    assert not again.dynamic_partitions_requests


KILL_MID_WRITE = """
import os, signal, sys
import pandas as pd, pyarrow.parquet as pq
from gaze_pipeline.warehouse.atomic import write_parquet_atomic
real = pq.write_table
def dying(table, where, **kw):
    real(table.slice(0, 10), where, **kw)       # part of the file is on disk ...
    os.kill(os.getpid(), signal.SIGKILL)         # ... when the run is killed
pq.write_table = dying
write_parquet_atomic(pd.DataFrame({"frame": range(100000)}), sys.argv[1])
"""


def test_run_killed_mid_write_leaves_previous_file(tmp_path):
    from gaze_pipeline.warehouse.atomic import write_parquet_atomic

    path = tmp_path / "driver=d001" / "data.parquet"
    write_parquet_atomic(pd.DataFrame({"frame": [1, 2, 3]}), path)
    proc = subprocess.run([sys.executable, "-c", KILL_MID_WRITE, str(path)])
    assert proc.returncode == -signal.SIGKILL
    assert pd.read_parquet(path).frame.tolist() == [1, 2, 3]
    # The leftover temporary file is hidden from hive readers (dot-prefixed, not *.parquet).
    leftovers = [p.name for p in path.parent.iterdir() if p != path]
    assert all(re.match(r"^\.data\.parquet\..*\.tmp$", n) for n in leftovers)
    assert pd.read_parquet(tmp_path).frame.tolist() == [1, 2, 3]
