"""``demo`` and ``dev``: the asset graph through Dagster, and its UI, on the project's instance."""

import argparse
import os
import sys
from pathlib import Path

from gaze_pipeline.annotation_files import commands as coding
from gaze_pipeline.cli._common import (
    NONNEGATIVE_INT,
    POSITIVE_FLOAT,
    POSITIVE_INT,
    UsageError,
    _vision_arg,
    writable_folder,
)
from gaze_pipeline.features import DEFAULT_NORMALISATION, EYELIDS, NORMALISATIONS
from gaze_pipeline.learning import PRESETS
from gaze_pipeline.privacy import open_ui_warning

#: The project folder: workspace.yaml, and assets/ with its dagster.yaml.
ROOT = Path(__file__).resolve().parents[2]


def _dagster_env(scheme=None) -> dict[str, str]:
    """The environment for Dagster: a persistent, absolute DAGSTER_HOME (data/dagster_home unless set)
    holding the project's dagster.yaml; ``scheme`` (a command's ``--scheme``) replaces
    ``$GAZE_SCHEME`` for the Dagster processes."""
    import shutil

    from gaze_pipeline.scheme import SCHEME_VARIABLE, active_scheme
    from gaze_pipeline.vision.previews import preview_policy
    from gaze_pipeline.warehouse.drives import data_dir

    preview_policy()  # a policy that does not exist: one line here, not the code location's traceback
    if scheme is None and os.environ.get(SCHEME_VARIABLE):
        scheme = active_scheme()  # a GAZE_SCHEME file that does not read: one line here, too
    env = dict(os.environ)
    if scheme is not None:
        # Absolute: the Dagster processes run from the project folder.
        env[SCHEME_VARIABLE] = str(Path(scheme.path).resolve())
    # Resolved once, here: the Dagster processes run from the project folder, where a relative
    # GAZE_DATA_DIR would name another folder.
    env["GAZE_DATA_DIR"] = str(data_dir())
    home = Path(env.get("DAGSTER_HOME") or data_dir() / "dagster_home").resolve()
    writable_folder(home, "DAGSTER_HOME")
    home.mkdir(parents=True, exist_ok=True)
    project_yaml = ROOT / "assets" / "dagster.yaml"
    if not (home / "dagster.yaml").exists() and project_yaml.is_file():
        shutil.copy(project_yaml, home / "dagster.yaml")
    env["DAGSTER_HOME"] = str(home)
    return env


def cmd_demo(args: argparse.Namespace) -> int:
    import subprocess
    import time

    from gaze_pipeline.scheme import SCHEME_VARIABLE
    from gaze_pipeline.synth import render_population
    from gaze_pipeline.warehouse.drives import data_dir

    start = time.perf_counter()
    scheme = coding.scheme_of(args)  # --scheme, else $GAZE_SCHEME, else the paper's; checked first
    drives = data_dir() / "drives"
    for folder, what in ((data_dir(), "the data folder (GAZE_DATA_DIR)"), (drives, "its drives folder")):
        if folder.exists() and not folder.is_dir():
            raise UsageError(f"{folder}: {what} is a file; remove it or set GAZE_DATA_DIR to a folder")
    writable_folder(data_dir() / "warehouse", "the warehouse folder")
    env = _dagster_env(scheme if args.scheme else None)  # checked first
    env |= {"GAZE_PRESET": args.preset, "GAZE_EYELIDS": args.eyelids}
    if not drives.is_dir() or not any(p.is_dir() and not p.name.startswith(".") for p in drives.iterdir()):
        print(f"rendering {args.drivers} sample drives of {args.seconds:g} s into {drives}")
        render_population(
            args.drivers, args.seconds, args.seed, drives, progress=not args.quiet, scheme=scheme
        )
    else:
        print(f"using the drives already in {drives}")
    env["GAZE_NORMALISATION"] = args.normalisation
    env["GAZE_VISION"] = args.vision
    if env.get(SCHEME_VARIABLE):
        print(f"coding scheme {scheme.describe()} ({SCHEME_VARIABLE}={env[SCHEME_VARIABLE]})")
    print(f"materializing the asset graph on the Dagster instance in {env['DAGSTER_HOME']}")
    cmd = [sys.executable, "-m", "assets.demo", "--jobs", str(args.jobs)]
    cmd += ["--vision-only"] if args.vision_only else []
    status = subprocess.run(cmd, env=env, cwd=ROOT).returncode
    print(f"demo finished in {time.perf_counter() - start:.0f} s; browse the runs with: gaze-pipeline dev")
    return status


DEV_DESCRIPTION = """\
Start the Dagster UI on the project's persistent instance: DAGSTER_HOME is data/dagster_home
(unless set; GAZE_DATA_DIR moves data/), and `dagster dev -w workspace.yaml` runs with every other
argument passed on to it, for example

  gaze-pipeline dev -h 127.0.0.1 -p 3001    # -h is dagster dev's --host, not help

Runs print at INFO (python_logs in assets/dagster.yaml, which a new DAGSTER_HOME gets).
The options of dagster dev follow.
"""


def _dagster() -> str:
    # The dagster beside this interpreter, so an unactivated virtual environment works too.
    beside = Path(sys.executable).with_name("dagster")
    return str(beside) if beside.is_file() else "dagster"


def dev_command(extra: list[str]) -> list[str]:
    """The ``dagster dev`` command line that ``gaze-pipeline dev EXTRA...`` runs."""
    workspace = ROOT / "workspace.yaml"
    return [_dagster(), "dev", "-w", str(workspace), *extra]


def cmd_dev(args: argparse.Namespace) -> int:
    import subprocess

    if "--help" in args.extra:
        print(args.dev_help(), flush=True)
        return subprocess.run([_dagster(), "dev", "--help"]).returncode
    env = _dagster_env()
    if warning := open_ui_warning(args.extra):
        print(warning, file=sys.stderr, flush=True)
    print(f"DAGSTER_HOME={env['DAGSTER_HOME']}", flush=True)
    os.chdir(ROOT)
    command = dev_command(args.extra)
    os.execvpe(command[0], command, env)


def _preset_help() -> str:
    """Each preset of :data:`gaze_pipeline.learning.PRESETS` in a few words, from its own fields."""

    def words(preset) -> str:
        if preset.stop_se is None:
            repeats = f"{preset.repeats} repeats"
        elif preset.stop_spread is not None:
            repeats = (
                f"{preset.min_repeats}-{preset.repeats} repeats per feature set, until the forests' standard "
                f"error is {preset.stop_spread:g} of each table figure's spread between drivers"
            )
        else:
            repeats = (
                f"{preset.min_repeats}-{preset.repeats} repeats per feature set, until its mean accuracy's "
                f"standard error is below {100 * preset.stop_se:g} points"
            )
        return f"{preset.n_estimators} trees of depth {preset.max_depth}, {repeats}"

    return "; ".join(f"{name}: {words(preset)}" for name, preset in sorted(PRESETS.items()))


def _add_demo(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="render sample drives if data/drives is empty, then materialize the whole asset graph",
        description="On a fresh install: render sample drives into data/drives (unless drives are there), "
        "then materialize every asset through Dagster on the persistent instance in data/dagster_home, so "
        "`gaze-pipeline dev` shows the runs afterwards. GAZE_DATA_DIR moves data/ elsewhere.",
    )
    p.add_argument("--drivers", type=POSITIVE_INT, default=6, help="sample drivers to render (default 6)")
    p.add_argument(
        "--seconds", type=POSITIVE_FLOAT, default=60.0, help="length of each sample drive (default 60)"
    )
    p.add_argument("--seed", type=NONNEGATIVE_INT, default=0, help="sample population seed (default 0)")
    p.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default="quick",
        help=f"evaluation preset: {_preset_help()}",
    )
    p.add_argument(
        "--eyelids",
        choices=EYELIDS,
        default="head",
        help="which pose the eye-contour landmarks 36-47 count toward: head (the paper; head pose is all "
        "68 landmarks) or eye (head pose is the 56 others, so the lids' following of the eyes counts "
        "as eye pose)",
    )
    p.add_argument(
        "--normalisation",
        choices=NORMALISATIONS,
        default=DEFAULT_NORMALISATION,
        help="how features are made comparable across drivers: driver_median (the default, beyond the paper: "
        "each feature minus the driver's median over its drive) or paper (the paper's box normalisation, "
        "exactly)",
    )
    _vision_arg(p)
    coding.add_scheme_arg(
        p,
        "the coding scheme of the whole run, set for the code location as GAZE_SCHEME: the sample drives' "
        "labels, the regions the forests learn, the report's (default: $GAZE_SCHEME, else the paper's)",
    )
    p.add_argument("--jobs", type=POSITIVE_INT, default=2, help="drivers processed at once (default 2)")
    p.add_argument(
        "--vision-only",
        action="store_true",
        help="stop after the vision pass, the features and the roster: no forests, decisions or report "
        "(to look at the vision on new drives, or for a benchmark that runs its own evaluation)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_demo)


def _add_dev(sub) -> None:
    # No -h/--help of its own: -h is dagster dev's --host, and --help shows dagster dev's options too.
    p = sub.add_parser(
        "dev",
        add_help=False,
        help="start the Dagster UI on the project's persistent instance; dagster dev's options pass "
        "through (gaze-pipeline dev --help lists them)",
        usage="gaze-pipeline dev [DAGSTER DEV OPTIONS]",
        description=DEV_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.set_defaults(func=cmd_dev, dev_help=p.format_help)
