"""Inter-coder agreement against a coder who marks every transition late: the kappa-against-shift
curve (issue 46).

The first coder is the glances of rendered drives; the second is the same glances with every
transition moved by 0, 100, 200 and 400 ms (``gaze_pipeline.agreement.shifted_coding``). Printed per
shift over all drives: the per-frame Cohen's kappa (mean, min and max over drives), the percent
agreement, and the share of transitions that agree within the default tolerance. Without
``--drives`` the glances are the ones ``gaze-pipeline synth --drivers N --seconds S --seed K`` writes
into ``glances.csv`` (drawn from the same generator, without rendering the video: agreement reads
only the codes and the frame rate); with ``--drives DIR`` they are read from rendered drive folders.

    python benchmarks/agreement_shift.py                      # seeds 0 and 1, 8 drives of 60 s each
    python benchmarks/agreement_shift.py --drives data/drives # the glances.csv of rendered drives
"""

import argparse
from pathlib import Path

import numpy as np

from gaze_pipeline.agreement import TRANSITION_TOLERANCE_S, compare_codings, shifted_coding
from gaze_pipeline.annotations import DEFAULT_REGION_OF_LABEL, read_glances
from gaze_pipeline.synth import FPS, glance_sequence, plan_population, simulate_lighting


def planned_glances(drivers: int, seconds: float, seed: int) -> dict[str, object]:
    """The glances ``render_drive`` writes for each driver of ``synth --seed seed`` (its own
    generator, drawn in its order: the lighting first, then the glances)."""
    out = {}
    for spec in plan_population(drivers, seed, ["astronaut"]):
        rng = np.random.default_rng(spec.seed)
        light = simulate_lighting(rng, int(round(seconds * FPS)), FPS)
        out[f"seed{seed}/{spec.driver_id}"] = glance_sequence(rng, seconds, light.clear(spec.glasses), FPS)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--drives", type=Path, help="rendered drive folders (their glances.csv)")
    parser.add_argument("--drivers", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--shifts-ms", type=float, nargs="+", default=[0, 100, 200, 400])
    parser.add_argument("--regions", action="store_true", help="compare the 6 regions, not the 11 labels")
    args = parser.parse_args()
    if args.drives:
        codings = {p.parent.name: read_glances(p) for p in sorted(args.drives.glob("*/glances.csv"))}
        source = f"the glances.csv of {len(codings)} drives in {args.drives}"
    else:
        codings = {
            k: v for s in args.seeds for k, v in planned_glances(args.drivers, args.seconds, s).items()
        }
        source = f"synth's glances of {args.drivers} drives x {args.seconds:g} s, seeds {args.seeds}"
    mapping = DEFAULT_REGION_OF_LABEL if args.regions else None
    print(f"{source}; {'regions' if args.regions else 'labels'} at {FPS:g} frames/s; transitions agree "
          f"within {TRANSITION_TOLERANCE_S:g} s")  # fmt: skip
    print(
        f"{'shift ms':>8}  {'kappa mean':>10}  {'min':>6}  {'max':>6}  {'agree %':>7}  {'transitions %':>13}"
    )
    for shift in args.shifts_ms:
        results = [
            compare_codings(g, shifted_coding(g, shift / 1000), FPS, mapping=mapping)
            for g in codings.values()
        ]
        kappa = np.array([r.kappa for r in results])
        percent = np.mean([r.percent for r in results])
        matched = sum(r.transitions_matched for r in results)
        total = sum(r.transitions_a + r.transitions_b for r in results)
        print(f"{shift:8.0f}  {kappa.mean():10.4f}  {kappa.min():6.4f}  {kappa.max():6.4f}  {percent:7.2f}  "
              f"{100 * 2 * matched / total:13.1f}")  # fmt: skip


if __name__ == "__main__":
    main()
