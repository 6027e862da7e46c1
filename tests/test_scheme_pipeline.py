"""A 7-zone coding scheme through the whole asset graph: drives rendered in it, the vision pass, the
features, the folds, the glances and the report, with GAZE_SCHEME set for the code location as an
operator sets it (the code location reads it once as it loads, so the graph runs in a process of
its own)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from gaze_pipeline.learning.forest_store import read_header
from gaze_pipeline.scheme import DEFAULT_SCHEME, SCHEME_VARIABLE, read_scheme
from gaze_pipeline.warehouse.stamps import read_stamp

ROOT = Path(__file__).resolve().parents[1]
VTTI7 = ROOT / "gaze_pipeline" / "schemes" / "vtti7.toml"
DRIVERS = ["d001", "d002", "d003"]

#: Materializes every asset of the graph for the drivers on the instance in $DAGSTER_HOME, at a tiny
#: preset and with no minimum of frames per region (12-s drives), then prints the code versions it saw.
GRAPH = """
import json, sys
import dagster as dg
from assets.automation import EVALUATE, EVALUATE_DRIVER
from assets.evaluation import EvaluationSettings
from assets.resources import SCHEME, Warehouse, warehouse_resources
from assets.vision import driver_roster_asset, features, vision_tables

drivers = sys.argv[1:]
resources = warehouse_resources(Warehouse()) | {
    "evaluation": EvaluationSettings(preset="quick", n_estimators=8, repeats=2, confidence_threshold=2.0),
}
roster_config = {"ops": {"driver_roster": {"config": {"min_frames_per_region": 0}}}}
with dg.DagsterInstance.get() as instance:
    run = dict(instance=instance, resources=resources)
    instance.add_dynamic_partitions("drivers", drivers)
    for d in drivers:
        assert dg.materialize([vision_tables, features], partition_key=d, **run).success
    assert dg.materialize([driver_roster_asset], run_config=roster_config, **run).success
    for d in drivers:
        assert dg.materialize(list(EVALUATE_DRIVER), partition_key=d, **run).success
    assert dg.materialize(list(EVALUATE), **run).success
versions = {k.to_user_string(): v for k, v in features.code_versions_by_key.items()}
versions |= {k.to_user_string(): v for k, v in vision_tables.code_versions_by_key.items()}
print(json.dumps({"scheme": SCHEME.name, "code_versions": versions}))
"""

#: Dagster's own stale status of what the graph wrote, as the code location of this process sees it.
STALE = """
import json
import dagster as dg
from dagster._utils.test.data_versions import get_stale_status_resolver
from assets.definitions import defs

resolver = get_stale_status_resolver(dg.DagsterInstance.get(), list(defs.resolve_asset_graph().assets_defs))
keys = {"features": "d001", "loso_folds": "d001", "loso_results": None, "gaze_report": None}
print(json.dumps({k: resolver.get_status(dg.AssetKey(k), p).value for k, p in keys.items()}))
"""


@pytest.fixture(scope="module")
def seven_zone_drives(tmp_path_factory, face_model):
    from gaze_pipeline.synth import plan_population, render_drive

    root = tmp_path_factory.mktemp("vtti7") / "drives"
    for spec in plan_population(len(DRIVERS), 5, [face_model.name]):
        render_drive(spec, face_model, 12.0, root, scheme=read_scheme(VTTI7))
    return root


def test_a_seven_zone_population_runs_through_the_graph(seven_zone_drives, tmp_path):
    scheme = read_scheme(VTTI7)
    truth = pd.concat([pd.read_parquet(seven_zone_drives / d / "truth.parquet") for d in DRIVERS])
    # Rendered in the scheme: its labels and its zones, every zone somewhere in the population.
    assert set(truth.label) <= set(scheme.labels) and set(truth.region.dropna()) == set(scheme.regions)
    assert json.loads((seven_zone_drives / "d001" / "drive.json").read_text())["scheme"]["name"] == "vtti-7"

    (tmp_path / "drives").symlink_to(seven_zone_drives)
    (tmp_path / "home").mkdir()
    env = os.environ | {"GAZE_DATA_DIR": str(tmp_path), SCHEME_VARIABLE: str(VTTI7), "PYTHONPATH": str(ROOT)}
    env["DAGSTER_HOME"] = str(tmp_path / "home")

    def python(code: str, *args: str, **more: str) -> dict:
        run = subprocess.run(
            [sys.executable, "-c", code, *args], env=env | more, cwd=ROOT, capture_output=True, text=True,
            timeout=900,
        )  # fmt: skip
        assert run.returncode == 0, run.stderr[-3000:]
        return json.loads(run.stdout.strip().splitlines()[-1])

    seen = python(GRAPH, *DRIVERS)
    assert seen["scheme"] == "vtti-7"
    # The scheme's digest is in every code version, so the paper's tables show stale under it.
    assert seen["code_versions"]["features"] == f"1+scheme-{scheme.digest()}"
    assert all(v.endswith(f"+scheme-{scheme.digest()}") for v in seen["code_versions"].values())
    # Dagster itself: fresh under the scheme that wrote them, stale under the paper's.
    assert set(python(STALE).values()) == {"FRESH"}
    assert set(python(STALE, **{SCHEME_VARIABLE: ""}).values()) == {"STALE"}

    warehouse = tmp_path / "warehouse"
    features = pd.read_parquet(warehouse / "features")
    assert set(features.region.dropna()) <= set(scheme.regions)
    assert set(features.label.dropna()) <= set(scheme.labels)
    results = pd.read_parquet(warehouse / "loso_results.parquet")
    assert {f"accuracy_{r}" for r in scheme.regions} <= set(results.columns)
    assert {f"confusion_{t}__{p}" for t in scheme.regions for p in scheme.regions} <= set(results.columns)
    assert "accuracy_road" not in results.columns and "confusion_passenger__forward" in results.columns
    decisions = pd.read_parquet(warehouse / "gaze_decisions")
    assert [c for c in decisions.columns if c.startswith("proba_")] == [f"proba_{r}" for r in scheme.regions]
    summary = pd.read_parquet(warehouse / "glance_summary.parquet")
    assert {f"recall_{r}" for r in scheme.regions} <= set(summary.columns)
    stamp = read_stamp(warehouse / "features" / "driver=d001" / "data.parquet")
    assert stamp["scheme"] == scheme.as_dict()  # the tables record the scheme they were read in
    roster = pd.read_parquet(warehouse / "driver_roster.parquet")
    assert [c for c in roster.columns if c.startswith("frames_")] == [f"frames_{r}" for r in scheme.regions]

    # The model header and the report name the scheme; the report's glance table shows every zone.
    header = read_header(warehouse / "gaze_model" / "model.forest")["metadata"]["scheme"]
    assert header["fingerprint"] == scheme.fingerprint() != DEFAULT_SCHEME.fingerprint()
    assert header["regions"] == list(scheme.regions)
    report = (warehouse / "gaze_report" / "report.md").read_text()
    assert (
        f"Coding scheme 'vtti-7' (fingerprint {scheme.fingerprint()}): regions {', '.join(scheme.regions)}"
        in report
    )
    assert "recall_passenger" in report and "recall_left_window_mirror" in report
    assert (warehouse / "gaze_report" / "confusion.png").stat().st_size > 0
