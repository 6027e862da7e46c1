"""The table_stop table across workers (issue 48): Celery's overhead per task measured here, then
the makespan of the record's table on 4, 8 and 16 workers of this machine's size.

``--measure`` starts Debian's ``redis-server`` on loopback in a temporary folder and two Celery
workers (``celery -A dagster_celery.app worker --concurrency 1``, as ``tests/test_celery.py``), and
runs Dagster jobs of N independent no-op steps on Dagster's ``celery_executor`` for each N of
``--steps``: each step is one Celery task, so the run's wall time grows by the overhead of a task
over the workers, and the slope of wall time against N times the workers is the overhead per task
(the intercept: a run's own start and end). Then the record (``--record``; the paper-size record
of docs/results/paper-size/) is scheduled on 4, 8 and 16 workers, each growing one forest at a time
in the fold's recorded seconds per forest (one worker = a machine like the one the record was
grown on, its 2 cores on the forest), plus the overhead per task:

- ``fold``: a fold is one task (its repeats one after another, as ``loso_folds`` runs them), folds
  in the record's order;
- ``repeat``: a forest is one task. A set's first ``min_repeats`` repeats do not wait on the rule
  (it never stops a set before them), so each fold's 2 x 5 go out at once; after that, one repeat
  per set still going, and the rule decides when it is back;
- ``batch``: as ``repeat``, but after the first 5 a set sends out as many repeats as its standard
  error says it lacks (n (se / bound)^2 - n, at least 1): one round trip where ``repeat`` makes
  many. A batch is not cut short, so a set may end a few repeats past where the rule would stop it
  one at a time: each set's repeats stay a prefix of the record's, and its precision only gains.

In every schedule the rule sees the folds that have ended by the time it decides (fewer than when
folds run one at a time), so the forests it grows differ from the sequential replay's: the script
gives each schedule's forests and the largest difference of a headline figure from the full record.

    python benchmarks/scale_out.py --measure --record docs/results/paper-size
    python benchmarks/scale_out.py --record docs/results/paper-size --overhead 0.5   # no broker
"""

import argparse
import heapq
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import dagster as dg
import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stopping_replay import FIGURES, SETS, Record, figures, replay  # noqa: E402

from gaze_pipeline.learning import (  # noqa: E402
    PRESETS,
    driver_means,
    fold_bounds,
    projected_repeats,
    stopped_sets,
)

ROOT = Path(__file__).resolve().parents[1]
WORKERS = (4, 8, 16)
SCHEDULES = ("fold", "repeat", "batch")


# -- the overhead of a Celery task ------------------------------------------------------------------


@dg.op
def no_op() -> None:
    """A step that does nothing: its wall time is all overhead."""


def no_op_job(steps: int) -> dg.JobDefinition:
    from dagster_celery import celery_executor

    @dg.job(name=f"no_ops_{steps}", executor_def=celery_executor)
    def job():
        for k in range(steps):
            no_op.alias(f"step_{k}")()

    return job


def _no_op_job_2():
    return no_op_job(2)


def _no_op_job_8():
    return no_op_job(8)


def _no_op_job_24():
    return no_op_job(24)


JOBS = {2: _no_op_job_2, 8: _no_op_job_8, 24: _no_op_job_24}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(check, seconds: float, what: str) -> None:
    deadline = time.monotonic() + seconds
    while not check():
        if time.monotonic() > deadline:
            raise RuntimeError(f"{what} did not start within {seconds:.0f} s")
        time.sleep(0.2)


def _redis_up(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), 0.5) as s:
            s.sendall(b"PING\r\n")
            return s.recv(16).startswith(b"+PONG")
    except OSError:
        return False


def _stop(process: subprocess.Popen) -> None:
    """Stop a process started in its own session (group): SIGTERM, then SIGKILL after 20 s."""
    if process.poll() is not None:
        return
    os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(20)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()


def measure_overhead(steps: list[int], runs: int, workers: int = 2) -> pd.DataFrame:
    """Wall seconds of ``runs`` Dagster runs of N no-op steps on ``workers`` Celery workers and a real
    Redis, per N of ``steps``: one row per run."""
    redis = shutil.which("redis-server")
    if redis is None:
        raise RuntimeError("redis-server is not installed (apt-get install redis-server)")
    tmp = Path(tempfile.mkdtemp(prefix="scale-out-"))
    port = _free_port()
    url = f"redis://127.0.0.1:{port}"
    server = [redis, "--port", str(port), "--bind", "127.0.0.1", "--dir", str(tmp), "--save", "",
              "--appendonly", "no"]  # fmt: skip
    procs = [subprocess.Popen(server, stdout=subprocess.DEVNULL, start_new_session=True)]
    rows = []
    try:
        _wait_for(lambda: _redis_up(port), 20, "redis-server")
        (tmp / "dagster_celery_config.py").write_text(f"broker_url = '{url}/0'\nresult_backend = '{url}/1'\n")
        env = os.environ | {"PYTHONPATH": os.pathsep.join([str(tmp), str(ROOT / "benchmarks"), str(ROOT)])}
        logs = [tmp / f"worker{i}.log" for i in range(workers)]
        for i, log in enumerate(logs):
            worker = [sys.executable, "-m", "celery", "-A", "dagster_celery.app", "worker",
                      "--prefetch-multiplier=1", "-Q", "dagster", "-n", f"w{i}@%h", "--concurrency", "1",
                      "--pool", "prefork", "--loglevel", "INFO", "--logfile", str(log)]  # fmt: skip
            procs.append(subprocess.Popen(worker, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, start_new_session=True))  # fmt: skip
        _wait_for(
            lambda: all(log.is_file() and "ready." in log.read_text() for log in logs), 120, "celery workers"
        )
        config = {"execution": {"config": {"broker": f"{url}/0", "backend": f"{url}/1"}},
                  "loggers": {"console": {"config": {"log_level": "WARNING"}}}}  # fmt: skip
        home = tmp / "dagster_home"
        home.mkdir()
        with dg.instance_for_test(temp_dir=str(home)) as instance:
            for n in [steps[0]] + steps * runs:  # the first run warms the workers: not counted
                start = time.perf_counter()
                with dg.execute_job(dg.reconstructable(JOBS[n]), instance, run_config=config) as result:
                    if not result.success:
                        raise RuntimeError(
                            f"the {n}-step run failed: " + " | ".join(log.read_text()[-1500:] for log in logs)
                        )
                rows.append({"steps": n, "seconds": time.perf_counter() - start})
        rows = rows[1:]
    finally:
        for p in procs[::-1]:
            _stop(p)
        shutil.rmtree(tmp, ignore_errors=True)
    return pd.DataFrame(rows)


def overhead_per_task(runs: pd.DataFrame, workers: int = 2) -> tuple[float, float]:
    """The least-squares slope of a run's wall seconds against its steps, times the workers (seconds
    of a worker per task), and the intercept (a run's own seconds)."""
    slope, intercept = np.polyfit(runs.steps.to_numpy(float), runs.seconds.to_numpy(float), 1)
    return float(slope * workers), float(intercept)


# -- the makespan of the table ----------------------------------------------------------------------


def needed(rows: list[dict], fs: str, bounds: dict, repeats: int) -> int:
    """Repeats a set still lacks by its standard errors (:func:`projected_repeats`, a score not yet
    defined counting one more), at least 1, at most ``repeats - n``."""
    n = sum(r["features"] == fs for r in rows)
    return min(max(projected_repeats(rows, fs, bounds, repeats, unknown=n + 1) - n, 1), repeats - n)


def schedule(record: Record, preset, workers: int, overhead: float, how: str):
    """The table grown on ``workers`` workers, event by event: each forest takes its fold's recorded
    seconds plus ``overhead`` (once per task); the rule decides with the folds ended so far.

    Returns
    -------
    (makespan_s, rows, worker_s) : float, DataFrame, float
    """
    drivers = sorted(record.rows.driver.unique())
    recorded = {(d, fs): g.sort_values("repeat").to_dict("records")
                for (d, fs), g in record.rows.groupby(["driver", "features"])}  # fmt: skip
    seconds = record.forest_seconds.to_dict()
    grown = {d: [] for d in drivers}
    in_flight = dict.fromkeys(drivers, 0)
    ended: list[str] = []
    queue: list[tuple] = []  # ready tasks: (fold order, driver, [(set, repeat), ...])
    busy: list[tuple[float, int, str, list]] = []  # (ends at, tie, driver, forests)
    free, now, tie, worker_s = workers, 0.0, 0, 0.0
    order = {d: k for k, d in enumerate(drivers)}

    def ended_means():
        return driver_means([r for d in ended for r in grown[d]]) if ended else None

    def next_tasks(d: str) -> list[list[tuple[str, int]]]:
        """The tasks fold ``d`` sends out now (nothing in flight): each a list of forests."""
        rows = grown[d]
        count = {fs: sum(r["features"] == fs for r in rows) for fs in SETS}
        if how == "fold":
            if rows:
                return []
            # One task: the fold grown alone, its rule seeing the folds ended when it starts.
            return [[("fold", 0)]]
        first = [(fs, k) for fs in SETS for k in range(count[fs], preset.min_repeats)]
        if first:
            return [[f] for f in first]
        others = ended_means()
        stopped = stopped_sets(preset, rows, others)
        going = [
            fs for fs in SETS if fs not in stopped and count[fs] < min(preset.repeats, len(recorded[(d, fs)]))
        ]
        if how == "repeat":
            return [[(fs, count[fs])] for fs in going]
        bounds = fold_bounds(rows, others, preset.stop_spread, preset.min_folds, preset.stop_se)
        tasks = []
        for fs in going:
            k = min(needed(rows, fs, bounds, preset.repeats), len(recorded[(d, fs)]) - count[fs])
            tasks += [[(fs, count[fs] + j)] for j in range(k)]
        return tasks

    def fold_alone(d: str) -> list[dict]:
        """Fold ``d`` grown in one task as loso_fold grows it (the rule seeing the folds ended)."""
        rows, _, _ = replay(record.subset([d]), preset, [d], before=[r for e in ended for r in grown[e]])
        return rows.to_dict("records")

    def submit(d: str) -> None:
        for task in next_tasks(d):
            heapq.heappush(queue, (order[d], tie_next(), d, task))
            in_flight[d] += 1
        if in_flight[d] == 0:
            ended.append(d)

    def tie_next() -> int:
        nonlocal tie
        tie += 1
        return tie

    for d in drivers:
        submit(d)
    while queue or busy:
        while free and queue:
            _, _, d, task = heapq.heappop(queue)
            if task == [("fold", 0)]:
                forests = fold_alone(d)
            else:
                forests = [recorded[(d, fs)][k] | {"repeat": k} for fs, k in task]
            took = len(forests) * seconds[d] + overhead
            worker_s += took
            heapq.heappush(busy, (now + took, tie_next(), d, forests))
            free -= 1
        now, _, d, forests = heapq.heappop(busy)
        free += 1
        grown[d] += forests
        in_flight[d] -= 1
        if in_flight[d] == 0 and d not in ended:
            if how == "fold":
                ended.append(d)
            else:
                submit(d)
    rows = pd.DataFrame([r for d in drivers for r in grown[d]])
    return now, rows, worker_s


def makespan_table(record: Record, preset, overhead: float) -> pd.DataFrame:
    full = figures(record.rows, record.owl)
    out = []
    for how in SCHEDULES:
        for w in WORKERS:
            span, rows, worker_s = schedule(record, preset, w, overhead, how)
            mine = figures(rows, record.owl)
            points = max(abs(mine[n] - full[n]) for n, _, f in FIGURES if f == 100)
            r = max(abs(mine[n] - full[n]) for n, _, f in FIGURES if f == 1)
            out.append({"schedule": how, "workers": w, "makespan_h": span / 3600, "forests": len(rows),
                        "worker_h": worker_s / 3600, "largest difference, points": points,
                        "largest difference, r": r})  # fmt: skip
    return pd.DataFrame(out)


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--record", type=Path, required=True, help="folder of a record (identities.py --record)"
    )
    parser.add_argument(
        "--measure", action="store_true", help="measure the overhead per task on a real broker"
    )
    parser.add_argument("--overhead", type=float, help="seconds per task, if not measured")
    parser.add_argument("--steps", default="2,8,24", help="steps per measuring run (default 2,8,24)")
    parser.add_argument("--runs", type=int, default=3, help="runs per step count (default 3)")
    parser.add_argument("--preset", default="table_stop", help="the rule (default table_stop)")
    args = parser.parse_args()
    if not args.measure and args.overhead is None:
        parser.error("give --measure or --overhead")
    overhead = args.overhead
    if args.measure:
        steps = [int(s) for s in args.steps.split(",")]
        if unknown := set(steps) - set(JOBS):
            parser.error(f"--steps: one of {sorted(JOBS)} each, not {sorted(unknown)}")
        runs = measure_overhead(steps, args.runs)
        overhead, intercept = overhead_per_task(runs)
        per = runs.groupby("steps").seconds.agg(["median", "min", "max"])
        print(
            f"Dagster runs of N no-op steps on 2 Celery workers, Redis on loopback ({args.runs} runs each):\n"
        )
        print(per.to_markdown(floatfmt=".2f"))
        print(f"\noverhead per task: {overhead:.2f} s of a worker (slope x 2 workers); a run's own: "
              f"{intercept:.2f} s\n")  # fmt: skip
    record = Record.read(args.record)
    table = makespan_table(record, PRESETS[args.preset], overhead)
    print(f"{args.preset} on workers of this size, {overhead:.2f} s per task, forests at the record's "
          "seconds:\n")  # fmt: skip
    print(table.to_markdown(index=False, floatfmt=".2f"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
