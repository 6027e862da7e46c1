"""A content hash of every table in a warehouse: its columns, their types and its values, not the
file's bytes (Parquet metadata such as the writer's version may differ). Two warehouses materialized
from the same drives before and after a change that should change no output print the same lines.

    python benchmarks/warehouse_hash.py WAREHOUSE [> before.txt]
    GAZE_DATA_DIR=$PWD/before gaze-pipeline demo --quiet
    python benchmarks/warehouse_hash.py before/warehouse > before.txt

Prints one line per Parquet file, sorted by path: the path under WAREHOUSE, its row count and the
first 16 hex digits of the SHA-1 of its columns, dtypes and row hashes.
"""

import argparse
import hashlib
import sys
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq


def table_hash(path: Path) -> tuple[int, str]:
    """Row count and content hash of one Parquet file."""
    df = pq.read_table(path).to_pandas()
    digest = hashlib.sha1()
    digest.update(str(list(df.columns)).encode())
    digest.update(str([str(t) for t in df.dtypes]).encode())
    digest.update(pd.util.hash_pandas_object(df, index=False).to_numpy().tobytes())
    return len(df), digest.hexdigest()[:16]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "warehouse", type=Path, help="a warehouse folder (data/warehouse, or GAZE_DATA_DIR's)"
    )
    args = parser.parse_args(argv)
    if not args.warehouse.is_dir():
        parser.error(f"{args.warehouse}: no such folder")
    files = sorted(args.warehouse.rglob("*.parquet"))
    if not files:
        parser.error(f"{args.warehouse}: no Parquet file under it; materialize the assets first")
    for path in files:
        rows, digest = table_hash(path)
        print(path.relative_to(args.warehouse), rows, digest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
