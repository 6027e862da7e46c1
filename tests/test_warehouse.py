"""The warehouse resource through the code location's own jobs: a ``base_dir`` in the run config
moves every read and write; metadata stays small; bad settings are refused before any work."""

import shutil

import dagster as dg
import pandas as pd
import pydantic
import pytest

from assets.automation import new_drives
from assets.definitions import defs
from assets.metadata import THUMBNAIL_BYTES
from assets.resources import Warehouse
from assets.vision import FeaturesConfig

from .conftest import render_drives

DRIVERS = ["d001", "d002", "d003"]
QUIET = {"loggers": {"console": {"config": {"log_level": "WARNING"}}}}
TINY = {"n_estimators": 8, "repeats": 2, "confidence_threshold": 2.0}
#: The most a materialization may add to the event log (its metadata, serialised as stored).
METADATA_BYTES = 100_000


@pytest.fixture(scope="module")
def population(tmp_path_factory, face_model):
    return render_drives(tmp_path_factory.mktemp("population"), face_model, 3, 8.0, 9)


def _sizes(result) -> dict[str, int]:
    """Per materialized asset, the largest serialised metadata of one materialization; every
    inlined picture is checked against the thumbnail bound on the way."""
    sizes = {}
    for event in result.get_asset_materialization_events():
        name = event.asset_key.to_user_string()
        values = event.materialization.metadata
        for key, value in values.items():
            if "data:image" in str(value.value):
                assert len(value.value) <= THUMBNAIL_BYTES, (name, key, len(value.value))
            # Preview tables and the report text: undefined numbers show as a dash.
            if isinstance(value, dg.MarkdownMetadataValue):
                assert "| nan" not in value.value and "nan |" not in value.value, (name, key)
        sizes[name] = max(sizes.get(name, 0), sum(len(dg.serialize_value(v)) for v in values.values()))
    return sizes


def test_whole_graph_in_a_configured_base_dir(population, tmp_path, monkeypatch):
    data, elsewhere = tmp_path / "data", tmp_path / "elsewhere"
    shutil.copytree(population, data / "drives")
    monkeypatch.setenv("GAZE_DATA_DIR", str(data))
    resources = {"warehouse": {"config": {"base_dir": str(elsewhere)}}, "evaluation": {"config": TINY}}
    roster = {"ops": {"driver_roster": {"config": {"min_frames_per_region": 0}}}}
    sizes = {}
    with dg.instance_for_test() as instance:
        instance.add_dynamic_partitions("drivers", DRIVERS)

        def run(job, key=None, extra=None):
            result = defs.resolve_job_def(job).execute_in_process(
                run_config=QUIET | {"resources": resources} | (extra or {}),
                partition_key=key,
                instance=instance,
            )
            assert result.success, job
            sizes.update({k: max(v, sizes.get(k, 0)) for k, v in _sizes(result).items()})

        for d in DRIVERS:
            run("process_driver", d)
        run("update_roster", extra=roster)
        for d in DRIVERS:
            run("evaluate_driver", d)
        run("evaluate")
        # The sensor reads the same warehouse: every drive is there already, none is requested.
        tick = new_drives(
            dg.build_sensor_context(
                instance=instance, resources={"warehouse": Warehouse(base_dir=str(elsewhere))}
            )
        )
        assert tick.run_requests == []

    print(
        "\nmetadata per materialization:",
        ", ".join(f"{k} {v / 1000:.1f} KB" for k, v in sorted(sizes.items())),
    )
    assert set(sizes) == {k.to_user_string() for k in defs.resolve_all_asset_keys()}
    assert max(sizes.values()) < METADATA_BYTES
    assert not (data / "warehouse").exists()  # nothing read or written under GAZE_DATA_DIR
    per_driver = ("landmarks", "pupils", "pruning_flags", "features", "loso_folds", "gaze_decisions")
    per_driver += ("predicted_glances", "glance_scores", "glance_metrics")
    for table in per_driver:
        assert sorted(p.parent.name for p in elsewhere.glob(f"{table}/driver=*/data.parquet")) == [
            f"driver={d}" for d in DRIVERS
        ]
        # What an analyst types: pictures beside the data must not break a hive read of the folder.
        assert sorted(pd.read_parquet(elsewhere / table).driver.astype(str).unique()) == DRIVERS, table
    combined = ("driver_roster", "loso_results", "owlness", "owl_lizard_groups", "correlation_screen")
    for table in (*combined, "glance_summary"):
        assert len(pd.read_parquet(elsewhere / f"{table}.parquet"))
    assert (elsewhere / "gaze_report" / "report.md").is_file() and (
        elsewhere / "gaze_model" / "model.forest"
    ).is_file()
    assert all((elsewhere / "pupils" / f"driver={d}" / "_preview.png").is_file() for d in DRIVERS)
    assert all((elsewhere / "predicted_glances" / f"driver={d}" / "_timeline.png").is_file() for d in DRIVERS)
    # Each drive's posterior glances for a coder to correct, linked to its video (issue 46).
    from gaze_pipeline.annotation_files import ImportSettings, read_annotations

    posterior = pd.read_parquet(elsewhere / "predicted_glances").query("source == 'posterior'")
    for d in DRIVERS:
        beside = elsewhere / "predicted_glances" / f"driver={d}"
        mine = posterior[posterior.driver.astype(str) == d].sort_values("start_s")
        for name, key in (("_glances.eaf", "tier"), ("_glances.boris", "subject")):
            back = read_annotations(beside / name, ImportSettings(**{key: "posterior"}), video="video.mp4")
            assert back.label == tuple(mine.region) and len(back.label)
            assert abs(back.start_s - mine.start_s.to_numpy()).max() <= 0.0005 + 1e-9


# Refused by Dagster's config check when the run is launched: nothing runs.
AT_LAUNCH = {
    "pupil_method": ("process_driver", {"ops": {"vision_tables": {"config": {"pupil_method": "magic"}}}}),
    "preset": ("evaluate", {"resources": {"evaluation": {"config": {"preset": "fast"}}}}),
    "eyelids": ("evaluate", {"resources": {"evaluation": {"config": {"eyelids": "lids"}}}}),
    "engine": ("evaluate", {"resources": {"evaluation": {"config": {"engine": "xgboost"}}}}),
}


@pytest.mark.parametrize("field", AT_LAUNCH)
def test_unknown_names_are_refused_at_launch(field):
    job, config = AT_LAUNCH[field]
    with dg.instance_for_test() as instance:
        with pytest.raises(dg.DagsterInvalidConfigError, match=rf"{field}.* not in enum type"):
            defs.resolve_job_def(job).execute_in_process(run_config=QUIET | config, instance=instance)
        assert instance.get_runs() == []


# Out of bounds: refused when Dagster builds the resource (before any step starts) or the step's
# config (before the step's work); the message names the field.
BOUNDS = {
    "n_estimators 0": ("evaluate", "resources", "evaluation", {"n_estimators": 0}, "n_estimators"),
    "repeats 0": ("evaluate", "resources", "evaluation", {"repeats": 0}, "repeats"),
    "threshold below 1": ("evaluate", "resources", "evaluation", {"confidence_threshold": 0.5}, "confidence"),
    "stopping rule without its repeats": (
        "evaluate", "resources", "evaluation", {"preset": "paper_stop", "repeats": 3}, "min_repeats"),
    "min_frames_per_region -1": (
        "update_roster", "ops", "driver_roster", {"min_frames_per_region": -1}, "min_frames_per_region"),
}  # fmt: skip


@pytest.mark.parametrize("kind", BOUNDS)
def test_out_of_bounds_settings_are_refused_before_any_work(kind, data):
    job, section, name, settings, named = BOUNDS[kind]
    with dg.instance_for_test() as instance:
        result = defs.resolve_job_def(job).execute_in_process(
            run_config=QUIET | {section: {name: {"config": settings}}},
            instance=instance,
            raise_on_error=False,
        )
    assert not result.success
    failures = [e for e in result.all_events if e.is_failure]
    messages = "\n".join(
        e.event_specific_data.error.to_string()
        for e in failures
        if getattr(e.event_specific_data, "error", None)
    )
    says_why = ("greater than", "outside", "needs", "above")
    assert named in messages and any(why in messages for why in says_why), messages
    if section == "resources":  # the resource is refused before a step starts
        assert not [e for e in result.all_events if e.event_type_value == "STEP_START"]
    assert not (data / "warehouse").exists()


@pytest.mark.parametrize(
    "mapping, named",
    [
        ({"road": "sky"}, "regions outside"),
        ({"radio": "road"}, "labels outside"),
        ({"left": "Left"}, "'Left'"),
    ],
)
def test_label_mapping_names_what_is_unknown(mapping, named):
    with pytest.raises(pydantic.ValidationError, match=named):
        FeaturesConfig(region_of_label=mapping)
    assert FeaturesConfig(region_of_label={"left_blindspot": "left"}).region_of_label == {
        "left_blindspot": "left"
    }


def test_the_io_manager_refuses_a_vision_table_handed_to_it_alone(tmp_path):
    # The vision step writes its three tables as one set through the Warehouse resource, so the IO
    # manager never holds one waiting for the others; handed one alone, it refuses and writes nothing.
    from assets import resources

    manager = resources.WarehouseIOManager(warehouse=Warehouse(base_dir=str(tmp_path)))
    table = pd.DataFrame({"frame": [0, 1]})
    context = dg.build_output_context(asset_key="landmarks", partition_key="d001", step_key="process_driver")
    with pytest.raises(ValueError, match="written as one set by their step"):
        manager.handle_output(context, table)
    assert not hasattr(resources, "_PENDING")
    assert not any(tmp_path.rglob("*.parquet"))


def test_roster_takes_annotated_from_the_drive_and_says_why_a_driver_is_out():
    from gaze_pipeline.errors import TableSetError
    from gaze_pipeline.warehouse import driver_roster, roster_annotated, why_not_eligible

    features = pd.DataFrame(
        {
            "driver": ["a"] * 6 + ["b"] * 6 + ["c"] * 3,
            "region": ["road", "left", "right", "center_stack", "instrument_cluster", "rearview_mirror"] * 2
            + [None] * 3,
            "label": ["road", "left", "right", "center_stack", "instrument_cluster", "rearview_mirror"]
            + [None] * 9,
        }
    )
    # b's frames carry regions but no label column value here: the stamp decides; c has a
    # glances.csv whose intervals miss every usable frame, so it is annotated with 0 frames.
    roster = driver_roster(features, 1, {"a": True, "b": None, "c": True})
    assert list(roster.annotated) == [True, False, True] and list(roster.eligible) == [True, False, False]
    assert list(roster.usable_frames) == [6, 6, 3]
    assert "unannotated (no glances.csv)" in why_not_eligible(roster, "b")
    assert why_not_eligible(roster, "c") == "0 usable frames in its sparsest region"
    assert "materialize driver_roster" in why_not_eligible(roster, "zz")
    assert roster_annotated(roster).to_dict() == {"a": True, "b": False, "c": True}
    with pytest.raises(TableSetError, match="materialize driver_roster again"):
        roster_annotated(roster.drop(columns="annotated"))
