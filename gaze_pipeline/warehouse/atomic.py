"""Files written so a crash never leaves a truncated one behind: a temporary file beside the
target, then a rename."""

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from gaze_pipeline.warehouse.stamps import STAMP_KEY

__all__ = ["row_count", "to_arrow", "write_atomic", "write_parquet_atomic"]


def write_atomic(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Make ``path`` with ``write(tmp)``, which writes a temporary file in the same folder, then a rename.

    A reader sees either the previous complete file or the new complete file, never a partial one;
    if ``write`` fails, the temporary file is removed and the previous file is untouched. The
    temporary file is hidden (``.<name>.<random>.tmp``), so hive readers never list it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_parquet_atomic(
    df: pd.DataFrame | pa.Table, path: str | Path, schema: pa.Schema | None = None, stamp: dict | None = None
) -> Path:
    """Write ``df`` to ``path`` as Parquet through :func:`write_atomic`."""
    table = to_arrow(df, schema, stamp)
    return write_atomic(path, lambda tmp: pq.write_table(table, tmp))


def row_count(path: str | Path) -> int:
    """The rows of a Parquet file, from its footer (nothing else is read)."""
    return pq.ParquetFile(path).metadata.num_rows


def to_arrow(df: pd.DataFrame | pa.Table, schema: pa.Schema | None, stamp: dict | None) -> pa.Table:
    table = df if isinstance(df, pa.Table) else pa.Table.from_pandas(df, schema=schema, preserve_index=False)
    if stamp is not None:
        meta = dict(table.schema.metadata or {})
        meta[STAMP_KEY] = json.dumps(stamp, sort_keys=True).encode()
        table = table.replace_schema_metadata(meta)
    return table
