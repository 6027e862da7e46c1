"""The code location that ``workspace.yaml`` loads."""

import dagster as dg

from . import evaluation, glances, vision
from .automation import (
    celery_jobs,
    evaluate,
    evaluate_driver,
    new_drives,
    nightly_evaluation,
    nightly_roster,
    process_driver,
    rerun_all_drivers,
    update_roster,
)
from .forget import forget_driver
from .resources import warehouse_resources

defs = dg.Definitions(
    assets=dg.load_assets_from_modules([vision, evaluation, glances]),
    asset_checks=dg.load_asset_checks_from_modules([vision, evaluation, glances]),
    jobs=[process_driver, update_roster, evaluate_driver, evaluate, *celery_jobs(), forget_driver],
    sensors=[new_drives],
    schedules=[rerun_all_drivers, nightly_roster, nightly_evaluation],
    resources=warehouse_resources() | {"evaluation": evaluation.default_settings()},
    executor=dg.multiprocess_executor.configured({"max_concurrent": 2}),
)
