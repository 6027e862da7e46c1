"""The new_drives sensor's cursor: sizes and mtimes per drive, hashing only what changed; runs made
outside the sensor (gaze-pipeline demo) count as its own."""

import dagster as dg
import pytest

from assets.automation import new_drives
from assets.definitions import defs
from assets.resources import Warehouse
from gaze_pipeline.warehouse.drives import Drive

# Every test here materializes assets through Dagster.
pytestmark = pytest.mark.slow


@pytest.fixture
def instance():
    with dg.instance_for_test() as inst:
        yield inst


@pytest.fixture
def hashes(monkeypatch):
    """The folders whose content is hashed, in order."""
    seen = []
    real = Drive.content_hash

    def counting(self):
        seen.append(self.driver_id)
        return real(self)

    monkeypatch.setattr(Drive, "content_hash", counting)
    return seen


def _tick(instance, cursor=None):
    ctx = dg.build_sensor_context(instance=instance, cursor=cursor, resources={"warehouse": Warehouse()})
    return new_drives(ctx)


def test_cursor_hashes_only_what_changed(data, instance, hashes):
    first = _tick(instance)
    assert sorted(r.partition_key for r in first.run_requests) == ["d001", "d002"]
    assert sorted(hashes) == ["d001", "d002"]
    instance.add_dynamic_partitions("drivers", ["d001", "d002"])
    hashes.clear()
    again = _tick(instance, first.cursor)
    assert hashes == [] and again.run_requests == []  # unchanged: not hashed, not requested
    glances = data / "drives" / "d002" / "glances.csv"
    glances.write_text(glances.read_text().replace("road", "other", 1))
    changed = _tick(instance, again.cursor)
    assert hashes == ["d002"]
    (request,) = changed.run_requests
    old = {r.partition_key: r.run_key for r in first.run_requests}
    assert request.partition_key == "d002" and request.run_key != old["d002"]


def test_same_bytes_rewritten_are_not_rerun(data, instance, hashes):
    first = _tick(instance)
    instance.add_dynamic_partitions("drivers", ["d001", "d002"])
    video = data / "drives" / "d001" / "video.mp4"
    video.write_bytes(video.read_bytes())  # new mtime, same content
    hashes.clear()
    again = _tick(instance, first.cursor)
    assert hashes == ["d001"] and again.run_requests == []


def test_runs_made_outside_the_sensor_count_as_its_own(data, instance, hashes):
    # What gaze-pipeline demo does: add the partitions and run process_driver in-process.
    instance.add_dynamic_partitions("drivers", ["d001"])
    job = defs.resolve_job_def("process_driver")
    assert job.execute_in_process(partition_key="d001", instance=instance).success
    first = _tick(instance)  # a fresh sensor (no cursor), as when gaze-pipeline dev starts
    assert [r.partition_key for r in first.run_requests] == ["d002"]
