"""Where the data lives, and the Parquet warehouse IO manager (hive layout, atomic writes)."""

import contextlib
from pathlib import Path

import dagster as dg
import pandas as pd

from gaze_pipeline.drives import data_dir
from gaze_pipeline.io import (
    SET_TABLES,
    TableSetError,
    partition_file,
    read_stamp,
    reading,
    to_arrow,
    write_parquet_atomic,
    write_set,
)

#: The tables one vision step writes; they are committed together, and the drive's old
#: ``features`` (built from the tables they replace) go with the old ones.
VISION_TABLES = ("landmarks", "pupils", "pruning_flags")

# Vision outputs of a step waiting for the rest of their set: (run, step, partition) -> {name: table}.
_PENDING: dict[tuple[str, str, str], dict[str, object]] = {}


def warehouse_dir() -> Path:
    return data_dir() / "warehouse"


def drives_dir() -> Path:
    return data_dir() / "drives"


class WarehouseIOManager(dg.ConfigurableIOManager):
    """DataFrames as Parquet: ``<warehouse>/<asset>/driver=<id>/data.parquet`` per partition, else
    ``<warehouse>/<asset>.parquet``; written to a temporary file and renamed, so a failed run never
    leaves a truncated file and the previous good one survives.

    ``base_dir`` defaults to ``$GAZE_DATA_DIR/warehouse`` (the project's ``data/warehouse``), an
    absolute path whatever the code server's working directory.
    """

    base_dir: str = ""

    def _root(self) -> Path:
        return Path(self.base_dir) if self.base_dir else warehouse_dir()

    def _path(self, asset_key: dg.AssetKey, partition_key: str | None) -> Path:
        name = asset_key.path[-1]
        if partition_key is None:
            return self._root() / f"{name}.parquet"
        return partition_file(self._root(), name, partition_key)  # checks the key: never a path outside

    def handle_output(self, context: dg.OutputContext, obj: pd.DataFrame) -> None:
        if obj is None:
            return
        key = context.partition_key if context.has_partition_key else None
        name = context.asset_key.path[-1]
        path = self._path(context.asset_key, key)
        if key is None or name not in SET_TABLES:
            write_parquet_atomic(obj, path)
        elif name in VISION_TABLES:
            pending = _PENDING.setdefault((context.run_id, context.step_key, key), {})
            pending[name] = to_arrow(obj, None, obj.attrs.get("gaze_stamp"))
            if set(pending) == set(VISION_TABLES):
                del _PENDING[(context.run_id, context.step_key, key)]
                write_set(
                    {self._path(dg.AssetKey(n), key): pending[n] for n in VISION_TABLES},
                    txn_dir=self._root() / ".txn",
                    name=key,
                    remove=(self._path(dg.AssetKey("features"), key),),
                )
        else:
            stamp = obj.attrs.get("gaze_stamp")
            base = self._path(dg.AssetKey("pruning_flags"), key)

            def same_pass() -> None:
                current = read_stamp(base) if base.is_file() else None
                if stamp and current and current["set"] != stamp["set"]:
                    raise TableSetError(
                        f"driver {key}: the vision tables were replaced (set {current['set']}) while this "
                        f"run built features from set {stamp['set']} (another run of the partition?); "
                        f"these features were not written: run process_driver for {key} again"
                    )

            write_set(
                {path: to_arrow(obj, None, stamp)}, txn_dir=self._root() / ".txn", name=key, check=same_pass
            )
        context.add_output_metadata({"path": dg.MetadataValue.path(str(path))})

    def load_input(self, context: dg.InputContext) -> pd.DataFrame:
        key = context.partition_key if context.has_partition_key else None
        path = self._path(context.asset_key, key)  # checks the key
        with reading(self._root() / ".txn", key) if key is not None else contextlib.nullcontext():
            if not path.is_file():
                raise FileNotFoundError(
                    f"{path}: not materialized yet; materialize {context.asset_key.to_user_string()}"
                    + (f" for driver {key}" if key else "")
                    + " first"
                )
            df = pd.read_parquet(path)
            if key is not None:
                df.attrs["gaze_stamp"] = read_stamp(path)
        return df
