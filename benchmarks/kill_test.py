"""SIGKILL at random points of ``gaze-pipeline extract --out`` and of a ``process_driver`` run, and
two concurrent runs of one partition: afterwards a drive's tables must be all old or all new
(issue 13).

Old and new differ in their glances (so in their content hash and set id). After each kill the
tables are classified from their stamps, first raw (as left on disk) and then as every reader of
gaze-pipeline sees them (after :func:`gaze_pipeline.warehouse.recover` finishes or undoes a set a killed
writer left). In the warehouse, a run killed between its vision step and its features step leaves
the new vision tables and no features (the old features went with the old set): "new, features
pending", never old features beside new vision tables.

    python benchmarks/kill_test.py [--kills 20] [--seed 0]
"""

import argparse
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from gaze_pipeline.warehouse import SET_TABLES, partition_file, read_stamp, recover

ROOT = Path(__file__).resolve().parents[1]
RUN = """
import sys, dagster as dg
from assets.definitions import defs
method = sys.argv[2]
config = {"ops": {"vision_tables": {"config": {"pupil_method": method}}}} if method != "default" else None
job = defs.resolve_job_def("process_driver")
r = job.execute_in_process(partition_key=sys.argv[1], instance=dg.DagsterInstance.get(), run_config=config,
                           raise_on_error=False)
sys.exit(0 if r.success else 1)
"""


def classify(stamps: dict[str, dict | None], old: str, new: str) -> str:
    sets = {t: (s or {}).get("set") for t, s in stamps.items()}
    present = {t: v for t, v in sets.items() if v is not None}
    values = set(present.values())
    if values == {old} and len(present) == 4:
        return "all old"
    if values == {new} and len(present) == 4:
        return "all new"
    if values == {new} and set(present) == {"landmarks", "pupils", "pruning_flags"}:
        return "new, features pending"
    return "MIXED " + ", ".join(f"{t}={v}" for t, v in sets.items())


def kill_at(cmd, delay, env, cwd=None):
    """Run ``cmd``; SIGKILL its process group after ``delay`` s. Returns (how, seconds it ran)."""
    start = time.perf_counter()
    proc = subprocess.Popen(
        cmd, env=env, cwd=cwd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        proc.wait(timeout=delay)
        return "finished", time.perf_counter() - start
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return "killed", delay


class Delays:
    """Kill points until ``n`` runs were really killed: half spread over the whole run, half over its
    last sixth (where the tables are written); the run's length follows the runs that finished."""

    def __init__(self, n: int, full: float, rng: random.Random):
        self.n, self.full, self.rng, self.killed, self.i = n, full, rng, 0, 0

    def __iter__(self):
        while self.killed < self.n and self.i < 4 * self.n:
            self.i += 1
            low = 0 if self.i % 2 else 0.85 * self.full
            yield self.i, self.rng.uniform(low, self.full)

    def record(self, how: str, seconds: float) -> None:
        if how == "killed":
            self.killed += 1
        else:
            self.full = 0.5 * self.full + 0.5 * seconds


def extract_kills(tmp: Path, drive: Path, n: int, rng: random.Random) -> Counter:
    env = dict(os.environ)
    glances_new = tmp / "glances_new.csv"
    text = (drive / "glances.csv").read_text()
    glances_new.write_text(text.replace("road", "other", 1))
    old_dir = tmp / "extract_old"
    base = [sys.executable, "-m", "gaze_pipeline.cli", "extract", str(drive / "video.mp4"), "--quiet"]
    subprocess.run(
        base + ["--out", str(old_dir), "--glances", str(drive / "glances.csv")], check=True, env=env
    )
    probe = tmp / "extract_probe"
    start = time.perf_counter()
    subprocess.run(base + ["--out", str(probe), "--glances", str(glances_new)], check=True, env=env)
    full = time.perf_counter() - start
    old = read_stamp(old_dir / "pruning_flags.parquet")["set"]
    new = read_stamp(probe / "pruning_flags.parquet")["set"]
    print(f"extract --out: a full run takes {full:.1f} s; old set {old}, new set {new}")
    counts = Counter()
    points = Delays(n, full, rng)
    for i, delay in points:
        out = tmp / "extract_out"
        shutil.rmtree(out, ignore_errors=True)
        shutil.copytree(old_dir, out)
        how, ran = kill_at(base + ["--out", str(out), "--glances", str(glances_new)], delay, env)
        points.record(how, ran)
        raw = classify(_folder_stamps(out), old, new)
        recover(out, "tables")
        seen = classify(_folder_stamps(out), old, new)
        counts[f"{how}: {seen}"] += 1
        if raw != seen:
            counts[f"  (raw on disk before recovery: {raw})"] += 1
        print(f"  extract try {i:2d}, kill at {delay:5.2f} s: {how}, {seen}", flush=True)
    return counts


def _folder_stamps(out: Path) -> dict:
    return {t: _stamp(out / f"{t}.parquet") for t in SET_TABLES}


def _stamp(path: Path):
    return read_stamp(path) if path.is_file() else None


def _warehouse_stamps(warehouse: Path, driver: str) -> dict:
    return {t: _stamp(partition_file(warehouse, t, driver)) for t in SET_TABLES}


def run_kills(tmp: Path, n: int, rng: random.Random) -> tuple[Counter, Counter]:
    env = dict(os.environ) | {"GAZE_DATA_DIR": str(tmp / "data"), "DAGSTER_HOME": str(tmp / "home")}
    (tmp / "home").mkdir()
    (tmp / "home" / "dagster.yaml").write_text("telemetry:\n  enabled: false\n")
    subprocess.run(
        [sys.executable, "-c", "import dagster as dg; dg.DagsterInstance.get().add_dynamic_partitions("
         "'drivers', ['d001'])"], env=env, check=True, cwd=ROOT,
    )  # fmt: skip
    cmd = [sys.executable, "-c", RUN, "d001", "default"]
    warehouse = tmp / "data" / "warehouse"
    quiet = {
        "check": True,
        "env": env,
        "cwd": ROOT,
        "stdout": subprocess.DEVNULL,
        "stderr": subprocess.DEVNULL,
    }
    subprocess.run(cmd, **quiet)
    old = _warehouse_stamps(warehouse, "d001")["pruning_flags"]["set"]
    saved = tmp / "warehouse_old"
    shutil.copytree(warehouse, saved)
    glances = tmp / "data" / "drives" / "d001" / "glances.csv"
    glances.write_text(glances.read_text().replace("road", "other", 1))
    start = time.perf_counter()
    subprocess.run(cmd, **quiet)
    full = time.perf_counter() - start
    new = _warehouse_stamps(warehouse, "d001")["pruning_flags"]["set"]
    print(f"process_driver: a full run takes {full:.1f} s; old set {old}, new set {new}")
    counts = Counter()
    points = Delays(n, full, rng)
    for i, delay in points:
        shutil.rmtree(warehouse)
        shutil.copytree(saved, warehouse)
        how, ran = kill_at(cmd, delay, env, ROOT)
        points.record(how, ran)
        raw = classify(_warehouse_stamps(warehouse, "d001"), old, new)
        recover(warehouse / ".txn")
        seen = classify(_warehouse_stamps(warehouse, "d001"), old, new)
        counts[f"{how}: {seen}"] += 1
        if raw != seen:
            counts[f"  (raw on disk before recovery: {raw})"] += 1
        print(f"  run try {i:2d}, kill at {delay:5.2f} s: {how}, {seen}", flush=True)

    # Two concurrent runs of the partition with different pupil methods (two different sets).
    concurrent = Counter()
    for i in range(3):
        procs = [
            subprocess.Popen([sys.executable, "-c", RUN, "d001", m], env=env, cwd=ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for m in (("default", "cdf") if i % 2 == 0 else ("cdf", "default"))
        ]  # fmt: skip
        codes = [p.wait() for p in procs]
        stamps = _warehouse_stamps(warehouse, "d001")
        sets = {s["set"] if s else None for s in stamps.values()}
        verdict = "one set" if len(sets) == 1 and None not in sets else f"TORN {sets}"
        concurrent[f"{verdict} (exit codes {codes})"] += 1
        print(f"  concurrent pair {i + 1}: exit codes {codes}, {verdict}", flush=True)
    return counts, concurrent


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory(prefix="kill-test-") as tmp:
        tmp = Path(tmp)
        subprocess.run(
            [sys.executable, "-m", "gaze_pipeline.cli", "synth", "--drivers", "1", "--seconds", "3",
             "--out", str(tmp / "data" / "drives"), "--quiet", "--seed", "5"], check=True,
        )  # fmt: skip
        drive = tmp / "data" / "drives" / "d001"
        extract = extract_kills(tmp, drive, args.kills, rng)
        runs, concurrent = run_kills(tmp, args.kills, rng)
    bad = 0
    for title, counts in (("extract --out", extract), ("process_driver", runs), ("concurrent", concurrent)):
        print(f"{title}:")
        for k, v in sorted(counts.items()):
            print(f"  {v:3d}  {k}")
            bad += v if ("MIXED" in k or "TORN" in k) and not k.startswith("  (raw") else 0
    n_extract = sum(v for k, v in extract.items() if k.startswith("killed"))
    n_runs = sum(v for k, v in runs.items() if k.startswith("killed"))
    print(f"SIGKILLs: extract {n_extract}, process_driver {n_runs}; mixed or torn after recovery: {bad}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
