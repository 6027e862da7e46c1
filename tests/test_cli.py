"""``gaze-pipeline dev``: Dagster's own options pass through, its help shows them, runs log at INFO."""

from pathlib import Path

import dagster as dg
import pytest

from gaze_pipeline import cli
from gaze_pipeline.learning import PRESETS

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def data_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("GAZE_DATA_DIR", str(tmp_path))
    monkeypatch.delenv("DAGSTER_HOME", raising=False)
    return tmp_path


@pytest.mark.parametrize(
    "extra",
    [
        ["-h", "127.0.0.1", "-p", "3001"],
        ["--port", "3002", "--log-level", "warning", "--host", "127.0.0.1"],
        [],
    ],
)
def test_dev_passes_dagster_dev_options_through(data_dir, monkeypatch, extra):
    ran = {}

    def execvpe(file, argv, env):
        ran.update(file=file, argv=argv, env=env)

    monkeypatch.setattr(cli.os, "execvpe", execvpe)
    monkeypatch.setattr(cli.os, "chdir", lambda path: ran.setdefault("cwd", Path(path)))
    cli.main(["dev", *extra])
    assert Path(ran["file"]).name == "dagster"
    assert ran["argv"] == [ran["file"], "dev", "-w", str(ROOT / "workspace.yaml"), *extra]
    assert ran["cwd"] == ROOT
    assert ran["env"]["DAGSTER_HOME"] == str(data_dir / "dagster_home")


def test_other_commands_still_refuse_unknown_options(capsys):
    with pytest.raises(SystemExit):
        cli.main(["synth", "-p", "3001"])
    assert "unrecognized arguments: -p 3001" in capsys.readouterr().err


def test_dev_help_shows_the_wrapper_and_what_dagster_dev_takes(capfd):
    assert cli.main(["dev", "--help"]) == 0
    out = capfd.readouterr().out
    assert out.startswith("usage: gaze-pipeline dev [DAGSTER DEV OPTIONS]")
    assert "-h is dagster dev's --host" in out
    # dagster dev's own options, from dagster dev --help
    assert "--code-server-log-level" in out and "-p, --port" in out


def test_the_project_instance_prints_runs_at_info(data_dir):
    env = cli._dagster_env()
    home = Path(env["DAGSTER_HOME"])
    assert (home / "dagster.yaml").read_text() == (ROOT / "assets" / "dagster.yaml").read_text()
    with dg.DagsterInstance.from_config(str(home)) as instance:
        # The console logger of a run without logger config takes this level (Dagster: DEBUG).
        assert instance.python_log_level == "INFO"


def test_demo_help_describes_every_preset_from_its_fields(capsys):
    with pytest.raises(SystemExit):
        cli.main(["demo", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name, preset in PRESETS.items():
        assert f"{name}: {preset.n_estimators} trees of depth {preset.max_depth}" in text


def test_demo_vision_only_stops_at_the_roster(data, monkeypatch, capfd):
    monkeypatch.delenv("DAGSTER_HOME", raising=False)
    assert cli.main(["demo", "--vision-only", "--quiet"]) == 0
    out = capfd.readouterr().out
    # These 2 s drives are too short to be eligible; without the flag demo would say it skips the
    # evaluation for that reason, with it the evaluation is never considered.
    assert "driver_roster: 0 of 2 drivers eligible" in out and "evaluation" not in out
    warehouse = data / "warehouse"
    drivers = sorted(p.name for p in (data / "drives").iterdir())
    assert sorted(p.name for p in (warehouse / "features").iterdir()) == [f"driver={d}" for d in drivers]
    assert (warehouse / "driver_roster.parquet").is_file()
    assert not (warehouse / "loso_folds").exists() and not (warehouse / "gaze_report").exists()
