"""What to annotate next (issue 46): annotate drives in the model's ranked order or in random order.

For each population (a warehouse whose ``features`` hold rendered drives of distinct faces, e.g.
``gaze-pipeline synth --faces ../shared/realdata/pexels_pupils_dev`` then ``gaze-pipeline demo
--vision-only``), ``--test`` drivers are held out to score on and the others are the pool a lab
would annotate. Every order starts from the same ``--start`` drives. The *ranked* order then adds,
one at a time, the pool drive with the highest mean entropy of the current forest's votes
(``gaze_pipeline.ranking``, re-ranked after each addition, as a lab that reruns ``rank`` would);
each *random* order adds them in a random permutation. After each addition a head + eye forest of
the preset (scikit-learn, the deployable forest's draws) trains on the annotated drives, and the
every-decision accuracy on the test drivers is printed.

Printed per population: the accuracy curve of the ranked order and of each random order, and how
many annotated drives each order needs to come within ``--within`` points of the accuracy random
order reaches with the whole pool (the same forest for every order: the same drives), with the
random orders' spread.

    python benchmarks/annotation_ranking.py --warehouses /tmp/pop0/warehouse /tmp/pop1/warehouse
"""

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from gaze_pipeline.features import DEFAULT_NORMALISATION, NORMALISATIONS
from gaze_pipeline.learning import DEPLOYED_SALT, PRESETS, compared_features, normalise, train_on_drivers
from gaze_pipeline.ranking import frame_entropy
from gaze_pipeline.warehouse.partitions import read_partitions


def population(root: Path, preset) -> tuple[pd.DataFrame, pd.DataFrame, list[str]]:
    """The warehouse's features (raw, for training) and normalised (to predict), and the head + eye
    columns."""
    features = read_partitions(root, "features")
    features["driver"] = features.driver.astype(str)
    return features, normalise(features, preset.normalisation), compared_features(preset.eyelids)["head_eye"]


def run_order(features, normalised, columns, test, start, pool, preset, pick) -> list[float]:
    """Accuracy on ``test`` after each addition, from ``start`` until the pool is annotated;
    ``pick(forest, remaining)`` chooses the next drive."""
    annotated, remaining, curve = list(start), [d for d in pool if d not in start], []
    by_driver = {d: g for d, g in normalised.groupby("driver")}
    while True:
        forest, _ = train_on_drivers(features, annotated, preset, salt=DEPLOYED_SALT)
        accuracies = []
        for d in test:
            rows = by_driver[d][by_driver[d].region.notna()]
            accuracies.append(
                float(np.mean(forest.predict(rows[columns].to_numpy()) == rows.region.to_numpy()))
            )
        curve.append(float(np.mean(accuracies)))
        if not remaining:
            return curve
        chosen = pick(forest, remaining, by_driver)
        annotated.append(chosen)
        remaining.remove(chosen)


def needed(curve: list[float], start: int, target: float, within: float) -> int:
    """Annotated drives at the first point of ``curve`` within ``within`` of ``target``."""
    return start + next(i for i, a in enumerate(curve) if a >= target - within)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--warehouses", type=Path, nargs="+", required=True, help="one per population")
    parser.add_argument("--test", type=int, default=4, help="drivers held out to score on (default 4)")
    parser.add_argument("--start", type=int, default=2, help="drives every order starts from (default 2)")
    parser.add_argument("--random-orders", type=int, default=5)
    parser.add_argument("--within", type=float, default=0.01, help="accuracy margin, a share (default 0.01)")
    parser.add_argument("--preset", default="quick", choices=sorted(PRESETS))
    parser.add_argument("--seed", type=int, default=0, help="the split and the random orders")
    parser.add_argument(
        "--normalisation", choices=NORMALISATIONS, default=DEFAULT_NORMALISATION,
        help=f"feature normalisation (default {DEFAULT_NORMALISATION}, the evaluation assets' default; "
        "'paper' is the preset's own, on which these forests barely learn from more drives)",
    )  # fmt: skip
    args = parser.parse_args()
    preset = replace(PRESETS[args.preset], normalisation=args.normalisation)

    def ranked(forest, remaining, by_driver):
        scores = {
            d: frame_entropy(forest.predict_proba(by_driver[d][columns].to_numpy())).mean() for d in remaining
        }
        return max(remaining, key=lambda d: (scores[d], d))

    summary = []
    for k, root in enumerate(args.warehouses):
        features, normalised, columns = population(root, preset)
        rng = np.random.default_rng([args.seed, k])
        drivers = sorted(features.driver.unique())
        test = sorted(rng.choice(drivers, args.test, replace=False))
        pool = [d for d in drivers if d not in test]
        start = sorted(rng.choice(pool, args.start, replace=False))
        print(f"\n{root}: {len(drivers)} drivers; test {', '.join(test)}; pool {len(pool)}, "
              f"start {', '.join(start)}")  # fmt: skip
        curves = {"ranked": run_order(features, normalised, columns, test, start, pool, preset, ranked)}
        for r in range(args.random_orders):
            order_rng = np.random.default_rng([args.seed, k, r])
            curves[f"random {r + 1}"] = run_order(
                features, normalised, columns, test, start, pool, preset,
                lambda forest, remaining, by_driver, g=order_rng: str(g.choice(remaining)),
            )  # fmt: skip
        target = curves["random 1"][-1]
        counts = list(range(args.start, len(pool) + 1))
        print(pd.DataFrame(curves, index=pd.Index(counts, name="annotated")).map(lambda a: f"{100 * a:.1f}"))
        need = {name: needed(c, args.start, target, args.within) for name, c in curves.items()}
        randoms = np.array([v for n, v in need.items() if n != "ranked"])
        print(f"every-decision accuracy with the whole pool: {100 * target:.1f}%; drives needed to come "
              f"within {100 * args.within:g} points: ranked {need['ranked']}, random {randoms.mean():.1f} "
              f"(min {randoms.min()}, max {randoms.max()}, sd {randoms.std(ddof=1):.1f})")  # fmt: skip
        summary.append((root, need["ranked"], randoms.mean(), randoms.std(ddof=1), len(pool)))
    print("\npopulation  pool  ranked  random (mean +- sd)")
    for root, r, m, s, n in summary:
        print(f"{root}  {n}  {r}  {m:.1f} +- {s:.1f}")


if __name__ == "__main__":
    main()
