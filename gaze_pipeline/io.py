"""Parquet files written so a crash never leaves a truncated file behind, and the warehouse's
per-driver tables read back."""

import os
import tempfile
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq


def write_parquet_atomic(df: pd.DataFrame, path: str | Path, schema: pa.Schema | None = None) -> Path:
    """Write ``df`` to ``path`` through a temporary file in the same folder and a rename.

    A reader sees either the previous complete file or the new complete file, never a partial one;
    if writing fails, the temporary file is removed and the previous file is untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pandas(df, schema=schema, preserve_index=False)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_partitions(warehouse: str | Path, table: str, drivers: list[str] | None = None) -> pd.DataFrame:
    """Every driver's ``<warehouse>/<table>/driver=<id>/data.parquet`` (or only ``drivers``'), in
    driver order, with the hive ``driver`` column; empty (columns ``driver``, ``region``) when none."""
    files = sorted(Path(warehouse, table).glob("driver=*/data.parquet"))
    if drivers is not None:
        keep = set(drivers)
        files = [f for f in files if f.parent.name.split("=", 1)[1] in keep]
    frames = [pd.read_parquet(f).assign(driver=f.parent.name.split("=", 1)[1]) for f in files]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["driver", "region"])
