"""The evaluation across Celery workers: a real Redis on loopback, two workers, and the same results
as the in-process executor.

Redis comes from Debian's ``redis-server`` package (``.ci/run`` installs it); the test skips where
the binary is absent.
"""

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import dagster as dg
import pandas as pd
import pytest

from assets.automation import EVALUATE_DRIVER
from assets.definitions import defs
from assets.evaluation import EvaluationSettings
from assets.resources import Warehouse, warehouse_resources
from assets.vision import driver_roster_asset, features, vision_tables

from .conftest import render_drives, stop_process_group

pytest.importorskip("dagster_celery")
REDIS = shutil.which("redis-server")
pytestmark = pytest.mark.skipif(
    REDIS is None, reason="redis-server is not installed (apt-get install redis-server)"
)

ROOT = Path(__file__).resolve().parents[1]
DRIVERS = ["d001", "d002", "d003"]
SETTINGS = {"preset": "quick", "n_estimators": 8, "repeats": 2, "confidence_threshold": 2.0}


def _resources():
    return warehouse_resources(Warehouse()) | {"evaluation": EvaluationSettings(**SETTINGS)}


def celery_evaluation():
    """The code location's ``evaluate_driver_celery`` job (the folds and the decisions, two steps on
    the Celery executor), for the workers to rebuild from this module."""
    return defs.resolve_job_def("evaluate_driver_celery")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def redis_url(tmp_path):
    port = _free_port()
    folder = tmp_path / "redis"
    folder.mkdir()
    server = subprocess.Popen(
        [
            REDIS,
            "--port",
            str(port),
            "--bind",
            "127.0.0.1",
            "--dir",
            str(folder),
            "--save",
            "",
            "--appendonly",
            "no",
        ],
        stdout=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 20
        while True:
            try:
                with socket.create_connection(("127.0.0.1", port), 0.5) as s:
                    s.sendall(b"PING\r\n")
                    if s.recv(16).startswith(b"+PONG"):
                        break
            except OSError:
                pass
            if time.monotonic() > deadline or server.poll() is not None:
                raise RuntimeError("redis-server did not start")
            time.sleep(0.1)
        yield f"redis://127.0.0.1:{port}"
    finally:
        stop_process_group(server)


@pytest.fixture
def workers(tmp_path, redis_url):
    """Two Celery workers of one process each, listening on Dagster's queue."""
    config = tmp_path / "celery_config"
    config.mkdir()
    (config / "dagster_celery_config.py").write_text(
        f"broker_url = '{redis_url}/0'\nresult_backend = '{redis_url}/1'\n"
    )
    # Every worker sees the warehouse (here the test's folder; across machines a shared volume).
    env = os.environ | {
        "PYTHONPATH": os.pathsep.join([str(config), str(ROOT)]),
        "GAZE_DATA_DIR": str(tmp_path),
    }
    logs = [tmp_path / f"worker{i}.log" for i in (1, 2)]
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "celery",
                "-A",
                "dagster_celery.app",
                "worker",
                "--prefetch-multiplier=1",
                "-Q",
                "dagster",
                "-n",
                f"w{i}@%h",
                "--concurrency",
                "1",
                "--pool",
                "prefork",
                "--loglevel",
                "INFO",
                "--logfile",
                str(log),
            ],
            cwd=ROOT,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )  # fmt: skip
        for i, log in zip((1, 2), logs)
    ]
    try:
        deadline = time.monotonic() + 90
        while not all(log.is_file() and "ready." in log.read_text() for log in logs):
            if time.monotonic() > deadline or any(p.poll() is not None for p in procs):
                raise RuntimeError("celery workers did not start: " + " | ".join(
                    log.read_text()[-2000:] for log in logs if log.is_file()))  # fmt: skip
            time.sleep(0.5)
        yield redis_url, logs
    finally:
        for p in procs:
            stop_process_group(p)


@pytest.fixture(scope="module")
def population(tmp_path_factory, face_model):
    return render_drives(tmp_path_factory.mktemp("population"), face_model, 3, 8.0, 9)


def _failures(result) -> list[str]:
    return [
        e.message or "" for e in result.all_events if e.is_failure or e.event_type_value == "ENGINE_EVENT"
    ]


#: What one evaluate_driver run writes per driver.
PER_DRIVER = ("loso_folds", "gaze_decisions", "predicted_glances", "glance_scores", "glance_metrics")


def _evaluation_tables(warehouse: Path) -> dict[str, pd.DataFrame]:
    return {
        f"{asset}/{d}": pd.read_parquet(warehouse / asset / f"driver={d}" / "data.parquet")
        for asset in PER_DRIVER
        for d in DRIVERS
    }


def test_evaluation_on_two_celery_workers_equals_in_process(population, tmp_path, monkeypatch, workers):
    redis_url, logs = workers
    shutil.copytree(population, tmp_path / "drives")
    monkeypatch.setenv("GAZE_DATA_DIR", str(tmp_path))
    warehouse = tmp_path / "warehouse"
    home = tmp_path / "dagster_home"
    home.mkdir()
    with dg.instance_for_test(temp_dir=str(home)) as instance:
        instance.add_dynamic_partitions("drivers", DRIVERS)
        for d in DRIVERS:
            assert dg.materialize(
                [vision_tables, features], partition_key=d, instance=instance, resources=_resources()
            ).success
        assert dg.materialize(
            [driver_roster_asset],
            instance=instance,
            resources=_resources(),
            run_config={"ops": {"driver_roster": {"config": {"min_frames_per_region": 0}}}},
        ).success
        for d in DRIVERS:
            assert dg.materialize(
                list(EVALUATE_DRIVER), partition_key=d, instance=instance, resources=_resources()
            ).success
        in_process = _evaluation_tables(warehouse)
        for asset in PER_DRIVER:
            shutil.rmtree(warehouse / asset)

        job = dg.reconstructable(celery_evaluation)
        executor = {
            "execution": {"config": {"broker": f"{redis_url}/0", "backend": f"{redis_url}/1"}},
            "resources": {"evaluation": {"config": SETTINGS}},
        }
        start = time.perf_counter()
        for d in DRIVERS:
            with dg.execute_job(job, instance, run_config=executor, tags={"dagster/partition": d}) as result:
                assert result.success, (d, _failures(result), [log.read_text()[-3000:] for log in logs])
        seconds = time.perf_counter() - start
    on_celery = _evaluation_tables(warehouse)
    assert on_celery.keys() == in_process.keys()
    for key, table in in_process.items():
        pd.testing.assert_frame_equal(on_celery[key], table, obj=key)
    # Both workers ran steps: four per driver (fold, decisions, glances, their tables) over two
    # single-process workers.
    done = [log.read_text().count("succeeded in") for log in logs]
    print(f"celery: {len(DRIVERS)} runs, steps per worker {done}, {seconds:.1f} s")
    assert sum(done) == len(EVALUATE_DRIVER) * len(DRIVERS) and min(done) >= 1
