"""The model beside two human coders, on drives coded twice (issue 46): the ``coder_agreement`` table.

Renders ``--drivers`` sample drives (``gaze-pipeline synth``), gives every other drive a second coder
(``second_coder.csv``) who marks each transition ``--lag-ms`` late and codes every blind-spot glance
as the mirror side it is in (``left_blindspot`` as ``left``: the disagreement the paper's merge of
11 labels into 6 regions forgives), runs ``gaze-pipeline demo`` on them, and prints, per drive coded
twice, the per-frame Cohen's kappa of the coders on codes and on regions and of the model (posterior
glances, leave-one-driver-out) against each coder, then the medians.

    python benchmarks/coders_and_model.py                       # 6 drives of 60 s, seed 0, 150 ms
    python benchmarks/coders_and_model.py --drivers 8 --lag-ms 300 --keep K
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from gaze_pipeline.agreement import shifted_coding
from gaze_pipeline.annotations import Glances, read_glances, write_glances

#: The label a second coder writes for each blind spot: its side.
SIDE_OF_BLINDSPOT = {"left_blindspot": "left", "right_blindspot": "right"}


def second_coder(first: Glances, lag_s: float) -> Glances:
    """A second coder of the same drive: every transition ``lag_s`` late, blind spots coded as their
    side."""
    late = shifted_coding(first, lag_s)
    return Glances(late.start_s, late.end_s, tuple(SIDE_OF_BLINDSPOT.get(c, c) for c in late.label))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--drivers", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--lag-ms", type=float, default=150.0, help="the second coder's lag (default 150)")
    parser.add_argument("--keep", type=Path, help="work in this folder and keep it")
    args = parser.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="coders_"))
    drives = root / "drives"
    cli = [sys.executable, "-m", "gaze_pipeline.cli"]
    if not drives.is_dir():
        subprocess.run(
            [*cli, "synth", "--drivers", str(args.drivers), "--seconds", str(args.seconds), "--seed",
             str(args.seed), "--out", str(drives), "--quiet"],
            check=True,
        )  # fmt: skip
    folders = sorted(p for p in drives.iterdir() if (p / "glances.csv").is_file())
    for folder in folders[::2]:
        write_glances(
            folder / "second_coder.csv",
            second_coder(read_glances(folder / "glances.csv"), args.lag_ms / 1000),
        )
    start = time.perf_counter()
    subprocess.run([*cli, "demo", "--quiet"], check=True, env=os.environ | {"GAZE_DATA_DIR": str(root)})
    table = pd.read_parquet(root / "warehouse" / "coder_agreement.parquet")
    table = table.assign(pair=table.a + " / " + table.b + ", " + table.compared)
    wide = table.pivot_table(index="driver", columns="pair", values="kappa", sort=False)
    wide.loc["median"] = wide.median()
    print(
        f"{len(folders[::2])} of {len(folders)} drives coded twice (second coder {args.lag_ms:g} ms late, "
        f"blind spots as their side); demo in {time.perf_counter() - start:.0f} s; per-frame kappa:"
    )
    print(wide.to_string(float_format=lambda v: f"{v:.3f}"))
    print(f"work folder: {root}")


if __name__ == "__main__":
    main()
