"""The Dagster UI in a real browser: ``dagster dev`` on loopback over a small materialized warehouse,
driven by headless Chromium the way a person uses it (first-visit dialog skipped with its button,
groups expanded from the graph's menu, a partition clicked, Markdown opened, Materialize clicked).

Chromium is Debian's ``chromium`` package (``.ci/run`` installs it), driven through Playwright with
``executable_path``: Playwright downloads no browser of its own. The test skips where Chromium is
absent. On a failure a screenshot of the page is saved and its path added to the error.
"""

import contextlib
import os
import re
import shutil
import signal
import socket
import subprocess
import time
import urllib.request
from pathlib import Path
from typing import NamedTuple

import dagster as dg
import pytest

from .conftest import render_drives

sync_api = pytest.importorskip(
    "playwright.sync_api", reason="playwright is not installed (pip install -e '.[test]')"
)
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)"
)
expect = sync_api.expect
# Playwright's assertions wait 5 s by default; a 2-core machine busy with other work took longer to
# load the overview (CI, 2026-12-21: the first visit's dialog not yet shown after 5 s). The wait
# ends as soon as the page shows what is expected.
expect.set_options(timeout=60_000)

ROOT = Path(__file__).resolve().parents[1]
DRIVERS = ["d001", "d002", "d003"]
#: Forests small enough for seconds: the whole graph is materialized before the server starts serving.
TINY = {"preset": "quick", "n_estimators": 8, "repeats": 2, "confidence_threshold": 2.0}
QUIET = {"loggers": {"console": {"config": {"log_level": "WARNING"}}}}
FIRST_VISIT = "Join the Dagster community"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class UI(NamedTuple):
    url: str
    home: Path
    data: Path


def _run(job: str, instance: dg.DagsterInstance, run_config: dict, partition: str | None = None) -> None:
    from assets.definitions import defs

    result = defs.resolve_job_def(job).execute_in_process(
        run_config=QUIET | run_config, instance=instance, partition_key=partition, raise_on_error=False
    )
    assert result.success, (job, partition, [e.message for e in result.all_events if e.is_failure])


def _serving(url: str) -> bool:
    try:
        with urllib.request.urlopen(f"{url}/server_info", timeout=2) as answer:
            return answer.status == 200
    except OSError:
        return False


@pytest.fixture(scope="module")
def ui(tmp_path_factory, face_model):
    """``dagster dev`` on 127.0.0.1 and a free port over a warehouse that holds the whole graph, every
    run recorded in the instance, as ``gaze-pipeline demo`` leaves them (at a tiny preset). The
    server runs in its own process group and is stopped as a group."""
    root = tmp_path_factory.mktemp("ui")
    home, data, log = root / "dagster_home", root / "data", root / "dagster_dev.log"
    home.mkdir()
    shutil.copy(ROOT / "assets" / "dagster.yaml", home / "dagster.yaml")
    render_drives(data / "drives", face_model, len(DRIVERS), 4.0, 9)
    with pytest.MonkeyPatch.context() as mp, dg.DagsterInstance.from_config(str(home)) as instance:
        mp.setenv("GAZE_DATA_DIR", str(data))
        instance.add_dynamic_partitions("drivers", DRIVERS)
        for d in DRIVERS:
            _run("process_driver", instance, {}, d)
        # The server starts while the evaluation runs: the drives are in the warehouse already, so
        # the new_drives sensor (on by default) requests nothing.
        port = _free_port()
        env = os.environ | {"DAGSTER_HOME": str(home), "GAZE_DATA_DIR": str(data)}
        dagster = shutil.which("dagster") or "dagster"
        with log.open("w") as out:
            server = subprocess.Popen(
                [dagster, "dev", "-w", str(ROOT / "workspace.yaml"), "-h", "127.0.0.1", "-p", str(port)],
                cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True,
            )  # fmt: skip
        try:
            _run(
                "update_roster",
                instance,
                {"ops": {"driver_roster": {"config": {"min_frames_per_region": 0}}}},
            )
            evaluation = {"resources": {"evaluation": {"config": TINY}}}
            for d in DRIVERS:
                _run("evaluate_driver", instance, evaluation, d)
            _run("evaluate", instance, evaluation)
            url = f"http://127.0.0.1:{port}"
            deadline = time.monotonic() + 120
            while not _serving(url):
                if time.monotonic() > deadline or server.poll() is not None:
                    raise RuntimeError(f"dagster dev did not serve {url}: {log.read_text()[-3000:]}")
                time.sleep(0.5)
            yield UI(url, home, data)
        finally:
            if server.poll() is None:
                os.killpg(server.pid, signal.SIGTERM)
                try:
                    server.wait(5)
                except subprocess.TimeoutExpired:  # the daemon's threads finishing a tick: no need
                    os.killpg(server.pid, signal.SIGKILL)
                    server.wait()


@pytest.fixture(scope="module")
def shots(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("ui_screenshots")


@pytest.fixture(scope="module")
def page(ui, shots):
    """A Chromium page on the UI; the first visit's dialog (a fresh instance shows it) skipped."""
    root = ["--no-sandbox"] if os.geteuid() == 0 else []  # Chromium's sandbox refuses root
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM, headless=True, args=[*root, "--disable-dev-shm-usage"]
        )
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.set_default_timeout(60_000)
        with _screenshot_on_failure(page, shots / "first_visit.png"):
            page.goto(ui.url + "/overview")
            dialog = page.get_by_role("dialog").filter(has_text=FIRST_VISIT)
            expect(dialog).to_be_visible()
            dialog.get_by_role("button", name="Skip").click()
            expect(dialog).to_be_hidden()
        yield page
        browser.close()


@contextlib.contextmanager
def _screenshot_on_failure(page, path: Path):
    try:
        yield
    except BaseException as err:
        page.screenshot(path=str(path), full_page=True)
        err.add_note(f"screenshot of the page: {path}")
        raise


def _open_markdown(page, row):
    """Click a metadata row's ``[Show Markdown]`` and return the dialog it opens."""
    row.get_by_text("[Show Markdown]").click()
    dialog = page.get_by_role("dialog").last
    expect(dialog).to_be_visible()
    return dialog


def _images(dialog) -> list[tuple[str, int]]:
    """(alt, naturalWidth) of each image in ``dialog`` once every one has loaded or failed."""
    images = dialog.locator("img")
    images.first.wait_for()
    dialog.page.wait_for_function("els => els.every(e => e.complete)", arg=images.element_handles())
    return images.evaluate_all("els => els.map(e => [e.alt, e.naturalWidth])")


def test_asset_graph_shows_every_asset(page, ui, shots):
    from assets.definitions import defs

    names = sorted(k.to_user_string() for k in defs.resolve_all_asset_keys())
    with _screenshot_on_failure(page, shots / "asset_graph.png"):
        page.goto(ui.url + "/asset-groups")
        # Collapsed, the graph shows the groups; a person expands them from the graph's settings menu.
        expect(page.locator("foreignObject.group", has_text="vision")).to_be_visible()
        page.locator("button:has([aria-label='settings'])").last.click()
        page.get_by_role("menuitem", name="Expand all groups").click()
        page.keyboard.press("Escape")
        nodes = page.locator("svg foreignObject:not(.group)")
        expect(nodes.filter(has_text=re.compile(r"\w"))).to_have_count(len(names))
        shown = sorted(t.strip() for t in nodes.all_text_contents() if t.strip())
        assert shown == names


def test_per_driver_asset_shows_partitions_and_picture(page, ui, shots):
    with _screenshot_on_failure(page, shots / "pupils_partitions.png"):
        page.goto(ui.url + "/assets/pupils?view=partitions")
        expect(page.get_by_text(f"Materialized ({len(DRIVERS)})")).to_be_visible()
        for d in DRIVERS:
            expect(page.get_by_text(d, exact=True).first).to_be_visible()
        page.get_by_text("d002", exact=True).first.click()
        rows = page.locator("tr")
        expect(rows.filter(has_text="dagster/row_count")).to_be_visible()
        dialog = _open_markdown(page, rows.filter(has=page.get_by_text("picture", exact=True)))
        images = _images(dialog)
        assert images and all(width > 0 for _, width in images), images
        dialog.get_by_role("button", name="Close").click()
        expect(dialog).to_be_hidden()


def test_report_shows_its_figures(page, ui, shots):
    report = ui.data / "warehouse" / "gaze_report" / "report.md"
    title = next(
        line.lstrip("# ").strip() for line in report.read_text().splitlines() if line.startswith("#")
    )
    with _screenshot_on_failure(page, shots / "gaze_report.png"):
        page.goto(ui.url + "/assets/gaze_report")
        rows = page.locator("tr").filter(has=page.get_by_text("[Show Markdown]"))
        expect(rows.first).to_be_visible()
        texts, images = [], []
        for i in range(rows.count()):
            dialog = _open_markdown(page, rows.nth(i))
            texts.append(dialog.inner_text())
            if dialog.locator("img").count():
                images += _images(dialog)
            dialog.get_by_role("button", name="Close").click()
            expect(dialog).to_be_hidden()
        assert any(title in t for t in texts), (title, [t[:200] for t in texts])
        # Every figure the metadata shows has loaded (a broken image has no natural width).
        assert images and all(width > 0 for _, width in images), images


def test_run_launched_from_the_ui(page, ui, shots):
    with _screenshot_on_failure(page, shots / "runs.png"):
        page.goto(ui.url + "/assets/driver_roster")
        page.locator("button").filter(has_text=re.compile(r"^Materialize$")).click()
        launched = page.get_by_text(re.compile(r"^Launched run [0-9a-f]{8}$"))
        expect(launched).to_be_visible()
        short_id = launched.inner_text().split()[-1]
        page.locator("a[href='/runs']").filter(has_text=re.compile(r"^Runs$")).click()
        row = page.locator("a[href^='/runs/']").filter(has_text=short_id)
        expect(row).to_be_visible()
        expect(page.get_by_text("driver_roster", exact=True).first).to_be_visible()  # its target
        run_id = row.get_attribute("href").rsplit("/", 1)[1]
        row.click()
        # The run page follows the run live: queued, started by the daemon, then finished.
        expect(page.get_by_text("Success", exact=True).first).to_be_visible(timeout=150_000)
        expect(page.get_by_text("RUN_SUCCESS")).to_be_visible()
    with dg.DagsterInstance.from_config(str(ui.home)) as instance:
        run = instance.get_run_by_id(run_id)
    assert run.status == dg.DagsterRunStatus.SUCCESS
    assert run.tags.get("dagster/from_ui") == "true"
    assert run.asset_selection == {dg.AssetKey("driver_roster")}
