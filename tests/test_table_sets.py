"""A drive's tables as one set: a writer killed at any point of the commit, or two writers at once,
leave all old or all new tables for every reader."""

import signal
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pytest

from gaze_pipeline import warehouse

NAMES = ("landmarks", "pupils", "pruning_flags", "features")


def _set(folder: Path, tag: str) -> dict[Path, pa.Table]:
    return {
        folder / f"{n}.parquet": warehouse.to_arrow(
            pd.DataFrame({"frame": range(50)}), None, {"set": tag, "table": n}
        )
        for n in NAMES
    }


def _sets(folder: Path) -> set[str]:
    return {warehouse.read_stamp(folder / f"{n}.parquet")["set"] for n in NAMES}


DIE = """
import os, signal, sys
from pathlib import Path
import pandas as pd
from gaze_pipeline import warehouse
folder, where = Path(sys.argv[1]), sys.argv[2]
real_replace, real_write = os.replace, warehouse.table_sets.pq.write_table
count = {"replace": 0, "write": 0}
def replace(a, b):
    if str(a).endswith(".tmp") and ".parquet." in str(a):
        count["replace"] += 1
        if where == "between renames" and count["replace"] == 2:
            os.kill(os.getpid(), signal.SIGKILL)
    return real_replace(a, b)
def write(table, f, **kw):
    count["write"] += 1
    if where == "while writing" and count["write"] == 3:
        real_write(table.slice(0, 5), f, **kw)
        os.kill(os.getpid(), signal.SIGKILL)
    return real_write(table, f, **kw)
os.replace, warehouse.table_sets.pq.write_table = replace, write
frame = pd.DataFrame({"frame": range(50)})
tables = {folder / f"{n}.parquet": warehouse.to_arrow(frame, None, {"set": "new", "table": n})
          for n in ("landmarks", "pupils", "pruning_flags", "features")}
warehouse.write_set(tables, txn_dir=folder, name="tables")
"""


@pytest.mark.parametrize("where, after", [("while writing", "old"), ("between renames", "new")])
def test_writer_killed_mid_set_leaves_one_set(where, after, tmp_path):
    warehouse.write_set(_set(tmp_path, "old"), txn_dir=tmp_path, name="tables")
    proc = subprocess.run([sys.executable, "-c", DIE, str(tmp_path), where])
    assert proc.returncode == -signal.SIGKILL
    if where == "between renames":
        assert _sets(tmp_path) == {"old", "new"}  # on disk, the journal says how to finish ...
    warehouse.recover(tmp_path, "tables")  # ... which every reader and writer does first
    assert _sets(tmp_path) == {after}
    assert not list(tmp_path.glob(".*.tmp")) and not list(tmp_path.glob(".*.txn"))


def _writer(folder: str, tag: str) -> None:
    for _ in range(15):
        warehouse.write_set(_set(Path(folder), tag), txn_dir=folder, name="tables")


def test_concurrent_writers_never_tear_a_set(tmp_path):
    warehouse.write_set(_set(tmp_path, "a"), txn_dir=tmp_path, name="tables")
    seen = []
    with ProcessPoolExecutor(2) as pool:
        futures = [pool.submit(_writer, str(tmp_path), tag) for tag in ("a", "b")]
        while not all(f.done() for f in futures):
            with warehouse.reading(tmp_path, "tables"):  # as every reader of a set does
                seen.append(_sets(tmp_path))
        for f in futures:
            f.result()
    assert all(len(s) == 1 for s in seen) and len(_sets(tmp_path)) == 1
