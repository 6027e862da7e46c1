"""The analyst examples in docs/warehouse.md run against a materialized warehouse."""

import re
from pathlib import Path

import dagster as dg

from assets.resources import Warehouse, warehouse_resources
from assets.vision import driver_roster_asset

from .test_assets import PER_DRIVER

DOC = Path(__file__).resolve().parents[1] / "docs" / "warehouse.md"


def test_warehouse_examples_run(data, capsys):
    with dg.instance_for_test() as instance:
        instance.add_dynamic_partitions("drivers", ["d001", "d002"])
        for d in ("d001", "d002"):
            dg.materialize(
                PER_DRIVER, partition_key=d, instance=instance, resources=warehouse_resources(Warehouse())
            )
        dg.materialize([driver_roster_asset], instance=instance, resources=warehouse_resources(Warehouse()))
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 3
    namespace = {}
    code = "\n".join(blocks).replace('warehouse = "data/warehouse"', f'warehouse = "{data}/warehouse"')
    exec(compile(code, str(DOC), "exec"), namespace)
    assert list(namespace["rates"].driver) == ["d001", "d002"]
    assert set(namespace["per_region"].columns) == {"driver", "region", "frames"}
    assert namespace["one"].driver.nunique() == 1
    assert "eligible" in capsys.readouterr().out
