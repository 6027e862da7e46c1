"""Dagster's instance on PostgreSQL (``deploy/postgres/dagster.yaml``): the daemon ticks the
``new_drives`` sensor, which adds the drive's partition and requests its ``process_driver`` run; the
run is queued, launched and materializes the drive's tables. Runs, events, the sensor's tick and the
partition are then read back from Postgres, and no SQLite file was written.

The server comes from Debian's ``postgresql`` package (``.ci/run`` installs it); the test starts its
own cluster in a temporary folder on loopback and stops it. It skips where ``initdb`` is absent.
"""

import contextlib
import glob
import json
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import dagster as dg
import pytest
import yaml

from .conftest import stop_process_group

try:
    import dagster_postgres  # noqa: F401  (the instance's storage classes)
    import psycopg2
except ImportError:
    psycopg2 = None

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "deploy" / "postgres" / "dagster.yaml"
DRIVER = "d001"
PER_DRIVE = ("landmarks", "pupils", "pruning_flags", "features")


def _postgres_bin() -> Path | None:
    """Debian keeps the server's programs in /usr/lib/postgresql/<major>/bin, off the PATH."""
    found = shutil.which("initdb")
    if found:
        return Path(found).resolve().parent
    versions = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"), key=lambda p: int(p.split("/")[4]))
    return Path(versions[-1]).parent if versions else None


PG_BIN = _postgres_bin()
requires_client = pytest.mark.skipif(
    psycopg2 is None, reason="dagster-postgres is not installed (pip install -e '.[test]')"
)
requires_server = pytest.mark.skipif(
    PG_BIN is None or not (PG_BIN / "pg_ctl").is_file(),
    reason="initdb/pg_ctl are not installed (apt-get install postgresql)",
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _server_user() -> dict:
    """Postgres refuses to run as root: as root, run its programs as ``nobody``."""
    if os.geteuid() != 0:
        return {}
    try:
        nobody = pwd.getpwnam("nobody")
    except KeyError:
        pytest.skip("running as root and there is no user 'nobody' to run the Postgres server as")
    return {"user": nobody.pw_uid, "group": nobody.pw_gid, "extra_groups": []}


@pytest.fixture
def postgres() -> dict[str, str]:
    """A Postgres cluster of its own on 127.0.0.1 and a free port, with a ``dagster`` database and
    password login; yields the ``DAGSTER_PG_*`` variables ``deploy/postgres/dagster.yaml`` reads."""
    # Not under pytest's tmp_path: that folder is private to the user running the tests.
    folder = Path(tempfile.mkdtemp(prefix="gaze-postgres-"))
    as_user = _server_user()
    if as_user:
        os.chown(folder, as_user["user"], as_user["group"])
    data, log = folder / "data", folder / "server.log"
    env = {
        "DAGSTER_PG_HOST": "127.0.0.1",
        "DAGSTER_PG_PORT": str(_free_port()),
        "DAGSTER_PG_USER": "dagster",
        "DAGSTER_PG_PASSWORD": "gaze-test",
        "DAGSTER_PG_DB": "dagster",
    }
    (folder / "password").write_text(env["DAGSTER_PG_PASSWORD"])
    if as_user:
        os.chown(folder / "password", as_user["user"], as_user["group"])

    def run(*cmd: str) -> None:
        done = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=120, **as_user)
        if done.returncode != 0:
            server_log = log.read_text()[-3000:] if log.is_file() else ""
            raise RuntimeError(f"{' '.join(cmd)} failed: {done.stdout}{done.stderr}{server_log}")

    try:
        run(
            str(PG_BIN / "initdb"), "-D", str(data), "-U", env["DAGSTER_PG_USER"],
            f"--pwfile={folder / 'password'}", "--auth-host=scram-sha-256", "--auth-local=trust",
            "--encoding=UTF8", "--no-sync",
        )  # fmt: skip
        run(
            str(PG_BIN / "pg_ctl"), "-D", str(data), "-l", str(log), "-w", "-t", "60",
            "-o", f"-h 127.0.0.1 -p {env['DAGSTER_PG_PORT']} -k {folder} -c fsync=off", "start",
        )  # fmt: skip
        try:
            with contextlib.closing(_connect(env, "postgres")) as conn:
                conn.autocommit = True  # CREATE DATABASE runs outside a transaction
                conn.cursor().execute("CREATE DATABASE dagster")
            yield env
        finally:
            run(str(PG_BIN / "pg_ctl"), "-D", str(data), "-m", "fast", "-w", "stop")
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _connect(env: dict[str, str], db: str | None = None):
    return psycopg2.connect(
        host=env["DAGSTER_PG_HOST"],
        port=int(env["DAGSTER_PG_PORT"]),
        user=env["DAGSTER_PG_USER"],
        password=env["DAGSTER_PG_PASSWORD"],
        dbname=db or env["DAGSTER_PG_DB"],
        connect_timeout=10,
    )


def _query(env: dict[str, str], sql: str, *args) -> list[tuple]:
    with contextlib.closing(_connect(env)) as conn, conn, conn.cursor() as cur:
        cur.execute(sql, args)
        return cur.fetchall()


def _wait_for_run(env: dict[str, str], daemon: subprocess.Popen, log: Path, seconds: float) -> tuple:
    """The ``process_driver`` run once it has finished, as (run_id, status, tags)."""
    deadline = time.monotonic() + seconds
    while True:
        rows = []
        try:
            rows = _query(
                env, "SELECT run_id, status, run_body FROM runs WHERE pipeline_name = 'process_driver'"
            )
        except psycopg2.errors.UndefinedTable:
            pass  # the daemon has not created Dagster's tables yet
        done = [r for r in rows if r[1] in ("SUCCESS", "FAILURE", "CANCELED")]
        if done:
            run_id, status, body = done[0]
            return run_id, status, json.loads(body)["tags"]
        if time.monotonic() > deadline or daemon.poll() is not None:
            raise AssertionError(
                f"no finished process_driver run in Postgres ({rows}): {log.read_text()[-4000:]}"
            )
        time.sleep(1)


def test_config_is_the_projects_with_postgres_storage_and_in_the_readme():
    config = yaml.safe_load(CONFIG.read_text())
    assert config.pop("storage")["postgres"]["postgres_db"]
    assert config == yaml.safe_load((ROOT / "assets" / "dagster.yaml").read_text())
    text = CONFIG.read_text()
    storage = text[text.index("storage:") : text.index("# The rest")]
    assert f"```yaml\n{storage}```" in (ROOT / "README.md").read_text()


@requires_client
@requires_server
def test_sensor_and_partition_run_on_postgres(postgres, rendered, tmp_path, monkeypatch):
    home, data = tmp_path / "dagster_home", tmp_path / "data"
    home.mkdir()
    shutil.copy(CONFIG, home / "dagster.yaml")
    shutil.copytree(rendered / DRIVER, data / "drives" / DRIVER)
    env = os.environ | postgres | {"DAGSTER_HOME": str(home), "GAZE_DATA_DIR": str(data)}
    log = tmp_path / "daemon.log"
    # The daemon ticks the sensor (on by default) and launches the queued run it requests.
    with log.open("w") as out:
        daemon = subprocess.Popen(
            [shutil.which("dagster-daemon") or "dagster-daemon", "run", "-w", str(ROOT / "workspace.yaml")],
            cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True,
        )  # fmt: skip
    try:
        run_id, status, tags = _wait_for_run(postgres, daemon, log, 240)
    finally:
        stop_process_group(daemon)
    assert status == "SUCCESS", log.read_text()[-4000:]
    assert tags["dagster/partition"] == DRIVER and tags["dagster/sensor_name"] == "new_drives"

    # In Postgres: the sensor's successful tick with its run, the partition, the run's materializations.
    ticks = [dg.deserialize_value(b) for (b,) in _query(postgres, "SELECT tick_body FROM job_ticks")]
    assert any(
        t.instigator_name == "new_drives" and t.status.value == "SUCCESS" and run_id in t.run_ids
        for t in ticks
    ), ticks
    states = [dg.deserialize_value(b) for (b,) in _query(postgres, "SELECT instigator_body FROM instigators")]
    (sensor,) = [s for s in states if s.name == "new_drives"]
    assert DRIVER in json.loads(sensor.instigator_data.cursor)
    assert _query(
        postgres, "SELECT partition FROM dynamic_partitions WHERE partitions_def_name = 'drivers'"
    ) == [(DRIVER,)]
    materialized = _query(
        postgres,
        "SELECT asset_key, partition FROM event_logs WHERE run_id = %s AND dagster_event_type = %s",
        run_id,
        "ASSET_MATERIALIZATION",
    )
    assert sorted(materialized) == sorted((json.dumps([a]), DRIVER) for a in PER_DRIVE)
    assert _query(postgres, "SELECT count(*) FROM event_logs WHERE run_id = %s", run_id)[0][0] > 10

    # Dagster reads the same back through the instance the file configures.
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    with dg.DagsterInstance.from_config(str(home)) as instance:
        assert type(instance.run_storage).__name__ == "PostgresRunStorage"
        assert type(instance.event_log_storage).__name__ == "PostgresEventLogStorage"
        assert type(instance.schedule_storage).__name__ == "PostgresScheduleStorage"
        assert instance.get_run_by_id(run_id).status == dg.DagsterRunStatus.SUCCESS
        event = instance.get_latest_materialization_event(dg.AssetKey("pupils"))
        assert event.run_id == run_id and event.dagster_event.partition == DRIVER
    # Nothing went to the embedded SQLite storage; the warehouse has the drive's tables.
    assert not list(home.rglob("*.db")), list(home.rglob("*.db"))
    for table in PER_DRIVE:
        assert (data / "warehouse" / table / f"driver={DRIVER}" / "data.parquet").is_file()
    _forget_on_postgres(postgres, home, data)


def _postgres_files(env: dict[str, str]) -> list[Path]:
    """The database cluster's table files (base/, global/); not pg_wal/, which keeps what was written
    until the server recycles its segments (docs/privacy.md)."""
    with contextlib.closing(_connect(env)) as conn:
        conn.autocommit = True
        conn.cursor().execute("CHECKPOINT")  # what is in shared buffers, on disk
    (directory,) = _query(env, "SHOW data_directory")[0]
    return [p for sub in ("base", "global") for p in Path(directory, sub).rglob("*") if p.is_file()]


def _forget_on_postgres(env: dict[str, str], home: Path, data: Path) -> None:
    """gaze-pipeline forget of the drive on the Postgres instance: no row names it, and after VACUUM
    FULL no table file of the cluster holds its id (before it, they did)."""
    from assets.forget import forget
    from assets.resources import Warehouse

    needle = DRIVER.encode()
    assert any(needle in p.read_bytes() for p in _postgres_files(env))  # the search can find it
    with dg.DagsterInstance.from_config(str(home)) as instance:
        done = forget(instance, Warehouse(), DRIVER, video=True, keep_models=False)
    assert any("VACUUM FULL on the Postgres database dagster" in line for line in done), done
    tables = [t for (t,) in _query(env, "SELECT tablename FROM pg_tables WHERE schemaname = 'public'")]
    named = {
        t: _query(env, f"SELECT count(*) FROM {t} AS r WHERE r::text ~ %s", rf"\m{DRIVER}\M")[0][0]
        for t in tables
    }
    assert not {t: n for t, n in named.items() if n}, named
    left = [p.name for p in _postgres_files(env) if needle in p.read_bytes()]
    relations = _query(env, "SELECT relname FROM pg_class WHERE relfilenode::text = ANY(%s)", left)
    assert not left, relations
    assert not (data / "drives" / DRIVER).exists() and not list(
        (data / "warehouse").glob(f"*/driver={DRIVER}")
    )
