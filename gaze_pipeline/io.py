"""Parquet files written so a crash never leaves a truncated file behind, a drive's tables replaced
as one set, and the warehouse's per-driver tables read back.

One set
    :func:`write_set` replaces several files as one unit. Under a lock per set, every new file is
    written beside its final path as a hidden temporary file, then a journal records the commit,
    then the files are renamed into place and the journal removed. A writer killed before the
    commit leaves the old set (its temporary files are removed by the next writer or reader); a
    writer killed after it leaves a committed journal that the next writer or reader rolls
    forward (:func:`recover`) before it looks at the files. So every reader sees all old or all new.

Stamps
    Every per-drive table carries, in its Parquet key-value metadata under ``gaze_pipeline``, the
    drive's content hash and the id of the vision pass (the ``set``) it belongs to. Readers refuse
    to join tables of different sets, naming what to rematerialize.
"""

import contextlib
import fcntl
import hashlib
import json
import os
import tempfile
import uuid
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from gaze_pipeline.errors import TableSetError

STAMP_KEY = b"gaze_pipeline"

#: The per-drive tables of one vision pass, in the order they are joined; ``features`` is built
#: from the three others.
SET_TABLES = ("landmarks", "pupils", "pruning_flags", "features")

#: The tables the vision step writes together (the others' ``features`` follows in its own step).
VISION_TABLES = SET_TABLES[:3]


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


def set_id(content_hash: str, settings: dict) -> str:
    """The id of a vision pass: the same drive content and settings give the same id (so a rerun
    writes byte-identical files), anything else a different one."""
    from gaze_pipeline import __version__

    blob = json.dumps({"content": content_hash, "settings": settings, "version": __version__}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def read_stamp(path: str | Path) -> dict | None:
    """A table's stamp, or ``None`` for a file written before stamps (or by something else)."""
    raw = (pq.read_schema(path).metadata or {}).get(STAMP_KEY)
    return json.loads(raw) if raw else None


@contextlib.contextmanager
def _locked(lock: Path):
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _write_json_atomic(path: Path, obj: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        json.dump(obj, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _journals(txn_dir: Path, name: str) -> list[Path]:
    return sorted(txn_dir.glob(f".{name}.*.txn"))


def _apply(txn_dir: Path, journal: Path) -> None:
    try:
        record = json.loads(journal.read_text())
    except (OSError, ValueError):
        record = {"state": "pending", "replace": [], "remove": []}
    if record["state"] == "committed":
        for tmp, final in record["replace"]:
            if (txn_dir / tmp).exists():
                os.replace(txn_dir / tmp, txn_dir / final)
        for gone in record["remove"]:
            (txn_dir / gone).unlink(missing_ok=True)
    else:
        for tmp, _ in record["replace"]:
            (txn_dir / tmp).unlink(missing_ok=True)
    journal.unlink(missing_ok=True)


def recover(txn_dir: str | Path, name: str | None = None) -> None:
    """Finish or undo what a killed :func:`write_set` left (all sets in ``txn_dir``, or ``name``'s).

    Cheap when nothing was left: one directory listing."""
    txn_dir = Path(txn_dir)
    if not txn_dir.is_dir():
        return
    names = {name} if name else {p.name[1:].rsplit(".", 2)[0] for p in txn_dir.glob(".*.txn")}
    for n in sorted(names):
        if _journals(txn_dir, n):
            with _locked(txn_dir / f".{n}.lock"):
                for journal in _journals(txn_dir, n):
                    _apply(txn_dir, journal)
    for leftover in txn_dir.glob(".*.txn.tmp"):  # a journal killed mid-write: nothing committed
        leftover.unlink(missing_ok=True)


@contextlib.contextmanager
def reading(txn_dir: str | Path, name: str):
    """Read a set inside this: what a killed writer left is finished or undone first, and no writer
    commits while the set is read (its lock is held), so the reader sees all old or all new."""
    txn_dir = Path(txn_dir)
    if not txn_dir.is_dir():  # never written through write_set
        yield
        return
    with _locked(txn_dir / f".{name}.lock"):
        for journal in _journals(txn_dir, name):
            _apply(txn_dir, journal)
        yield


def write_set(
    tables: dict[Path, pa.Table],
    *,
    txn_dir: str | Path,
    name: str,
    remove: tuple[Path, ...] = (),
    check=None,
) -> None:
    """Write ``tables`` (final path -> Arrow table) and delete ``remove`` as one unit.

    ``txn_dir`` holds the lock and journal of the set ``name`` and must be a common ancestor of
    every path. ``check()``, if given, runs under the lock before anything is written and may raise
    to refuse the write (e.g. when another run replaced the tables this one was built from).
    """
    txn_dir = Path(txn_dir)
    txn_dir.mkdir(parents=True, exist_ok=True)

    def rel(p: Path) -> str:
        return os.path.relpath(p, txn_dir)

    with _locked(txn_dir / f".{name}.lock"):
        for journal in _journals(txn_dir, name):
            _apply(txn_dir, journal)
        if check is not None:
            check()
        txid = uuid.uuid4().hex[:12]
        journal = txn_dir / f".{name}.{txid}.txn"
        pairs = [(final.with_name(f".{final.name}.{txid}.tmp"), final) for final in tables]
        record = {"replace": [[rel(t), rel(f)] for t, f in pairs], "remove": [rel(p) for p in remove]}
        try:
            # Pending first: a writer killed while writing leaves a record of what to remove.
            _write_json_atomic(journal, record | {"state": "pending"})
            for (tmp, final), table in zip(pairs, tables.values()):
                final.parent.mkdir(parents=True, exist_ok=True)
                with open(tmp, "wb") as f:
                    pq.write_table(table, f)
                    f.flush()
                    os.fsync(f.fileno())
            _write_json_atomic(journal, record | {"state": "committed"})  # the commit point
        except BaseException:
            for tmp, _ in pairs:
                tmp.unlink(missing_ok=True)
            journal.unlink(missing_ok=True)
            raise
        _apply(txn_dir, journal)


def check_stamps(stamps: dict[str, dict | None], where: str, fix: str) -> dict:
    """The common stamp of tables that must belong to one set, else TableSetError naming them.

    ``stamps`` maps a table name to its stamp; ``where`` names the drive or folder; ``fix`` says
    what to rematerialize."""
    unstamped = [t for t, s in stamps.items() if s is None]
    if unstamped:
        raise TableSetError(
            f"{where}: {', '.join(unstamped)} carry no gaze_pipeline stamp (written by an older "
            f"gaze-pipeline, or not by it); {fix}"
        )
    sets = {t: s["set"] for t, s in stamps.items()}
    if len(set(sets.values())) > 1:
        detail = ", ".join(f"{t} of set {v}" for t, v in sets.items())
        drives = {s.get("content_hash", "")[:12] for s in stamps.values()}
        what = "different videos or glances" if len(drives) > 1 else "different vision passes or versions"
        raise TableSetError(f"{where}: tables from {what} ({detail}) cannot be joined; {fix}")
    return next(iter(stamps.values()))


def partition_file(warehouse: str | Path, table: str, driver: str) -> Path:
    """``<warehouse>/<table>/driver=<driver>/data.parquet``, after checking the driver id."""
    from gaze_pipeline.drives import check_driver_id

    return Path(warehouse, table, f"driver={check_driver_id(driver)}", "data.parquet")


def write_vision_set(warehouse: str | Path, driver: str, tables: dict[str, pa.Table]) -> None:
    """Replace a driver's :data:`VISION_TABLES` in the warehouse as one set (:func:`write_set`); the
    driver's old ``features``, built from the tables replaced, go with them."""
    warehouse = Path(warehouse)
    write_set(
        {partition_file(warehouse, name, driver): tables[name] for name in VISION_TABLES},
        txn_dir=warehouse / ".txn",
        name=driver,
        remove=(partition_file(warehouse, "features", driver),),
    )


def write_features(warehouse: str | Path, driver: str, table: pa.Table, stamp: dict | None) -> Path:
    """Write a driver's ``features`` into its set, unless the vision tables they were built from
    (the set in ``stamp``) were replaced meanwhile: then TableSetError, and nothing is written."""
    warehouse = Path(warehouse)
    path, base = (
        partition_file(warehouse, "features", driver),
        partition_file(warehouse, "pruning_flags", driver),
    )

    def same_pass() -> None:
        current = read_stamp(base) if base.is_file() else None
        if stamp and current and current["set"] != stamp["set"]:
            raise TableSetError(
                f"driver {driver}: the vision tables were replaced (set {current['set']}) while this "
                f"run built features from set {stamp['set']} (another run of the partition?); "
                f"these features were not written: run process_driver for {driver} again"
            )

    write_set({path: table}, txn_dir=warehouse / ".txn", name=driver, check=same_pass)
    return path


def read_partition(warehouse: str | Path, table: str, driver: str, columns: list[str] | None = None):
    """One driver's table and its stamp, read under the set's lock (:func:`reading`).

    Raises FileNotFoundError (naming the file and what to materialize) when it is not there."""
    warehouse = Path(warehouse)
    path = partition_file(warehouse, table, driver)  # checks the id before it becomes a path
    with reading(warehouse / ".txn", driver):
        if not path.is_file():
            raise FileNotFoundError(
                f"{path}: not materialized yet; materialize {table} for driver {driver} first"
            )
        return pd.read_parquet(path, columns=columns), read_stamp(path)


def read_partitions(
    warehouse: str | Path,
    table: str,
    drivers: list[str] | None = None,
    *,
    consistent: bool = True,
    columns: list[str] | None = None,
) -> pd.DataFrame:
    """Every driver's ``<warehouse>/<table>/driver=<id>/data.parquet`` (or only ``drivers``'), in
    driver order, with the hive ``driver`` column; empty (columns ``driver``, ``region``) when none.
    ``columns``, if given, are the only ones read (besides ``driver``).

    With ``consistent`` (the default), a per-drive table of :data:`SET_TABLES` must carry the same
    stamp as that driver's ``pruning_flags``, so tables from different vision passes are never
    mixed; and ``features`` must exist for every driver that has ``pruning_flags``.

    Raises
    ------
    TableSetError
        On a partition folder whose name is not a valid driver id, mismatched stamps, or a driver
        whose vision tables have no features yet (naming the driver and what to rematerialize).
    """
    from gaze_pipeline.drives import DRIVER_ID, check_driver_id

    warehouse = Path(warehouse)
    recover(warehouse / ".txn")
    files = sorted(Path(warehouse, table).glob("driver=*/data.parquet"))
    for f in files:
        if not DRIVER_ID.match(f.parent.name.split("=", 1)[1]):
            raise TableSetError(
                f"{f.parent}: '{f.parent.name}' is not a driver partition (driver=<valid id>); remove it"
            )
    if drivers is not None:
        keep = {check_driver_id(d, "driver") for d in drivers}
        files = [f for f in files if f.parent.name.split("=", 1)[1] in keep]
    if consistent and table in SET_TABLES:
        have = {f.parent.name.split("=", 1)[1] for f in files}
        if table == "features":
            flags = sorted(warehouse.glob("pruning_flags/driver=*/data.parquet"))
            lacking = sorted(
                d
                for f in flags
                if (d := f.parent.name.split("=", 1)[1]) not in have and (drivers is None or d in drivers)
            )
            if lacking:
                raise TableSetError(
                    f"{warehouse / 'features'}: no features for driver(s) {', '.join(lacking)}, whose vision "
                    "tables are newer (a run stopped before its features step); run process_driver "
                    "for those partitions"
                )
    frames = []
    for f in files:
        driver = f.parent.name.split("=", 1)[1]
        with reading(warehouse / ".txn", driver):
            base = partition_file(warehouse, "pruning_flags", driver)
            if consistent and table in SET_TABLES and table != "pruning_flags" and base.is_file():
                check_stamps(
                    {table: read_stamp(f), "pruning_flags": read_stamp(base)},
                    f"driver {driver}",
                    f"run process_driver for partition {driver}",
                )
            read = [c for c in columns if c != "driver"] if columns is not None else None
            frames.append(pd.read_parquet(f, columns=read).assign(driver=driver))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["driver", "region"])
