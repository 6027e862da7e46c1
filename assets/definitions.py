"""The code location that ``workspace.yaml`` loads."""

import dagster as dg

defs = dg.Definitions(assets=[])
