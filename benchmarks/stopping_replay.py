"""The stopping rules replayed on a record of folds (issue 48): what the paper's table would have
been, and what it would have cost, had each rule stopped the repeats.

The record (``benchmarks/identities.py --record``; docs/results/paper-size/ holds every repeat of
26 folds at the paper's size, grown with ``paper_stop``) is replayed fold by fold, in the record's
order of drivers: each feature set's repeats are taken in their recorded order, and a rule stops
them as ``loso_fold`` would have (``learning.stopped_sets``; ``table_stop`` sees the folds the
replay grew before). A rule that asks for more repeats than the record holds gets what it holds
(said as "ran out"). Per headline figure and rule it writes ``figure, rule, value, full_record,
difference, hours`` (percentage points, the r's as they are; hours of forests at each fold's
recorded seconds per forest) to ``--csv``, and prints the table. Then it replays ``--orders``
random orders (each set's repeats shuffled within its fold, and the folds' order shuffled) and
prints each figure's median and 95% range per rule; with ``--subsets``, random halves of the folds,
each replayed against the full record's table over the same drivers (the rule on populations it
was not written for).

    python benchmarks/stopping_replay.py --record docs/results/paper-size --csv replay.csv
    python benchmarks/stopping_replay.py --record docs/results/paper-size --csv replay.csv \\
        --orders 40 --subsets 20
    # sensitivity: other constants beside table_stop's (their rows are printed, not in the CSV)
    python benchmarks/stopping_replay.py --record docs/results/paper-size --csv replay.csv \\
        --orders 20 --stop-spread 0.1,0.3 --min-folds 2,3 --two-pass
"""

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from gaze_pipeline.learning import PRESETS, driver_means, stopped_sets, table_precision

sys.path.insert(0, str(Path(__file__).resolve().parent))
from identities import owlness_path, paper_table  # noqa: E402  (the record's own table)

#: The headline figures: CSV name, :func:`paper_table` key, and the factor to points (1: an r).
FIGURES = (
    ("kept_accuracy_head", "kept accuracy, head", 100),
    ("kept_accuracy_head_eye", "kept accuracy, head + eye", 100),
    ("kept_share_head", "kept share, head", 100),
    ("kept_share_head_eye", "kept share, head + eye", 100),
    ("every_accuracy_head", "every decision, head", 100),
    ("every_accuracy_head_eye", "every decision, head + eye", 100),
    ("increase_owls", "owl increase, every decision", 100),
    ("increase_lizards", "lizard increase, every decision", 100),
    ("r_every", "r(owlness, increase), every decision", 1),
    ("r_kept", "r(owlness, increase), kept", 1),
)
#: The rules compared: ``paper_stop`` (the record's own) and ``table_stop``.
RULES = ("table_stop", "paper_stop")
SETS = ("head", "head_eye")


@dataclasses.dataclass(frozen=True)
class Record:
    """A record of folds: every repeat's ``loso_folds`` row (with ``driver``), the population's
    owlness, and each fold's seconds per forest (its wall seconds over its forests)."""

    rows: pd.DataFrame
    owl: pd.DataFrame
    forest_seconds: pd.Series

    @classmethod
    def read(cls, folder: Path, normalisation: str = "driver_median") -> "Record":
        meta = json.loads((folder / f"identities_folds_{normalisation}.json").read_text())
        rows = pd.read_parquet(folder / f"identities_folds_{normalisation}.parquet")
        rows = rows.assign(driver=rows.driver.astype(str), repeat=rows.repeat.astype(int))
        seconds = pd.Series(meta["seconds"], dtype=float) / rows.groupby("driver").size()
        return cls(rows, pd.read_parquet(owlness_path(folder)), seconds)

    def subset(self, drivers: list[str]) -> "Record":
        return Record(self.rows[self.rows.driver.isin(drivers)], self.owl, self.forest_seconds)


def replay(
    record: Record,
    preset,
    drivers: list[str],
    rng: np.random.Generator | None = None,
    before: list[dict] | None = None,
    two_pass: bool = False,
):
    """The record's folds of ``drivers`` in that order, each feature set's repeats in recorded order
    (or shuffled by ``rng``), stopped by ``preset``'s rule as ``loso_fold`` stops them (``before``:
    rows of folds grown before these, which the rule sees too).

    With ``two_pass``, a schedule the pipeline does not have: every fold first grows the rule's
    ``min_repeats`` (which it never stops before), then each fold in turn goes on, its rule seeing
    every other fold's rows so far.

    Returns
    -------
    (rows, hours, ran_out) : DataFrame, float, list of (driver, feature set)
        The rows grown (repeats renumbered 0..n-1 in the order grown), their hours of forests, and
        the sets whose rule asked for more repeats than the record holds.
    """
    recorded = {}
    for driver in drivers:
        fold = record.rows[record.rows.driver == driver].sort_values("repeat")
        for fs in SETS:
            part = fold[fold.features == fs].to_dict("records")
            order = rng.permutation(len(part)) if rng is not None else range(len(part))
            recorded[(driver, fs)] = [part[i] | {"repeat": k} for k, i in enumerate(order)]
    grown = {d: [] for d in drivers}
    if two_pass:
        for d in drivers:
            grown[d] = [r for fs in SETS for r in recorded[(d, fs)][: preset.min_repeats]]
    ran_out = []
    for driver in drivers:
        # As loso_fold: the rule sees the folds grown before this one (with two_pass, every other).
        seen = (before or []) + [r for d in drivers if d != driver for r in grown[d]]
        others = driver_means(seen) if seen and preset.stop_spread is not None else None
        rows = grown[driver]
        count = {fs: sum(r["features"] == fs for r in rows) for fs in SETS}
        for repeat in range(preset.repeats):
            stopped = stopped_sets(preset, rows, others)
            todo = [fs for fs in SETS if count[fs] == repeat and fs not in stopped]
            if not todo:
                if all(n <= repeat for n in count.values()):
                    break
                continue  # repeats the first pass already holds
            for fs in todo:
                if repeat >= len(recorded[(driver, fs)]):
                    ran_out.append((driver, fs))
                    continue
                rows.append(recorded[(driver, fs)][repeat])
                count[fs] += 1
    out = pd.DataFrame([r for d in drivers for r in grown[d]])
    hours = float((out.groupby("driver").size() * record.forest_seconds).dropna().sum() / 3600)
    return out, hours, ran_out


def figures(rows: pd.DataFrame, owl: pd.DataFrame) -> dict[str, float]:
    """The headline figures of :data:`FIGURES` from fold rows (points; the r's as they are)."""
    table = paper_table(rows, owl)
    return {name: factor * float(table[key]) for name, key, factor in FIGURES}


def with_spread(preset, stop_spread: float):
    return dataclasses.replace(preset, stop_spread=stop_spread)


def _replay(record: Record, rule: str, preset, drivers: list[str], rng=None):
    """:func:`replay`, in two passes for a rule whose name says so."""
    return replay(record, preset, drivers, rng, two_pass=rule.endswith(TWO_PASS))


#: The suffix of a rule replayed in two passes (``--two-pass``).
TWO_PASS = ", two passes"


def replay_table(record: Record, rules: dict) -> tuple[pd.DataFrame, dict]:
    """Per figure and rule: ``figure, rule, value, full_record, difference, hours``; and per rule its
    forests and the sets that ran out of record."""
    drivers = sorted(record.rows.driver.unique())
    full = figures(record.rows, record.owl)
    out, about = [], {}
    for rule, preset in rules.items():
        rows, hours, ran_out = _replay(record, rule, preset, drivers)
        mine = figures(rows, record.owl)
        # The replayed table's own precision: its forests' standard error beside the drivers'.
        noise = table_precision(rows)
        about[rule] = {"forests": len(rows), "hours": hours, "ran_out": ran_out,
                       "forests_se": noise.forests_se.max(), "ratio": noise.ratio.max()}  # fmt: skip
        for name, _, _ in FIGURES:
            out.append({"figure": name, "rule": rule, "value": mine[name], "full_record": full[name],
                        "difference": mine[name] - full[name], "hours": hours})  # fmt: skip
    return pd.DataFrame(out), about


def random_orders(record: Record, rules: dict, orders: int, seed: int, shuffle: str = "both") -> pd.DataFrame:
    """``orders`` replays per rule with each set's repeats and the folds' order shuffled (``shuffle``:
    ``both``, or only ``folds`` or ``repeats``): one row per (order, rule) with each figure's
    difference from the full record, the hours and forests."""
    full = figures(record.rows, record.owl)
    drivers = sorted(record.rows.driver.unique())
    out = []
    for k in range(orders):
        for rule, preset in rules.items():
            rng = np.random.default_rng([seed, k])  # the same orders for every rule
            order = list(rng.permutation(drivers)) if shuffle != "repeats" else drivers
            rows, hours, ran_out = _replay(record, rule, preset, order, rng if shuffle != "folds" else None)
            mine = figures(rows, record.owl)
            about = {"order": k, "rule": rule, "hours": hours, "forests": len(rows), "ran_out": len(ran_out)}
            out.append(about | {name: mine[name] - full[name] for name, _, _ in FIGURES})
    return pd.DataFrame(out)


def subsets(record: Record, rules: dict, n: int, seed: int) -> pd.DataFrame:
    """``n`` random halves of the folds, each replayed (recorded order of repeats) against the full
    record's table over the same drivers: one row per (subset, rule) with each figure's
    difference."""
    drivers = sorted(record.rows.driver.unique())
    out = []
    for k in range(n):
        rng = np.random.default_rng([seed, 1000 + k])
        half = sorted(rng.choice(drivers, len(drivers) // 2, replace=False))
        part = record.subset(half)
        full = figures(part.rows, part.owl)
        for rule, preset in rules.items():
            rows, hours, _ = _replay(part, rule, preset, half)
            mine = figures(rows, part.owl)
            out.append({"subset": k, "rule": rule, "hours": hours}
                       | {name: mine[name] - full[name] for name, _, _ in FIGURES})  # fmt: skip
    return pd.DataFrame(out)


def spread_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per rule and figure: the median difference, the 2.5th and 97.5th percentiles (the 95% range),
    its width, and the largest |difference|; hours likewise."""
    out = []
    for rule, g in runs.groupby("rule", sort=False):
        for name in [f for f, _, _ in FIGURES] + ["hours"]:
            v = g[name].to_numpy(float)
            lo, mid, hi = np.nanpercentile(v, [2.5, 50, 97.5])
            largest = np.nanmax(np.abs(v)) if name != "hours" else np.nan
            out.append({"rule": rule, "figure": name, "median": mid, "2.5%": lo, "97.5%": hi,
                        "width": hi - lo, "max |difference|": largest})  # fmt: skip
    return pd.DataFrame(out)


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--record", type=Path, required=True, help="folder of a record (identities.py --record)"
    )
    parser.add_argument("--csv", type=Path, required=True, help="write the replay table here")
    parser.add_argument(
        "--normalisation", default="driver_median", help="the record's (default driver_median)"
    )
    parser.add_argument("--orders", type=int, default=20, help="random orders to replay (default 20)")
    parser.add_argument(
        "--subsets", type=int, default=0, help="random halves of the folds to replay (default 0)"
    )
    parser.add_argument("--seed", type=int, default=48, help="seed of the random orders (default 48)")
    parser.add_argument(
        "--shuffle", choices=("both", "folds", "repeats"), default="both",
        help="what the random orders shuffle: each set's repeats and the folds' order (default), or one",
    )  # fmt: skip
    parser.add_argument(
        "--stop-spread", default="",
        help="comma-separated other stop_spread values to replay beside table_stop's (a sensitivity check)",
    )  # fmt: skip
    parser.add_argument(
        "--min-folds", default="",
        help="comma-separated other min_folds values to replay beside table_stop's (a sensitivity check)",
    )  # fmt: skip
    parser.add_argument(
        "--two-pass", action="store_true",
        help="also replay table_stop in two passes (every fold's first 5 repeats, then each fold on): "
        "a schedule the pipeline does not have",
    )  # fmt: skip
    args = parser.parse_args()
    if not (args.record / f"identities_folds_{args.normalisation}.json").is_file():
        print(
            f"{args.record}: no identities_folds_{args.normalisation}.json (a record of folds?)",
            file=sys.stderr,
        )
        return 2
    record = Record.read(args.record, args.normalisation)
    rules = {rule: PRESETS[rule] for rule in RULES}
    for value in filter(None, args.stop_spread.split(",")):
        rules[f"table_stop, stop_spread {float(value):g}"] = with_spread(PRESETS["table_stop"], float(value))
    if args.two_pass:
        rules["table_stop" + TWO_PASS] = PRESETS["table_stop"]
    for value in filter(None, args.min_folds.split(",")):
        rules[f"table_stop, min_folds {int(value)}"] = dataclasses.replace(
            PRESETS["table_stop"], min_folds=int(value)
        )
    start = time.perf_counter()
    table, about = replay_table(record, rules)
    main_table = table[table.rule.isin(RULES)]
    args.csv.parent.mkdir(parents=True, exist_ok=True)
    main_table.to_csv(args.csv, index=False, float_format="%.4f")
    recorded = (record.rows.groupby("driver").size() * record.forest_seconds).sum() / 3600
    print(f"record {args.record}: {record.rows.driver.nunique()} folds, {len(record.rows)} forests, "
          f"{recorded:.2f} h\n")  # fmt: skip
    print(table.to_markdown(index=False, floatfmt=".3f"))
    print()
    for rule, a in about.items():
        ran = ", ".join(f"{d} {fs}" for d, fs in a["ran_out"]) or "none"
        print(f"{rule}: {a['forests']} forests, {a['hours']:.2f} h; the forests' standard error of a "
              f"figure at most {100 * a['forests_se']:.2f} points, {a['ratio']:.2f} of the drivers'; "
              f"ran out of record: {ran}")  # fmt: skip
    print(f"(written to {args.csv}; {time.perf_counter() - start:.0f} s)\n")
    if args.orders:
        runs = random_orders(record, rules, args.orders, args.seed, args.shuffle)
        what = {"both": "each set's repeats and the folds' order", "folds": "the folds' order",
                "repeats": "each set's repeats"}[args.shuffle]  # fmt: skip
        print(f"{args.orders} random orders ({what} shuffled): differences from the full record\n")
        print(spread_table(runs).to_markdown(index=False, floatfmt=".2f"))
        print("\nsets that ran out of record, per order: "
              + ", ".join(f"{r} {g.ran_out.median():.0f} (max {g.ran_out.max()})"
                          for r, g in runs.groupby("rule", sort=False)) + "\n")  # fmt: skip
    if args.subsets:
        runs = subsets(record, rules, args.subsets, args.seed)
        print(f"{args.subsets} random halves of the folds, each against the full record's table over its "
              "drivers\n")  # fmt: skip
        print(spread_table(runs).to_markdown(index=False, floatfmt=".2f"))
    print(f"\n{time.perf_counter() - start:.0f} s in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
