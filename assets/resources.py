"""Where the data lives, and the Parquet warehouse IO manager (hive layout, atomic writes)."""

from pathlib import Path

import dagster as dg
import pandas as pd

from gaze_pipeline.drives import data_dir
from gaze_pipeline.io import write_parquet_atomic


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
        return self._root() / name / f"driver={partition_key}" / "data.parquet"

    def handle_output(self, context: dg.OutputContext, obj: pd.DataFrame) -> None:
        if obj is None:
            return
        key = context.partition_key if context.has_partition_key else None
        path = write_parquet_atomic(obj, self._path(context.asset_key, key))
        context.add_output_metadata({"path": dg.MetadataValue.path(str(path))})

    def load_input(self, context: dg.InputContext) -> pd.DataFrame:
        key = context.partition_key if context.has_partition_key else None
        path = self._path(context.asset_key, key)
        if not path.is_file():
            raise FileNotFoundError(
                f"{path}: not materialized yet; materialize {context.asset_key.to_user_string()}"
                + (f" for driver {key}" if key else "")
                + " first"
            )
        return pd.read_parquet(path)
