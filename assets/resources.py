"""The warehouse: one resource that owns its paths, its reads and its atomic writes, and the IO
manager that stores asset outputs through it (hive layout, one set per drive)."""

import json
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import dagster as dg
import pandas as pd
import pyarrow as pa
from pydantic import Field

from gaze_pipeline.scheme import active_scheme
from gaze_pipeline.vision.previews import (
    DEFAULT_POLICY,
    POLICIES,
    POLICY_VARIABLE,
    check_policy,
    preview_policy,
)
from gaze_pipeline.warehouse.atomic import row_count, to_arrow, write_atomic, write_parquet_atomic
from gaze_pipeline.warehouse.drives import data_dir
from gaze_pipeline.warehouse.partitions import (
    partition_file,
    read_partition,
    read_partitions,
    write_features,
    write_vision_set,
)
from gaze_pipeline.warehouse.stamps import read_stamp
from gaze_pipeline.warehouse.table_sets import SET_TABLES, VISION_TABLES

#: The code location's coding scheme: the file $GAZE_SCHEME names, else the paper's. Read once, as the
#: code location loads, because the assets' code versions carry it (a scheme changed by the operator
#: takes a reload, and then marks what the old one wrote stale).
SCHEME = active_scheme()


def drives_dir() -> Path:
    return data_dir() / "drives"


class Warehouse(dg.ConfigurableResource):
    """The Parquet warehouse: ``<base_dir>/<table>/driver=<id>/data.parquet`` per driver, else
    ``<base_dir>/<table>.parquet``; files beside a table (the report, the model, pictures) in
    ``<base_dir>/<table>/``. Every write goes through a temporary file and a rename, a drive's
    tables as one set (``gaze_pipeline.warehouse``), so a failed run never leaves a truncated file.

    Every asset, the sensor and ``gaze-pipeline demo`` read and write through this resource, so
    ``base_dir`` moves all of it.
    """

    base_dir: str = Field(
        default="",
        description="The warehouse folder; empty: $GAZE_DATA_DIR/warehouse (the project's "
        "data/warehouse), an absolute path whatever the code server's working directory.",
    )

    @property
    def root(self) -> Path:
        # Resolved on use, not at import: GAZE_DATA_DIR may be set after the code location loads.
        return Path(self.base_dir).expanduser().resolve() if self.base_dir else data_dir() / "warehouse"

    def path(self, table: str, driver: str | None = None) -> Path:
        """The Parquet file of ``table`` (of ``driver``'s partition, after checking the id)."""
        if driver is None:
            return self.root / f"{table}.parquet"
        return partition_file(self.root, table, driver)

    def folder(self, table: str, driver: str | None = None) -> Path:
        """Where files beside ``table``'s data go (``<table>/`` or ``<table>/driver=<id>/``)."""
        return self.path(table, driver).parent if driver is not None else self.root / table

    # -- reads --------------------------------------------------------------------------------------

    def read_table(self, table: str, columns: list[str] | None = None) -> pd.DataFrame:
        """An unpartitioned table (``columns``: only those)."""
        path = self.path(table)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: not materialized yet; materialize {table} first")
        return pd.read_parquet(path, columns=columns)

    def read_partition(
        self, table: str, driver: str, columns: list[str] | None = None
    ) -> tuple[pd.DataFrame, dict | None]:
        """One driver's table and its stamp, read under the set's lock."""
        return read_partition(self.root, table, driver, columns)

    def read_partitions(
        self, table: str, drivers: list[str] | None = None, columns: list[str] | None = None
    ) -> pd.DataFrame:
        """Every driver's partition of ``table`` (or ``drivers``'), with the ``driver`` column; the
        per-drive tables of one driver are checked to belong to one set."""
        return read_partitions(self.root, table, drivers, columns=columns)

    def row_count(self, table: str, driver: str) -> int:
        """Rows of one driver's partition, from the Parquet footer."""
        return row_count(self.path(table, driver))

    def stamp(self, table: str, driver: str) -> dict | None:
        """The stamp of one driver's partition, ``None`` when it is absent or unstamped."""
        path = self.path(table, driver)
        return read_stamp(path) if path.is_file() else None

    # -- writes -------------------------------------------------------------------------------------

    def write_table(
        self, table: str, df: pd.DataFrame, driver: str | None = None, stamp: dict | None = None
    ) -> Path:
        """A table that is not part of a drive's set (atomic), with ``stamp`` if given."""
        return write_parquet_atomic(df, self.path(table, driver), stamp=stamp)

    def write_vision_set(self, driver: str, tables: dict[str, pa.Table]) -> None:
        write_vision_set(self.root, driver, tables)

    def write_features(self, driver: str, df: pd.DataFrame, stamp: dict | None) -> Path:
        return write_features(self.root, driver, to_arrow(df, None, stamp), stamp)

    def write_file(
        self, table: str, name: str, write: Callable[[Path], object], driver: str | None = None
    ) -> Path:
        """``<table>/[driver=<id>/]<name>``, made by ``write(tmp)`` and renamed into place. Beside a
        partition's data the name must start with ``_``, which hive readers (pyarrow, pandas, DuckDB
        globs of ``*.parquet``) skip, so a picture never breaks ``pd.read_parquet(<table>)``."""
        if driver is not None and not name.startswith("_"):
            raise ValueError(
                f"{name}: a file beside {table}'s partitions must start with '_' (hive readers skip those)"
            )
        return write_atomic(self.folder(table, driver) / name, write)

    # -- a fold's repeats so far ---------------------------------------------------------------------

    def saved_repeats(self, driver: str, key: dict) -> pd.DataFrame | None:
        """The loso_folds rows a stopped run of ``driver``'s fold saved, if it saved them under
        ``key`` (the same preset, drivers and features); else ``None``."""
        saved = self.saved_repeats_stamped(driver)
        return saved[0] if saved is not None and saved[1] == json.loads(json.dumps(key)) else None

    def saved_repeats_stamped(self, driver: str) -> tuple[pd.DataFrame, dict | None] | None:
        """The loso_folds rows a stopped run of ``driver``'s fold saved and the key they were saved
        under, whatever it is; ``None`` if none are saved."""
        path = self.repeats_path(driver)
        return (pd.read_parquet(path), read_stamp(path)) if path.is_file() else None

    def save_repeats(self, driver: str, rows: pd.DataFrame, key: dict) -> Path:
        """A fold's rows so far, beside its partition (``_repeats.parquet``: hive readers skip it)."""
        return write_parquet_atomic(rows, self.repeats_path(driver), stamp=key)

    def drop_saved_repeats(self, driver: str) -> None:
        self.repeats_path(driver).unlink(missing_ok=True)

    def repeats_path(self, driver: str) -> Path:
        return self.folder("loso_folds", driver) / "_repeats.parquet"


class Previews(dg.ConfigurableResource):
    """The previews policy (:mod:`gaze_pipeline.vision.previews`): what the pictures of a drive that
    the warehouse and the event log keep may hold. Set once for the code location by
    ``$GAZE_PREVIEWS``; ``docs/privacy.md`` says where each policy stores what."""

    policy: Literal[POLICIES] = Field(
        default=DEFAULT_POLICY,
        description="landmarks (the default): landmarks, pupils and head axes drawn on a plain canvas, no "
        "pixel of the video; face (opt-in): the same over the video frames, so face pixels are stored in "
        f"the warehouse and the event log; none: no picture. Set by ${POLICY_VARIABLE}.",
    )


class WarehouseIOManager(dg.ConfigurableIOManager):
    """Asset outputs (DataFrames) stored in the :class:`Warehouse`: a partition per driver, and a
    drive's ``features`` only beside the vision tables they were built from. The three vision tables
    are read back here; their step writes them as one set through the resource."""

    warehouse: dg.ResourceDependency[Warehouse]

    def handle_output(self, context: dg.OutputContext, obj: pd.DataFrame) -> None:
        if obj is None:
            return
        name = context.asset_key.path[-1]
        key = context.partition_key if context.has_partition_key else None
        path = self.warehouse.path(name, key)  # checks the key: never a path outside
        if key is not None and "driver" in obj.columns:
            # The folder name is the driver column (hive layout); the same column inside the file
            # would clash with it in pandas, pyarrow and DuckDB readers.
            if not (obj.driver.astype(str) == key).all():
                raise ValueError(f"{name}: rows of other drivers in partition {key}")
            obj = obj.drop(columns="driver").pipe(lambda df: setattr(df, "attrs", obj.attrs) or df)
        if name in VISION_TABLES:
            # The vision step writes its set through the Warehouse resource itself (write_vision_set).
            raise ValueError(
                f"{name}: the vision tables are written as one set by their step, not one by one"
            )
        if key is None or name not in SET_TABLES:
            # A fold says what it was grown with (``fold_key``): table_stop's rule reads the folds
            # grown with its own preset, drivers and features.
            stamp = obj.attrs.get("fold_key") if key is not None else None
            self.warehouse.write_table(name, obj, key, stamp=stamp)
        else:
            self.warehouse.write_features(key, obj, obj.attrs.get("gaze_stamp"))
        context.add_output_metadata({"path": dg.MetadataValue.path(str(path))})

    def load_input(self, context: dg.InputContext) -> pd.DataFrame:
        name = context.asset_key.path[-1]
        if not context.has_partition_key:
            return self.warehouse.read_table(name)
        df, stamp = self.warehouse.read_partition(name, context.partition_key)
        df.attrs["gaze_stamp"] = stamp
        return df


def warehouse_resources(
    warehouse: Warehouse | None = None, previews: str | None = None
) -> dict[str, dg.ConfigurableResource]:
    """The ``warehouse`` resource, the ``warehouse_io`` IO manager that writes through it, and the
    ``previews`` policy of what pictures it keeps (``previews``, else ``$GAZE_PREVIEWS``, else
    ``landmarks``; a policy that does not exist is refused here, when the code location loads).

    Without an argument the warehouse is configured at launch, so a ``base_dir`` set in a run's
    config (``resources: warehouse: config: base_dir``) reaches the IO manager too; a Warehouse
    given here (tests, scripts) is shared as it is.
    """
    warehouse = warehouse if warehouse is not None else Warehouse.configure_at_launch()
    policy = preview_policy() if previews is None else previews
    return {
        "warehouse": warehouse,
        "warehouse_io": WarehouseIOManager(warehouse=warehouse),
        "previews": Previews(policy=check_policy(policy, "previews")),
    }
