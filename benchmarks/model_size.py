"""The deployable gaze_model's size on disk: pickle, joblib with xz (what ``gaze_model`` wrote before),
and ``gaze_pipeline.learning.forest_store``, for the head + eye forest trained on every driver of a warehouse
with enough frames in every region, at the paper's size.

    nice -n 10 python benchmarks/model_size.py --warehouse W [--trees N]

Prints the training frames, the fit's seconds, each file's size, write time and peak memory while
writing, the forest file's load time and peak memory in a fresh process, and whether the loaded
forest's ``predict_proba`` (and ``feature_importances_``) equal the trained one's bit for bit on
held-out frames (every frame of the drivers left out, and the unlabelled frames) and on frames
placed on split thresholds and on their float32 neighbours. 2000 trees at depth 25 take 5-20
minutes on 2 shared cores and about 3 GB; ``--trees`` runs it small, and ``--out`` with
``--forest`` measures the files again from a kept pickle without training.
"""

import argparse
import dataclasses
import json
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import joblib
import numpy as np
import pandas as pd
from _common import peak_mb

from gaze_pipeline.learning import PRESETS, compared_features, forest_store, train_on_drivers
from gaze_pipeline.warehouse.partitions import read_partitions

LOAD = r"""
import json, re, sys, time
from pathlib import Path
import numpy as np
from gaze_pipeline.learning.forest_store import load_forest
start = time.perf_counter()
forest = load_forest(sys.argv[1])
seconds = time.perf_counter() - start
np.save(sys.argv[3], forest.predict_proba(np.load(sys.argv[2])))
np.save(sys.argv[4], forest.feature_importances_)
peak_kb = int(re.search(r"VmHWM:\s+(\d+)", Path("/proc/self/status").read_text()).group(1))
print(json.dumps({"load_s": seconds, "peak_mb": peak_kb / 1024}))
"""


def reset_peak() -> None:
    Path("/proc/self/clear_refs").write_text("5")  # Linux: peak_mb's VmHWM restarts from the current RSS


def timed(what: str, action):
    print(f"  {what} ...", end="", flush=True)
    start = time.perf_counter()
    out = action()
    seconds = time.perf_counter() - start
    print(f" {seconds:.1f} s", flush=True)
    return out, seconds


def dump_pickle(obj, path: Path) -> None:
    with open(path, "wb") as f:
        pickle.dump(obj, f, protocol=pickle.HIGHEST_PROTOCOL)


def on_thresholds(forest, rows: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` copies of random ``rows`` with one feature set to a split's float32 threshold, to the
    float32 on either side, or to the float64 threshold rounded to the nearest float32."""
    trees = [e.tree_ for e in forest.estimators_]
    feature = np.concatenate([t.feature[t.children_left != -1] for t in trees])
    threshold = np.concatenate([t.threshold[t.children_left != -1] for t in trees])
    pick = rng.choice(np.flatnonzero(np.isfinite(threshold)), size=n)
    down = forest_store.round_down_float32(threshold[pick])
    values = np.stack(
        [down, np.nextafter(down, np.float32(np.inf)), np.nextafter(down, np.float32(-np.inf)),
         threshold[pick].astype(np.float32)], axis=1,
    )[np.arange(n), rng.integers(4, size=n)]  # fmt: skip
    X = rows[rng.integers(len(rows), size=n)].astype(np.float32)
    X[np.arange(n), feature[pick]] = values
    return X


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--warehouse",
        type=Path,
        required=True,
        help="a materialized warehouse (docs/protocol.md: population F)",
    )
    parser.add_argument(
        "--trees", type=int, default=PRESETS["paper"].n_estimators, help="default: the paper's"
    )
    parser.add_argument(
        "--min-region-frames", type=int, default=50, help="a training driver's least frames in a region"
    )
    parser.add_argument("--xz-preset", type=int, default=6, help="forest_store's xz preset (default 6)")
    parser.add_argument("--out", type=Path, help="folder to keep the files in (default: a temporary one)")
    parser.add_argument("--forest", type=Path, help="the pickle an earlier run kept in --out: measure it")
    args = parser.parse_args(argv)

    roster = pd.read_parquet(args.warehouse / "driver_roster.parquet")
    drivers = sorted(roster.driver[roster.min_region_frames >= args.min_region_frames].astype(str))
    features = read_partitions(args.warehouse, "features")
    preset = dataclasses.replace(PRESETS["paper"], n_estimators=args.trees)
    columns = compared_features(preset.eyelids)["head_eye"]
    held = features[~features.driver.astype(str).isin(drivers) | features.region.isna()]
    X_held = held[columns].to_numpy(dtype=np.float32)
    print(
        f"{args.warehouse}: {len(drivers)} of {len(roster)} drivers with >= {args.min_region_frames} "
        f"frames in every region; {args.trees} trees, depth {preset.max_depth}"
    )
    if args.forest is None:
        print("training (train_on_drivers, head + eye, one core)", flush=True)
        (forest, frames), fit_s = timed("fit", lambda: train_on_drivers(features, drivers, preset, salt=1))
    else:
        forest, fit_s = timed(f"reading {args.forest}", lambda: pickle.loads(args.forest.read_bytes()))
        frames = "? (read from --forest)"
        preset = dataclasses.replace(preset, n_estimators=len(forest.estimators_))
    peak_fit = peak_mb()
    X_edges = on_thresholds(forest, features[columns].to_numpy(), 20_000, np.random.default_rng(0))

    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        writers = {
            "pickle": lambda p: dump_pickle(forest, p),
            "joblib xz 3": lambda p: joblib.dump(forest, p, compress=("xz", 3)),
            "forest_store": lambda p: forest_store.save_forest(
                p, forest, columns, {"preset": preset.as_dict()}, preset=args.xz_preset
            ),
        }
        sizes, done = {}, {}
        print("writing", flush=True)
        for name, write in writers.items():
            path = folder / name.replace(" ", "_")
            if args.forest is not None and name == "pickle":
                path, done[name] = args.forest, "(given)"
            else:
                reset_peak()
                before = peak_mb("VmRSS")
                _, seconds = timed(name, lambda write=write, path=path: write(path))
                done[name] = f"written in {seconds:.1f} s, peak {peak_mb():.0f} MB (from {before:.0f} MB)"
            sizes[name] = path.stat().st_size

        X = np.concatenate([X_held, X_edges])
        np.save(folder / "X.npy", X)
        expected = forest.predict_proba(X)
        importances = forest.feature_importances_
        forest = None  # the fresh process holds the loaded one
        child = subprocess.run(
            [sys.executable, "-c", LOAD, str(folder / "forest_store"), str(folder / "X.npy"),
             str(folder / "proba.npy"), str(folder / "importances.npy")],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        loaded = json.loads(child.stdout.strip().splitlines()[-1])
        proba = np.load(folder / "proba.npy")
        same_importances = np.array_equal(np.load(folder / "importances.npy"), importances)

    n = len(X_held)
    print(f"\ntraining frames        {frames}")
    print(f"{'fit' if args.forest is None else 'pickle read':<22} {fit_s:.1f} s (peak {peak_fit:.0f} MB)")
    for name, size in sizes.items():
        print(f"{name:<22} {size / 1e6:8.1f} MB  {done[name]}")
    print(
        f"forest_store load      {loaded['load_s']:.1f} s in a fresh process, peak {loaded['peak_mb']:.0f} MB"
    )
    print(
        f"predict_proba bit-identical: held-out frames ({n}) {np.array_equal(proba[:n], expected[:n])}, "
        f"on thresholds ({len(X_edges)}) {np.array_equal(proba[n:], expected[n:])}; "
        f"feature_importances_ {same_importances}"
    )
    return 0 if np.array_equal(proba, expected) and same_importances else 1


if __name__ == "__main__":
    sys.exit(main())
