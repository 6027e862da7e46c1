"""What the benchmarks share, through the library's public API: a warehouse's eligible drivers and
features, leave-one-driver-out means per driver and their summary, a child process whose peak memory
is its own, and the stopping rule's constants from the ``paper_stop`` preset.

A script in ``benchmarks/`` imports it as ``from _common import ...``: Python puts the script's
folder first on ``sys.path``.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd

from gaze_pipeline.learning import PRESETS, loso_fold
from gaze_pipeline.warehouse import eligible_drivers

__all__ = [
    "MIN_REPEATS",
    "REPEATS",
    "STOP_SE",
    "driver_summary",
    "loso_means",
    "peak_mb",
    "run_child",
    "run_children",
    "warehouse_eligible",
    "warehouse_features",
]

#: The stopping rule's bound on a feature set's standard error, its least and most repeats: the
#: ``paper_stop`` preset's.
STOP_SE = PRESETS["paper_stop"].stop_se
MIN_REPEATS = PRESETS["paper_stop"].min_repeats
REPEATS = PRESETS["paper_stop"].repeats


def warehouse_eligible(warehouse: Path) -> list[str]:
    """The drivers ``driver_roster`` marks eligible in a materialized warehouse, sorted."""
    return eligible_drivers(pd.read_parquet(Path(warehouse) / "driver_roster.parquet"))


def warehouse_features(warehouse: Path) -> pd.DataFrame:
    """Every driver's ``features`` with a ``driver`` column, read from the hive folders directly, so
    a benchmark reads any warehouse, whichever version wrote it."""
    return pd.concat(
        [pd.read_parquet(p).assign(driver=p.parent.name.removeprefix("driver="))
         for p in sorted((Path(warehouse) / "features").glob("driver=*/data.parquet"))],
        ignore_index=True,
    )  # fmt: skip


def loso_means(features, eligible, preset, frames_total, feature_sets=None) -> pd.DataFrame:
    """Leave-one-driver-out over ``eligible``: per driver and feature set, the means over the repeats
    of every-decision accuracy (``accuracy_all``), kept accuracy and kept share. ``frames_total``
    maps each driver to its video's frames."""
    rows = []
    for driver in eligible:
        r = loso_fold(
            features, driver, eligible, preset, int(frames_total[driver]), feature_sets=feature_sets
        )
        means = r.groupby("features")[["accuracy_all", "accuracy", "kept_share"]].mean().reset_index()
        rows.append(means.assign(driver=driver))
    return pd.concat(rows, ignore_index=True)


def driver_summary(table: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """:func:`loso_means` rows summarised over drivers per ``keys``: every-decision mean, sd and
    minimum, mean kept accuracy and kept share."""
    return table.groupby(keys, sort=False).agg(
        every_decision=("accuracy_all", "mean"), every_sd=("accuracy_all", "std"),
        every_min=("accuracy_all", "min"), kept_accuracy=("accuracy", "mean"),
        kept_share=("kept_share", "mean"),
    )  # fmt: skip


def peak_mb(field: str = "VmHWM") -> float:
    """This process's peak resident memory since it started, MB (Linux ``VmHWM``; ``ru_maxrss``
    would carry a parent's peak across exec), or with ``"VmRSS"`` its present one."""
    return int(re.search(rf"{field}:\s+(\d+)", Path("/proc/self/status").read_text()).group(1)) / 1024


def run_child(script: str, spec: dict) -> dict:
    """Run ``script --child SPEC`` in a fresh process, so its peak memory is its own; the JSON of its
    last line of output. RuntimeError with the end of its stderr if it fails."""
    (out,) = run_children(script, [spec])
    return out


def run_children(script: str, specs: list[dict]) -> list[dict]:
    """:func:`run_child` of every spec, all started together (to measure them sharing the machine)."""
    procs = [
        subprocess.Popen(
            [sys.executable, script, "--child", json.dumps(spec)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for spec in specs
    ]
    outs = []
    for proc in procs:
        stdout, stderr = proc.communicate()
        if proc.returncode:
            raise RuntimeError(stderr[-3000:])
        outs.append(json.loads(stdout.strip().splitlines()[-1]))
    return outs
