"""The code location that ``workspace.yaml`` loads."""

import dagster as dg

from .automation import new_drives, nightly_roster, process_driver, rerun_all_drivers, update_roster
from .resources import WarehouseIOManager
from .vision import driver_roster_asset, features, vision_tables

defs = dg.Definitions(
    assets=[vision_tables, features, driver_roster_asset],
    jobs=[process_driver, update_roster],
    sensors=[new_drives],
    schedules=[rerun_all_drivers, nightly_roster],
    resources={"warehouse": WarehouseIOManager()},
    executor=dg.multiprocess_executor.configured({"max_concurrent": 2}),
)
