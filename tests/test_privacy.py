"""Participants' privacy: no face pixel stored under the default previews policy (every image in the
event log, the warehouse and the report decoded and checked against the frames it was drawn from),
face pixels found where the policy is ``face``, and a withdrawn participant removed from every byte
the project wrote (``gaze-pipeline forget``).

The demo here is ``gaze-pipeline demo``'s graph at a tiny preset on a persistent instance in
``<data>/dagster_home``, built once for the module; the forgetting runs last, on it.
"""

import base64
import contextlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

import cv2
import dagster as dg
import dlib
import numpy as np
import pytest

from assets.resources import Warehouse, warehouse_resources
from assets.vision import features, vision_tables
from gaze_pipeline.vision.previews import CANVAS
from gaze_pipeline.vision.video import read_frames

from .conftest import render_drives, stop_process_group

ROOT = Path(__file__).resolve().parents[1]
DRIVERS = ["d001", "d002", "d003"]
TINY = {"preset": "quick", "n_estimators": 8, "repeats": 2, "confidence_threshold": 2.0}
QUIET = {"loggers": {"console": {"config": {"log_level": "WARNING"}}}}
DATA_URI = re.compile(rb"data:image/(?:png|jpeg);base64,([A-Za-z0-9+/=]+)")
PNG, JPEG = b"\x89PNG\r\n\x1a\n", b"\xff\xd8\xff"
_HOG = dlib.get_frontal_face_detector()


# -- finding and judging every stored image ------------------------------------------------------------


def stored_images(folders: list[Path], instance: dg.DagsterInstance) -> list[tuple[str, np.ndarray]]:
    """Every image the project stored: PNG and JPEG files under ``folders`` and images inlined
    (base64) in any file there, and every image inlined in the instance's events (read through the
    instance: SQLite spreads a long value over pages, so the raw file would cut it)."""
    found = []

    def add(where: str, data: bytes) -> None:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        assert image is not None, f"{where}: an image that does not decode"
        found.append((where, image))

    for path in sorted(p for folder in folders for p in folder.rglob("*") if p.is_file()):
        data = path.read_bytes()
        if data.startswith(PNG) or data.startswith(JPEG):
            add(str(path), data)
        elif path.suffix not in {".mp4", ".db", ".db-wal"}:
            for n, m in enumerate(DATA_URI.finditer(data)):
                add(f"{path} (inlined image {n})", base64.b64decode(m.group(1)))
    for run in instance.get_runs():
        for entry in instance.all_logs(run.run_id):
            text = dg.serialize_value(entry).encode()
            for n, m in enumerate(DATA_URI.finditer(text)):
                add(f"run {run.run_id[:8]} ({run.job_name}) event image {n}", base64.b64decode(m.group(1)))
    return found


def has_face(image: np.ndarray) -> bool:
    """dlib's HOG detector finds a face in the image (upsampled once: a thumbnail's faces are ~50 px),
    scoring above 0.3: chart lines score up to ~0.1, the faces of these drives ~1."""
    _, scores, _ = _HOG.run(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), 1, 0.3)
    return len(scores) > 0


def latest_metadata(instance: dg.DagsterInstance, asset: str, partition: str) -> dict:
    records = instance.fetch_materializations(
        dg.AssetRecordsFilter(asset_key=dg.AssetKey(asset), asset_partitions=[partition]), limit=1
    ).records
    return records[0].asset_materialization.metadata if records else {}


def vision_previews(instance: dg.DagsterInstance) -> list[tuple[str, Path, list[int]]]:
    """(driver, picture file, frames drawn from) of each driver's latest pupils materialization."""
    out = []
    for driver in instance.get_dynamic_partitions("drivers"):
        meta = latest_metadata(instance, "pupils", driver)
        if "picture_file" in meta:
            out.append((driver, Path(meta["picture_file"].value), list(meta["picture_frames"].value)))
    return out


def frame_share(picture: np.ndarray, video: Path, frames: list[int]) -> float:
    """The share of the picture's pixels equal (within 12 grey levels) to the frames it was drawn
    from, each frame scaled to its tile: the video's pixels that were stored."""
    wanted = set(frames)
    tiles = np.hsplit(picture, len(frames))
    same = []
    for frame in read_frames(video):
        if frame.index in wanted:
            tile = tiles[frames.index(frame.index)]
            scaled = cv2.resize(frame.image, tile.shape[1::-1], interpolation=cv2.INTER_AREA)
            diff = np.abs(tile.astype(int) - cv2.cvtColor(scaled, cv2.COLOR_GRAY2BGR).astype(int)).max(axis=2)
            same.append(diff <= 12)
        if frame.index >= max(frames):
            break
    return float(np.mean(same))


def canvas_share(picture: np.ndarray) -> float:
    """The share of the picture's pixels that are the plain canvas's colour."""
    return float((np.abs(picture.astype(int) - np.array(CANVAS)).max(axis=2) <= 2).mean())


# -- the demo ------------------------------------------------------------------------------------------


def _run(instance, job: str, run_config: dict | None = None, partition: str | None = None) -> None:
    from assets.definitions import defs

    result = defs.resolve_job_def(job).execute_in_process(
        run_config=QUIET | (run_config or {}),
        instance=instance,
        partition_key=partition,
        raise_on_error=False,
    )
    assert result.success, (job, partition, [e.message for e in result.all_events if e.is_failure])


@pytest.fixture(scope="module")
def demo(tmp_path_factory, face_model):
    """The whole graph on three rendered drives, with the project's default settings (previews
    policy included), every run on a persistent instance in ``<data>/dagster_home``."""
    data = tmp_path_factory.mktemp("privacy") / "data"
    home = data / "dagster_home"
    home.mkdir(parents=True)
    shutil.copy(ROOT / "assets" / "dagster.yaml", home / "dagster.yaml")
    render_drives(data / "drives", face_model, len(DRIVERS), 3.0, 9)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GAZE_DATA_DIR", str(data))
        mp.setenv("DAGSTER_HOME", str(home))
        mp.delenv("GAZE_PREVIEWS", raising=False)
        with dg.DagsterInstance.from_config(str(home)) as instance:
            instance.add_dynamic_partitions("drivers", DRIVERS)
            for d in DRIVERS:
                _run(instance, "process_driver", partition=d)
            _run(
                instance,
                "update_roster",
                {"ops": {"driver_roster": {"config": {"min_frames_per_region": 0}}}},
            )
            evaluation = {"resources": {"evaluation": {"config": TINY}}}
            for d in DRIVERS:
                _run(instance, "evaluate_driver", evaluation, d)
            _run(instance, "evaluate", evaluation)
            yield data, instance


def test_no_face_pixels_stored_by_default(demo):
    data, instance = demo
    images = stored_images([data / "warehouse", data / "dagster_home"], instance)
    where = [w for w, _ in images]
    # The pictures are there (previews, timelines, the report's figures), inline and as files ...
    assert sum("_preview.png" in w for w in where) == len(DRIVERS)
    assert any("report.md" in w or "gaze_report" in w for w in where)
    assert sum("event image" in w for w in where) >= 2 * len(DRIVERS), where
    # ... and none of them holds a face.
    assert not [w for w, image in images if has_face(image)]
    # Each preview against the frames it was drawn from: a drawing on the plain canvas.
    previews = vision_previews(instance)
    assert len(previews) == len(DRIVERS)
    for driver, path, frames in previews:
        picture = cv2.imread(str(path))
        assert canvas_share(picture) > 0.9, driver
        assert frame_share(picture, data / "drives" / driver / "video.mp4", frames) < 0.01, driver
    assert latest_metadata(instance, "pupils", "d001")["previews"].value.startswith("landmarks: ")


@pytest.mark.parametrize("policy", ["face", "none"])
def test_other_policies(data, policy):
    with dg.instance_for_test() as instance:
        instance.add_dynamic_partitions("drivers", ["d001"])
        assert dg.materialize(
            [vision_tables, features], partition_key="d001", instance=instance,
            resources=warehouse_resources(Warehouse(), previews=policy),
        ).success  # fmt: skip
        images = stored_images([data / "warehouse", Path(instance.root_directory)], instance)
        meta = latest_metadata(instance, "pupils", "d001")
        if policy == "none":
            assert images == [] and "picture" not in meta
            assert meta["previews"].value.startswith("none: ")
            return
        # The same test that finds none by default finds the faces: in the file and inlined.
        faces = [w for w, image in images if has_face(image)]
        assert any(w.endswith("_preview.png") for w in faces) and any("event image" in w for w in faces)
        ((_, path, frames),) = vision_previews(instance)
        assert frame_share(cv2.imread(str(path)), data / "drives" / "d001" / "video.mp4", frames) > 0.5
        assert "face pixels" in meta["previews"].value


# -- the front door: nginx with passwords in front of the operators' and the analysts' webservers -------

STACK = ROOT / "deploy" / "front-door" / "stack.py"
NGINX = shutil.which("nginx") or next((p for p in ("/usr/sbin/nginx",) if Path(p).is_file()), None)
HTPASSWD = shutil.which("htpasswd")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
USERS = {"operator": ("olga", "operators-secret"), "analyst": ("anil", "analysts-secret")}


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def front_door(data: Path):
    """stack.py on free loopback ports over the demo's instance, in its own process group; yields the
    two doors' URLs once nginx and both webservers answer."""
    folder = Path(tempfile.mkdtemp(prefix="gaze-front-door-"))
    folder.chmod(0o755)  # nginx's workers run as nobody when the tests run as root
    files = {}
    for door, (name, password) in USERS.items():
        files[door] = folder / f"{door}s.htpasswd"
        subprocess.run(
            [HTPASSWD, "-b", "-B", "-c", str(files[door]), name, password], check=True, capture_output=True
        )
        files[door].chmod(0o644)
    ports = {"operator": _free_port(), "analyst": _free_port()}
    log = (folder / "stack.log").open("w")
    stack = subprocess.Popen(
        [sys.executable, str(STACK), "--operators", str(files["operator"]),
         "--analysts", str(files["analyst"]), "--operator-port", str(ports["operator"]),
         "--analyst-port", str(ports["analyst"]), "--runtime", str(folder / "runtime")],
        env=os.environ | {"GAZE_DATA_DIR": str(data), "DAGSTER_HOME": str(data / "dagster_home")},
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 300
        while "operators: http://" not in (folder / "stack.log").read_text():
            assert stack.poll() is None and time.monotonic() < deadline, (folder / "stack.log").read_text()
            time.sleep(1)
        yield {door: f"http://127.0.0.1:{port}" for door, port in ports.items()}
    finally:
        stop_process_group(stack)
        shutil.rmtree(folder, ignore_errors=True)


def _status(url: str, credentials: tuple[str, str] | None = None, data: bytes | None = None) -> int:
    request = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"})
    if credentials:
        request.add_header(
            "Authorization", "Basic " + base64.b64encode(":".join(credentials).encode()).decode()
        )
    try:
        with urllib.request.urlopen(request, timeout=30) as answer:
            return answer.status
    except urllib.error.HTTPError as err:
        return err.code


def _websocket_status(url: str, credentials: tuple[str, str] | None = None) -> int:
    """The status line of a websocket handshake on ``/graphql`` (101: switched, proxied through)."""
    import socket

    host, port = url.removeprefix("http://").split(":")
    auth = (
        f"Authorization: Basic {base64.b64encode(':'.join(credentials).encode()).decode()}\r\n"
        if credentials
        else ""
    )
    request = (
        f"GET /graphql HTTP/1.1\r\nHost: {host}:{port}\r\nConnection: Upgrade\r\nUpgrade: websocket\r\n"
        "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
        f"Sec-WebSocket-Protocol: graphql-ws\r\n{auth}\r\n"
    )
    with socket.create_connection((host, int(port)), timeout=30) as s:
        s.sendall(request.encode())
        return int(s.recv(1024).split(b" ", 2)[1])


LAUNCH = json.dumps({"query": (
    'mutation { launchPipelineExecution(executionParams: {selector: {repositoryLocationName: '
    '"assets.definitions", repositoryName: "__repository__", pipelineName: "update_roster"}}) '
    "{ __typename } }"
)}).encode()  # fmt: skip


@pytest.mark.skipif(NGINX is None or HTPASSWD is None, reason="apt-get install nginx-light apache2-utils")
@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
def test_front_door_asks_for_passwords_and_the_analysts_door_is_read_only(demo):
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    data, instance = demo
    with front_door(data) as doors:
        for door, url in doors.items():
            name, password = USERS[door]
            for credentials in (
                None,
                (name, "wrong"),
                USERS["analyst" if door == "operator" else "operator"],
            ):
                assert _status(url + "/", credentials) == 401, (door, credentials)
                assert _status(url + "/graphql", credentials, LAUNCH) == 401, (door, credentials)
                assert _websocket_status(url, credentials) == 401, (door, credentials)
            assert _status(url + "/server_info", USERS[door]) == 200
            assert _websocket_status(url, USERS[door]) == 101  # the websocket is proxied
        # The analysts' webserver refuses a launch itself, whatever the page shows.
        request = urllib.request.Request(doors["analyst"] + "/graphql", data=LAUNCH)
        request.add_header("Content-Type", "application/json")
        request.add_header(
            "Authorization", "Basic " + base64.b64encode(":".join(USERS["analyst"]).encode()).decode()
        )
        with urllib.request.urlopen(request, timeout=30) as answer:
            assert json.load(answer)["data"]["launchPipelineExecution"]["__typename"] == "UnauthorizedError"
        runs_before = len(instance.get_runs())
        expect = sync_api.expect
        root = ["--no-sandbox"] if os.geteuid() == 0 else []
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=CHROMIUM, headless=True, args=[*root, "--disable-dev-shm-usage"]
            )
            for door in ("analyst", "operator"):
                name, password = USERS[door]
                context = browser.new_context(http_credentials={"username": name, "password": password})
                page = context.new_page()
                page.set_default_timeout(120_000)
                # A fresh instance's first visit shows Dagster's "Join the community" dialog over the
                # page (the read-only webserver does not), when it likes: CI saw it come after the
                # graph had drawn and take the Materialize click. Skipped whenever it shows.
                dialog = page.get_by_role("dialog").filter(has_text="Join the Dagster community")
                page.add_locator_handler(dialog, lambda d: d.get_by_role("button", name="Skip").click())
                page.goto(doors[door] + "/asset-groups")
                graph = page.locator("foreignObject.group", has_text="vision")
                try:
                    expect(graph).to_be_visible(timeout=120_000)
                except AssertionError:
                    page.screenshot(path=f"/tmp/front_door_{door}.png", full_page=True)
                    raise
                page.goto(doors[door] + "/assets/driver_roster")
                button = page.locator("button").filter(has_text=re.compile(r"^Materialize$"))
                if door == "analyst":
                    expect(button).to_be_disabled(timeout=120_000)
                else:
                    button.click()
                    expect(page.get_by_text(re.compile(r"^Launched run [0-9a-f]{8}$"))).to_be_visible(
                        timeout=120_000
                    )
                context.close()
            browser.close()
        runs = instance.get_runs()
        assert len(runs) == runs_before + 1 and runs[0].tags.get("dagster/from_ui") == "true"
        deadline = time.monotonic() + 300
        while not instance.get_run_by_id(runs[0].run_id).is_finished:
            assert time.monotonic() < deadline, "the operator's run did not finish in 300 s"
            time.sleep(2)
        assert instance.get_run_by_id(runs[0].run_id).status == dg.DagsterRunStatus.SUCCESS


def test_the_stack_refuses_a_missing_or_unreadable_password_file(tmp_path):
    good = tmp_path / "ok.htpasswd"
    good.write_text("olga:$2y$05$abcdefghijklmnopqrstuv\n")
    garbage = tmp_path / "garbage.htpasswd"
    garbage.write_bytes(b"\xff\xfe\x00 not a password file")
    for operators, why in ((tmp_path / "absent.htpasswd", "no such file"), (garbage, "cannot be read")):
        done = subprocess.run(
            [sys.executable, str(STACK), "--operators", str(operators), "--analysts", str(good)],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert done.returncode == 2, done.stderr
        assert done.stderr.count("\n") == 1 and why in done.stderr and "htpasswd -c -B" in done.stderr
        assert done.stdout == ""


# -- withdrawal: gaze-pipeline forget, last on the demo's instance --------------------------------------


def _hashes(root: Path) -> dict[str, str]:
    import hashlib

    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in root.rglob("*")
        if p.is_file()
    }


def _forget(capfd, *args: str) -> tuple[int, str, str]:
    from gaze_pipeline import cli

    status = cli.main(["forget", *args])
    out, err = capfd.readouterr()
    return status, out, err


def test_forget_refuses_an_unknown_driver_a_run_in_progress_and_no_confirmation(demo, capfd, monkeypatch):
    data, instance = demo
    before = _hashes(data / "warehouse") | _hashes(data / "drives")
    status, _, err = _forget(capfd, "d009", "--yes")
    assert status == 2 and err.strip().count("\n") == 0, err
    assert "driver d009: nothing to forget" in err and "d001, d002, d003" in err
    run = dg.DagsterRun(
        job_name="process_driver", run_id="0" * 8 + "-0000-0000-0000-" + "0" * 12,
        tags={"dagster/partition": "d002"}, status=dg.DagsterRunStatus.STARTED,
    )  # fmt: skip
    instance.add_run(run)
    try:
        status, _, err = _forget(capfd, "d002", "--video", "--yes")
        assert status == 2 and err.strip().count("\n") == 0, err
        assert f"run {run.run_id} (process_driver) of that driver is STARTED" in err
        assert "nothing was removed" in err
    finally:
        instance.delete_run(run.run_id)
    status, out, _ = _forget(capfd, "d002", "--video", "--dry-run")
    assert status == 0 and "dry run: nothing removed" in out and "pupils/driver=d002" in out
    # Asked (no --yes): another id, an empty line, or no one to answer (end of input) is not a yes.
    from assets.forget import main as forget_main  # in this process, so its input() reads sys.stdin

    for answer in ("d001\n", "\n", ""):
        monkeypatch.setattr("sys.stdin", io.StringIO(answer))
        status = forget_main(["d002", "--video"])
        out, _ = capfd.readouterr()
        assert status == 1 and "type its id to confirm" in out, (answer, out)
        assert "not confirmed: nothing removed (type d002 at the prompt, or pass --yes)" in out, out
    assert _hashes(data / "warehouse") | _hashes(data / "drives") == before
    assert "d002" in instance.get_dynamic_partitions("drivers")


def test_forget_removes_every_byte_of_the_driver(demo, capfd):
    import pandas as pd

    data, instance = demo
    # What of d002 must go: its id, its preview's bytes (file and thumbnail), its video's.
    preview = (data / "warehouse" / "pupils" / "driver=d002" / "_preview.png").read_bytes()
    thumbnail = DATA_URI.search(latest_metadata(instance, "pupils", "d002")["picture"].value.encode()).group(
        1
    )
    video = (data / "drives" / "d002" / "video.mp4").read_bytes()
    # Pieces from the middle of each: a JPEG's or an MP4's first bytes (tables, headers) are the same
    # in every file of its kind.
    needles = [b"d002"] + [
        blob[i : i + 32]
        for blob in (preview, thumbnail, video)
        for i in range(len(blob) // 4, len(blob) * 3 // 4, len(blob) // 24)
    ]
    # A piece of plain canvas is the same in every driver's picture: only the pieces that are d002's own.
    theirs = [
        blob
        for d in ("d001", "d003")
        for blob in (
            (data / "warehouse" / "pupils" / f"driver={d}" / "_preview.png").read_bytes(),
            latest_metadata(instance, "pupils", d)["picture"].value.encode(),
        )
    ]
    needles = [n for n in needles if not any(n in blob for blob in theirs)]
    assert len(needles) > 25
    others = {
        k: v for k, v in _hashes(data / "warehouse").items() if "driver=d001" in k or "driver=d003" in k
    }
    others |= {k: v for k, v in _hashes(data / "drives").items() if not k.startswith("d002")}
    status, out, err = _forget(capfd, "d002", "--video", "--yes")
    assert status == 0, err
    assert "deleted the partition d002" in out and "rebuilt driver_roster" in out and "VACUUM" in out
    # Every file under the data folder (warehouse, drives, the instance's databases and run storage):
    # neither the id (in a name or in the bytes) nor any piece of its pictures or video.
    found = []
    for path in (p for p in data.rglob("*")):
        if "d002" in str(path.relative_to(data)):
            found.append(f"{path}: in the name")
        elif path.is_file():
            content = path.read_bytes()
            found += [f"{path}: {needle[:12]!r}" for needle in needles if needle in content]
    assert not found, found
    # The other drivers' files are untouched, and the cross-driver tables rebuilt without it.
    after = _hashes(data / "warehouse") | _hashes(data / "drives")
    assert {k: after.get(k) for k in others} == others
    for table in ("driver_roster", "owlness", "loso_results", "owl_lizard_groups"):
        drivers = set(pd.read_parquet(data / "warehouse" / f"{table}.parquet").driver.astype(str))
        assert drivers == {"d001", "d003"}, table
    assert not (data / "warehouse" / "gaze_model" / "model.forest").exists()
    assert instance.get_dynamic_partitions("drivers") == ["d001", "d003"]
    assert not instance.get_runs(dg.RunsFilter(tags={"dagster/partition": "d002"}))
    assert latest_metadata(instance, "pupils", "d001")  # the others' history stays
    assert not instance.fetch_materializations(dg.AssetKey("gaze_model"), limit=1).records  # needs a run


def _vision_of_two_drivers(instance) -> None:
    """d001's and d002's vision tables and features, on ``instance``."""
    instance.add_dynamic_partitions("drivers", ["d001", "d002"])
    for d in ("d001", "d002"):
        assert dg.materialize(
            [vision_tables, features], partition_key=d, instance=instance,
            resources=warehouse_resources(Warehouse()),
        ).success  # fmt: skip


def test_the_forget_driver_job_does_the_same(data):
    import pandas as pd

    from assets.definitions import defs
    from assets.forget import forget

    with dg.instance_for_test() as instance:
        _vision_of_two_drivers(instance)
        roster = {"ops": {"driver_roster": {"config": {"min_frames_per_region": 0}}}}
        _run(instance, "update_roster", roster)
        kept = _hashes(data / "warehouse" / "pupils" / "driver=d001")
        result = defs.resolve_job_def("forget_driver").execute_in_process(
            run_config=QUIET | {"ops": {"forget_driver_op": {"config": {"driver": "d002", "video": True}}}},
            instance=instance,
        )
        assert result.success
        assert (
            not list((data / "warehouse").glob("*/driver=d002")) and not (data / "drives" / "d002").exists()
        )
        assert _hashes(data / "warehouse" / "pupils" / "driver=d001") == kept
        assert instance.get_dynamic_partitions("drivers") == ["d001"]
        assert [r.job_name for r in instance.get_runs()] == [
            "update_roster",
            "forget_driver",
            "__ephemeral_asset_job__",
        ]  # fmt: skip  (the roster rebuilt without d002, the forget, d001's vision run)
        assert list(pd.read_parquet(data / "warehouse" / "driver_roster.parquet").driver) == ["d001"]
        # The last driver: the roster is rebuilt empty, and the first forget's rebuild run, which
        # named d001 in its metadata, goes like any other.
        done = forget(instance, Warehouse(), "d001", video=False, keep_models=False)
        assert "rebuilt driver_roster without the driver" in done, done
        assert pd.read_parquet(data / "warehouse" / "driver_roster.parquet").empty
        assert not [r for r in instance.get_runs() if "d001" in dg.serialize_value(r)]
        assert (data / "drives" / ".withdrawn" / "d001" / "video.mp4").is_file()  # kept, aside


def test_a_table_that_cannot_be_rebuilt_goes(data):
    from assets.forget import forget

    with dg.instance_for_test() as instance:
        _vision_of_two_drivers(instance)
        _run(instance, "update_roster", {"ops": {"driver_roster": {"config": {"min_frames_per_region": 0}}}})
        # The other driver's features are damaged: the roster cannot be rebuilt, and the old one,
        # which lists d002, must not stay.
        (data / "warehouse" / "features" / "driver=d001" / "data.parquet").write_bytes(b"PAR1 damaged")
        done = forget(instance, Warehouse(), "d002", video=True, keep_models=False)
        assert any(line.startswith("could not rebuild driver_roster (") for line in done), done
        assert not (data / "warehouse" / "driver_roster.parquet").exists()
        assert not instance.fetch_materializations(dg.AssetKey("driver_roster"), limit=1).records
        assert not [r for r in instance.get_runs() if "d002" in dg.serialize_value(r)]


def test_a_kept_model_is_marked_and_classify_warns(tmp_path):
    from gaze_pipeline.warehouse.forget import mark_withdrawn, withdrawn_warning

    model = tmp_path / "gaze_model" / "model.forest"
    model.parent.mkdir()
    model.write_bytes(b"gaze-forest 1\n")
    assert withdrawn_warning(model) is None
    mark_withdrawn(model)
    mark_withdrawn(model)
    assert "trained with 2 participant(s) who withdrew" in withdrawn_warning(model)
    assert "d0" not in (model.parent / "_withdrawn.json").read_text()  # counts, never ids


# -- the command line: a policy that does not exist, the UI beyond loopback ----------------------------


def test_a_policy_that_does_not_exist_is_one_line(tmp_path, monkeypatch, capsys):
    from gaze_pipeline import cli

    monkeypatch.setenv("GAZE_DATA_DIR", str(tmp_path))
    monkeypatch.setenv("GAZE_PREVIEWS", "faces")
    assert cli.main(["demo", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "GAZE_PREVIEWS='faces' is not a previews policy" in err
    assert "use one of face, landmarks, none" in err
    assert not (tmp_path / "drives").exists()  # refused before any work
    # The code location refuses it too (a run cannot pick a policy that does not exist).
    with pytest.raises(ValueError, match="GAZE_PREVIEWS='faces' is not a previews policy"):
        warehouse_resources()


@pytest.mark.parametrize(
    "extra, warned",
    [
        ([], False),
        (["-h", "127.0.0.1", "-p", "3001"], False),
        (["--host", "localhost"], False),
        (["--host=::1"], False),
        (["-h", "0.0.0.0"], True),
        (["--host", "192.168.1.20", "-p", "3001"], True),
        (["--host=lab-server.example.org"], True),
    ],
)
def test_dev_beyond_loopback_warns_that_the_ui_has_no_login(tmp_path, monkeypatch, capsys, extra, warned):
    from gaze_pipeline import cli

    monkeypatch.setenv("GAZE_DATA_DIR", str(tmp_path))
    monkeypatch.delenv("DAGSTER_HOME", raising=False)
    ran = {}
    monkeypatch.setattr(cli.os, "execvpe", lambda file, argv, env: ran.update(argv=argv))
    monkeypatch.setattr(cli.os, "chdir", lambda path: None)
    cli.main(["dev", *extra])
    assert ran["argv"][-len(extra) or len(ran["argv"]) :] == extra or not extra  # still started
    err = capsys.readouterr().err
    assert ("has no login" in err) == warned
    if warned:
        assert "deploy/front-door/README.md" in err and err.strip().count("\n") == 0
