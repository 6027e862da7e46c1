"""Run the vision path over a rendered population and score it against ``truth.parquet``.

    python benchmarks/synth_fidelity.py [--drives data/drives [--warehouse data/warehouse]]
    python benchmarks/synth_fidelity.py --drivers 6 --seconds 20      # renders its own population

With ``--warehouse`` the tables the Dagster assets already wrote are scored instead of running
the vision path again.

Prints: face found where |head yaw to camera| <= 25 deg and the light is normal; mean landmark
error over the inter-ocular distance; pupil error <= 0.05 IOD on open-eye frames with a face;
face-found and pupil-found rates over all frames (the study: 79.4 % / 61.6 %); render speed.
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from gaze_pipeline.markup import LEFT_EYE, N_LANDMARKS, RIGHT_EYE
from gaze_pipeline.synth import render_population
from gaze_pipeline.vision.extract import extract_video


def score_drive(drive: Path, warehouse: Path | None = None) -> dict:
    truth = pd.read_parquet(drive / "truth.parquet")
    if warehouse is None:
        tables = extract_video(drive / "video.mp4", progress=False)
        lm, pupils, flags = tables.landmarks, tables.pupils, tables.pruning_flags
    else:
        lm, pupils, flags = (
            pd.read_parquet(warehouse / t / f"driver={drive.name}" / "data.parquet")
            for t in ("landmarks", "pupils", "pruning_flags")
        )
    found = lm.face_found.to_numpy()
    xs = [f"x{i}" for i in range(N_LANDMARKS)]
    ys = [f"y{i}" for i in range(N_LANDMARKS)]
    t_xy = np.stack([truth[xs].to_numpy(), truth[ys].to_numpy()], axis=2)
    f_xy = np.stack([lm[xs].to_numpy(), lm[ys].to_numpy()], axis=2)
    iod = np.linalg.norm(t_xy[:, RIGHT_EYE].mean(1) - t_xy[:, LEFT_EYE].mean(1), axis=1)
    lm_err = np.linalg.norm(f_xy - t_xy, axis=2).mean(axis=1) / iod
    p_err = np.hypot(pupils.right_x - truth.right_pupil_x, pupils.right_y - truth.right_pupil_y) / iod
    easy = (np.abs(truth.face_yaw_to_camera) <= 25) & (truth.light == "normal")
    open_eye = found & (truth.eye_openness.to_numpy() > 0.6) & ~truth.lens_reflection.to_numpy()
    return {
        "frames": len(truth),
        "easy": int(easy.sum()),
        "easy_found": int((easy & found).sum()),
        "lm_err_sum": float(np.nansum(lm_err[found])),
        "found": int(found.sum()),
        "open": int(open_eye.sum()),
        "pupil_ok": int(((p_err <= 0.05) & open_eye).sum()),
        "pupil_found": int(flags.usable.sum()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--drives", type=Path, help="an existing rendered population")
    parser.add_argument("--warehouse", type=Path, help="score the tables already in this warehouse")
    parser.add_argument("--drivers", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        drives_dir = args.drives
        if drives_dir is None:
            drives_dir = Path(tmp)
            start = time.perf_counter()
            drives = render_population(
                args.drivers, args.seconds, args.seed, drives_dir, jobs=1, progress=False
            )
            wall = time.perf_counter() - start
            frames = sum(d.frames for d in drives)
            print(
                f"rendered {len(drives)} x {args.seconds:g} s on 1 core: "
                f"{frames / wall:.1f} frames/s per core"
            )
        rows = [
            score_drive(d, args.warehouse)
            for d in sorted(drives_dir.iterdir())
            if (d / "truth.parquet").is_file()
        ]
    s = {k: sum(r[k] for r in rows) for k in rows[0]}
    print(f"drives scored: {len(rows)}, frames: {s['frames']}")
    print(f"face found, |yaw| <= 25 deg and normal light : {s['easy_found'] / s['easy']:.1%} of {s['easy']}")
    print(f"mean landmark error / IOD (face found)        : {s['lm_err_sum'] / s['found']:.2%}")
    print(f"pupil error <= 0.05 IOD (open, unreflected eyes): {s['pupil_ok'] / s['open']:.1%} of {s['open']}")
    print(f"face found over all frames                    : {s['found'] / s['frames']:.1%}  (study 79.4%)")
    print(
        f"pupil found over all frames                   : {s['pupil_found'] / s['frames']:.1%}  (study 61.6%)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
