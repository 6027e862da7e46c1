"""Gaze for drives nobody annotated (issue 25): accuracy against the hidden truth, and classify's speed.

Renders ``--drivers`` sample drives into a fresh data folder and ``--outside`` more beside it; moves
the ``glances.csv`` of the last ``--hidden`` drives away (kept as the hidden truth), so those drives
are unannotated; runs ``gaze-pipeline demo`` on the folder; then, per unannotated drive, scores its
``gaze_decisions`` (every decision and kept ones) and its predicted eyes-off-road share against the
hidden truth. Each outside drive goes through ``gaze-pipeline classify`` with the warehouse's
``gaze_model``, scored the same way. Last, ``extract`` and ``classify`` run alternately on one
outside video, ``--speed-runs`` times each: wall time of the whole command and the frames/s of the
pass over the video.

    python benchmarks/unannotated.py                      # 7 drives (1 hidden) + 1 outside, 60 s
    python benchmarks/unannotated.py --seed 1 --hidden 2 --outside 2
"""

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from gaze_pipeline import glances as gm
from gaze_pipeline.annotations import read_glances, region_of
from gaze_pipeline.synth import render_population
from gaze_pipeline.vision.video import probe_video

GAZE = [sys.executable, "-m", "gaze_pipeline.cli"]


def truth_scores(
    decisions: pd.DataFrame, glances_csv: Path, video: Path, predicted_glances: pd.DataFrame
) -> dict:
    """Every-decision and kept accuracy of ``decisions`` against the hidden annotation, and the
    eyes-off-road share of the predicted glances against the annotation's."""
    truth = read_glances(glances_csv)
    region = region_of(truth.label_at(decisions.timestamp_s.to_numpy()))
    scored = np.array([r is not None for r in region])
    right = decisions.region.to_numpy(object)[scored] == region[scored]
    kept = decisions.kept.to_numpy(bool)[scored]
    info = probe_video(video)
    annotated = gm.drive_metrics(gm.reference_glances(truth, info.frame_count, info.fps))
    predicted = gm.drive_metrics(predicted_glances)
    return {
        "decisions": int(scored.sum()),
        "accuracy_all": float(right.mean()),
        "kept_share": float(kept.mean()),
        "accuracy_kept": float(right[kept].mean()) if kept.any() else float("nan"),
        "eyes_off_road_true": annotated["eyes_off_road_share"],
        "eyes_off_road_predicted": predicted["eyes_off_road_share"],
    }


def _row(name: str, how: str, s: dict) -> str:
    diff = 100 * (s["eyes_off_road_predicted"] - s["eyes_off_road_true"])
    return (
        f"| {name} | {how} | {s['decisions']} | {s['accuracy_all']:.1%} | {s['kept_share']:.1%} | "
        f"{s['accuracy_kept']:.1%} | {s['eyes_off_road_true']:.1%} | {s['eyes_off_road_predicted']:.1%} | "
        f"{diff:+.1f} |"
    )


def _timed(argv: list[str], env: dict) -> tuple[float, float]:
    start = time.perf_counter()
    done = subprocess.run(GAZE + argv, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed:\n{done.stderr[-2000:]}")
    return wall, float(re.search(r"frames at ([\d.]+) frames/s", done.stdout).group(1))


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--drivers", type=int, default=7, help="drives in the data folder (default 7)")
    parser.add_argument("--hidden", type=int, default=1, help="of them, drives whose glances are hidden")
    parser.add_argument(
        "--outside", type=int, default=1, help="drives kept outside, for classify (default 1)"
    )
    parser.add_argument("--seconds", type=float, default=60.0, help="length of each drive (default 60)")
    parser.add_argument("--seed", type=int, default=0, help="population seed (default 0)")
    parser.add_argument("--speed-runs", type=int, default=3, help="extract/classify alternations (default 3)")
    parser.add_argument(
        "--keep", type=Path, help="work in this folder and keep it (default: a temporary one)"
    )
    args = parser.parse_args()
    if not 1 <= args.hidden <= args.drivers - 2:
        parser.error("--hidden must leave at least 2 annotated drives")
    if args.outside < 1:
        parser.error("--outside must be at least 1 (classify and the speed runs need a drive outside)")

    root = args.keep or Path(tempfile.mkdtemp(prefix="unannotated-"))
    data, hidden_dir, outside_dir = root / "data", root / "hidden", root / "outside"
    for d in (data / "drives", hidden_dir, outside_dir):
        d.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, GAZE_DATA_DIR=str(data))
    env.pop("DAGSTER_HOME", None)  # the data folder's own instance

    start = time.perf_counter()
    drives = render_population(
        args.drivers + args.outside, args.seconds, args.seed, data / "drives", progress=False
    )
    names = sorted(d.path.name for d in drives)
    first_hidden = args.drivers - args.hidden
    annotated, hidden, outside = (
        names[:first_hidden],
        names[first_hidden : args.drivers],
        names[args.drivers :],
    )
    for d in hidden:
        shutil.move(data / "drives" / d / "glances.csv", hidden_dir / f"{d}.csv")
    for d in outside:
        shutil.move(data / "drives" / d, outside_dir / d)
    print(
        f"rendered {len(names)} drives of {args.seconds:g} s (seed {args.seed}) in "
        f"{time.perf_counter() - start:.0f} s"
    )
    print(
        f"annotated: {', '.join(annotated)}; glances hidden: {', '.join(hidden)}; "
        f"outside: {', '.join(outside)}"
    )

    start = time.perf_counter()
    demo = subprocess.run(GAZE + ["demo", "--quiet"], env=env, capture_output=True, text=True)
    print(f"gaze-pipeline demo: exit {demo.returncode} in {time.perf_counter() - start:.0f} s")
    if demo.returncode != 0:
        print(demo.stdout[-3000:], demo.stderr[-3000:], sep="\n")
        return 1
    print(
        "".join(
            line + "\n" for line in demo.stdout.splitlines() if "not evaluated" in line or "accuracy" in line
        )
    )

    warehouse = data / "warehouse"
    # The same situation for the annotated drives: each scored on a forest that never saw it (LOSO).
    loso = pd.read_parquet(warehouse / "loso_results.parquet")
    loso = loso[loso.features == "head_eye"].groupby("driver", observed=True).accuracy_all.mean()
    print(
        f"annotated drives, leave-one-driver-out, every decision (head + eye): mean {loso.mean():.1%}, "
        f"min {loso.min():.1%}, max {loso.max():.1%} over {len(loso)} drives"
    )
    rows, scores = [], []
    for d in hidden:
        decisions = pd.read_parquet(warehouse / "gaze_decisions" / f"driver={d}")
        glances = pd.read_parquet(warehouse / "predicted_glances" / f"driver={d}")
        glances = glances[glances.source == gm.DEFAULT_METHOD]
        s = truth_scores(decisions, hidden_dir / f"{d}.csv", data / "drives" / d / "video.mp4", glances)
        rows.append(_row(d, "demo (gaze_decisions)", s))
        scores.append(s)
    for d in outside:
        out = root / "classified" / d
        video = outside_dir / d / "video.mp4"
        subprocess.run(GAZE + ["classify", str(video), "--out", str(out), "--quiet"], env=env, check=True)
        s = truth_scores(
            pd.read_parquet(out / "decisions.parquet"), outside_dir / d / "glances.csv", video,
            pd.read_parquet(out / "glances.parquet"),
        )  # fmt: skip
        rows.append(_row(d, "classify", s))
        scores.append(s)
    print(
        "| drive | through | decisions | every decision | kept share | kept accuracy | eyes off road, "
        "truth | predicted | difference, points |"
    )
    print("|:--|:--|--:|--:|--:|--:|--:|--:|--:|")
    print("\n".join(rows))
    acc = [s["accuracy_all"] for s in scores]
    diff = [abs(100 * (s["eyes_off_road_predicted"] - s["eyes_off_road_true"])) for s in scores]
    print(
        f"every-decision accuracy: min {min(acc):.1%}, mean {statistics.mean(acc):.1%} (target >= 55%); "
        f"|eyes-off-road difference|: max {max(diff):.1f} points (target <= 5)"
    )

    video = outside_dir / outside[0] / "video.mp4"
    timings = {"extract": [], "classify": []}
    for _ in range(args.speed_runs):
        for command in timings:
            timings[command].append(
                _timed([command, str(video), "--out", str(root / f"speed_{command}"), "--quiet"], env)
            )
    frames = probe_video(video).frame_count
    summary = {
        c: (statistics.median(w for w, _ in t), statistics.median(f for _, f in t))
        for c, t in timings.items()
    }
    for c, (wall, fps) in summary.items():
        print(
            f"{c:<8}: wall {wall:.1f} s for {frames} frames ({frames / wall:.1f} frames/s), pass "
            f"{fps:.1f} frames/s (median of {args.speed_runs})"
        )
    ratio = summary["extract"][0] / summary["classify"][0]
    print(f"classify / extract speed, whole command: {ratio:.3f} (target >= 0.90)")
    if not args.keep:
        shutil.rmtree(root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
