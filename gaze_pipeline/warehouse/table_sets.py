"""One set: :func:`write_set` replaces several files as one unit. Under a lock per set, every new
file is written beside its final path as a hidden temporary file, then a journal records the
commit, then the files are renamed into place and the journal removed. A writer killed before the
commit leaves the old set (its temporary files are removed by the next writer or reader); a writer
killed after it leaves a committed journal that the next writer or reader rolls forward
(:func:`recover`) before it looks at the files. So every reader sees all old or all new."""

import contextlib
import fcntl
import json
import os
import uuid
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["SET_TABLES", "VISION_TABLES", "reading", "recover", "write_set"]

#: The per-drive tables of one vision pass, in the order they are joined; ``features`` is built
#: from the three others.
SET_TABLES = ("landmarks", "pupils", "pruning_flags", "features")

#: The tables the vision step writes together (the others' ``features`` follows in its own step).
VISION_TABLES = SET_TABLES[:3]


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
