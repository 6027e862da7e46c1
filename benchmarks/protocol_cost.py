"""What the paper's protocol costs at full size, and what each faster path costs and changes.

    python benchmarks/protocol_cost.py --warehouse DIR [--folds 2] [--repeats 1] [--trees 2000]
        [--jobs 2] [--engines sklearn,ydf,onedal,onedal_hist]
        [--pilot-trees 200 --pilot-repeats 8 --pilot-folds 4] [--population 40]
    python benchmarks/protocol_cost.py --warehouse DIR --agreement --folds 8 --repeats 5 [--trees 2000]
    python benchmarks/protocol_cost.py --warehouse DIR --stop-sample --drivers d012,d025 --repeats 5
        --engines onedal [--save DIR] [--forest-seconds S]

Cost: times a sample of folds x repeats x both feature sets at the paper's forest size (2000 trees,
depth 25), each forest in its own process so its peak resident memory is its own, and extrapolates
to the whole protocol on this warehouse (every eligible driver x 100 repeats x 2 feature sets) and,
scaled by training frames, to a population of ``--population`` drivers. Paths, in one run:

- ``paper, as today``: one scikit-learn forest held whole (the fold asset before chunking);
- ``paper``: scikit-learn grown 200 trees at a time, each chunk voting and dropped (the same
  decisions, bit for bit);
- ``paper_stop``: the same forests, each feature set of each fold repeating until the standard
  error of its mean accuracy is under 0.5 points (5 to 100 repeats; the repeats needed per driver
  and set come from the standard deviation over repeats measured in the sample, or in a pilot with
  ``--pilot-trees``);
- ``ydf``, ``onedal``, ``onedal_hist`` and each ``+ stop``: Yggdrasil's random forest, Intel oneDAL's
  (scikit-learn's algorithm in another implementation), and oneDAL's over 256 histogram bins per
  feature; other forests, so see --agreement.

Core-hours are wall time x cores given to the forest, on this (possibly shared) machine.
``--agreement`` runs the exact protocol and each other engine of ``--engines`` on the same folds,
repeats and draws, and prints overall accuracy and kept share per feature set, and the correlation of
the per-driver increase, against the issue's criteria. ``--stop-sample`` grows the sampled folds
(``--drivers``, or ``--folds`` evenly spaced) at full size and prints, per driver and feature set, the
spread of accuracy over repeats and the repeats the stopping rule needs with it, then the whole
``paper_stop`` protocol's forests and hours: the sampled drivers at their measured need, the others
at the need their stored ``loso_folds`` results imply, and at the minimum of 5 (a lower bound), and
what the sample would cost had both sets repeated until both settle (the rule before each set
stopped on its own). With ``--repeats`` of 5 or more the sample runs ``paper_stop``'s rule itself
(the same draws): a set the rule stops needs the repeats it ran, measured; a set still unsettled
at ``--repeats`` is estimated from its spread. ``--save`` makes both modes resumable: each fold
is saved per engine and read back, or grown on from its last repeat when ``--repeats`` asks for
more.
"""

import argparse
import json
import math
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from _common import MIN_REPEATS, REPEATS, STOP_SE, peak_mb, run_child, warehouse_eligible, warehouse_features


def child(spec: dict) -> dict:
    """One forest of one repeat of one fold, as the fold asset grows it; its wall time, peak memory,
    size on disk and score."""
    from gaze_pipeline.learning import (
        Preset,
        compared_features,
        decide_proba,
        fold_data,
        forest_votes,
        repeat_draws,
        score_repeat,
        train_forest,
    )

    warehouse = Path(spec["warehouse"])
    features = warehouse_features(warehouse)
    train, test = fold_data(features, spec["driver"], warehouse_eligible(warehouse))
    preset = Preset(n_estimators=spec["trees"], engine=spec["engine"])
    train_idx, test_idx, seed = repeat_draws(preset, spec["driver"], spec["repeat"], train, test)
    columns = compared_features()[spec["features"]]
    X, y = train[columns].to_numpy()[train_idx], train.region.to_numpy()[train_idx]
    X_test = test[columns].to_numpy()
    sizes = []
    start = time.perf_counter()
    if spec["mode"] == "whole":
        forest = train_forest(X, y, preset, seed, n_jobs=spec["jobs"])
        classes, proba = forest.classes_, forest.predict_proba(X_test)
        wall = time.perf_counter() - start
        peak = peak_mb()
        with tempfile.TemporaryDirectory() as tmp:
            pickle.dump(forest, open(Path(tmp, "f.pkl"), "wb"), protocol=pickle.HIGHEST_PROTOCOL)
            sizes.append(Path(tmp, "f.pkl").stat().st_size)
    else:

        def measure(part) -> None:
            if spec["engine"] == "ydf":
                sizes.append(len(part.model.serialize()))
            else:
                sizes.append(len(pickle.dumps(part, protocol=pickle.HIGHEST_PROTOCOL)))

        classes, proba = forest_votes(X, y, X_test, preset, seed, n_jobs=spec["jobs"], on_chunk=measure)
        wall = time.perf_counter() - start  # includes measuring the chunks' sizes, a small share
        peak = peak_mb()
    natural = decide_proba(classes, proba, preset.confidence_threshold)
    from gaze_pipeline.learning import Decisions

    balanced = Decisions(natural.region[test_idx], natural.confidence[test_idx], natural.kept[test_idx])
    row = score_repeat(
        spec["driver"], spec["repeat"], spec["features"], test.region.to_numpy()[test_idx], balanced,
        natural.kept, 1, 30.0,
    )  # fmt: skip
    return {
        "wall_s": wall,
        "peak_mb": peak,
        "model_mb": sum(sizes) / 1e6,
        "training_frames": len(train_idx),
        "accuracy": row["accuracy"],
        "kept_share": row["kept_share"],
        "accuracy_all": row["accuracy_all"],
    }


def repeats_needed(acc: pd.Series) -> int:
    """Repeats the stopping rule would run for a feature set of a fold whose per-repeat accuracy
    spread is that of ``acc`` (the standard deviation over repeats; undefined spread: the cap)."""
    acc = acc.dropna()
    if len(acc) < 2:
        return REPEATS
    sd = acc.std(ddof=1)
    return int(min(REPEATS, max(MIN_REPEATS, math.ceil((sd / STOP_SE) ** 2))))


def stop_needs(results: pd.DataFrame) -> pd.DataFrame:
    """Per driver and feature set (the index), the repeats the stopping rule needs (each set stops on
    its own), ``repeats needed``: where the rule stops the set within the repeats grown (``rule
    stopped``), the repeat it stops at; else the estimate from their spread."""
    from gaze_pipeline.learning import settled

    g = results.sort_values("repeat", kind="stable").groupby(["driver", "features"])
    out = pd.DataFrame({"repeats needed": g.accuracy.apply(repeats_needed), "rule stopped": False})
    for (driver, fs), rows in g:
        rows = rows.to_dict("records")
        stop = next(
            (k for k in range(MIN_REPEATS, len(rows) + 1) if settled(rows[:k], STOP_SE, MIN_REPEATS)), None
        )
        if stop is not None:
            out.loc[(driver, fs)] = stop, True  # measured, not estimated
        elif len(rows) >= MIN_REPEATS:  # unsettled after these: more, whatever the spread says
            need = max(out.loc[(driver, fs), "repeats needed"], min(REPEATS, len(rows) + 1))
            out.loc[(driver, fs), "repeats needed"] = need
    return out


def pilot(warehouse: Path, eligible: list[str], args) -> pd.DataFrame:
    from gaze_pipeline.learning import Preset, loso_fold

    features = warehouse_features(warehouse)
    preset = Preset(n_estimators=args.pilot_trees, repeats=args.pilot_repeats, engine=args.pilot_engine)
    folds = eligible[:: max(1, len(eligible) // args.pilot_folds)][: args.pilot_folds]
    return pd.concat(
        [loso_fold(features, d, eligible, preset, 1, n_jobs=args.jobs) for d in folds], ignore_index=True
    )


def cost(args) -> int:
    from gaze_pipeline.learning import ENGINES

    warehouse = args.warehouse
    eligible = warehouse_eligible(warehouse)
    folds = _sampled_folds(eligible, args)
    engines = args.engines.split(",")
    print(
        f"warehouse {warehouse}: {len(eligible)} eligible drivers; sample: folds {', '.join(folds)} x "
        f"{args.repeats} repeat(s) x 2 feature sets at {args.trees} trees, depth 25, {args.jobs} core(s) "
        f"per forest; load average at start {os.getloadavg()[0]:.1f}",
        flush=True,
    )
    rows = []
    base = {"warehouse": str(warehouse), "trees": args.trees, "jobs": args.jobs}
    specs = []
    if not args.skip_whole:
        specs.append(base | {"driver": folds[0], "repeat": 0, "features": "head_eye", "engine": "sklearn",
                             "mode": "whole"})  # fmt: skip
    for driver in folds:
        for repeat in range(args.repeats):
            for fs in ("head", "head_eye"):
                for engine in engines:
                    specs.append(base | {"driver": driver, "repeat": repeat, "features": fs,
                                         "engine": engine, "mode": "chunked"})  # fmt: skip
    for spec in specs:
        r = run_child(__file__, spec) | spec
        rows.append(r)
        print(
            f"  {r['engine']:7s} {r['mode']:7s} fold {r['driver']} repeat {r['repeat']} {r['features']:8s}: "
            f"{r['wall_s']:6.1f} s, peak {r['peak_mb']:5.0f} MB, {r['model_mb']:6.0f} MB on disk, "
            f"accuracy {r['accuracy']:.3f}, kept {r['kept_share']:.3f} "
            f"({r['training_frames']} training frames)",
            flush=True,
        )
    df = pd.DataFrame(rows)
    chunked = df[df["mode"] == "chunked"]
    # Stopping rule: repeats needed per driver, from the spread over repeats at this forest size
    # when the sample has enough repeats, else from the pilot.
    need, source = None, ""
    if args.pilot_trees:
        p = pilot(warehouse, eligible, args)
        need = stop_needs(p)["repeats needed"]
        source = (
            f"pilot: {args.pilot_engine} {args.pilot_trees} trees x {args.pilot_repeats} repeats on "
            f"{p.driver.nunique()} folds"
        )
    elif args.repeats >= 3:
        need = stop_needs(chunked[chunked.engine == "sklearn"])["repeats needed"]
        source = f"sample: sklearn {args.trees} trees x {args.repeats} repeats"
    if need is not None:
        print(f"stopping rule (SE < {STOP_SE:.1%} for each feature set, {MIN_REPEATS}-{REPEATS} repeats), "
              f"repeats needed per driver, head / head + eye ({source}):")  # fmt: skip
        print("  " + ", ".join(f"{d}: {n['head']}/{n['head_eye']}" for d, n in need.unstack().iterrows()))
    # Per fold-repeat of both sets: the mean over feature sets of the repeats each needs.
    mean_repeats = float(need.mean()) if need is not None else float("nan")

    frames = float(chunked.training_frames.mean())
    scale = 1.0
    if args.population:
        # Training frames grow with the drivers trained on; tree growing is ~ n log n in them.
        n1 = frames * (args.population - 1) / (len(eligible) - 1)
        scale = (n1 * math.log(n1)) / (frames * math.log(frames))

    def line(name, engine, mode, repeats, note):
        sel = df[(df.engine == engine) & (df["mode"] == mode)]
        if sel.empty:
            return None
        per_repeat = 2 * float(sel.groupby("features").wall_s.mean().mean())  # both feature sets
        core_h = len(eligible) * repeats * per_repeat * args.jobs / 3600
        out = {
            "path": name,
            "repeats": repeats,
            "s per forest": per_repeat / 2,
            "core-h (this warehouse)": core_h,
            "wall h (2 cores)": core_h / 2,
            "peak MB / worker": float(sel.peak_mb.max()),
            "2000-tree model MB": float(sel.model_mb.max()),
            "statistic": note,
        }
        if args.population:
            out[f"core-h ({args.population} drivers)"] = (
                args.population * repeats * per_repeat * args.jobs * scale / 3600
            )
        return out

    lines = [
        line("paper, as today (one forest held whole)", "sklearn", "whole", REPEATS, "exact"),
        line("paper (chunks of 200 trees, dropped)", "sklearn", "chunked", REPEATS, "exact, bit for bit"),
        line("paper_stop (chunks + stopping rule)", "sklearn", "chunked", mean_repeats,
             "exact forests; first repeats of paper"),
    ]  # fmt: skip
    for engine in [e for e in ENGINES if e != "sklearn"]:  # other implementations and draws: --agreement
        lines.append(line(f"{engine} (chunks)", engine, "chunked", REPEATS, "other forests"))
        lines.append(line(f"{engine} + stopping rule", engine, "chunked", mean_repeats, "other forests"))
    table = pd.DataFrame([x for x in lines if x is not None])
    print()
    print(f"mean training frames per forest {frames:.0f}; load average now {os.getloadavg()[0]:.1f}")
    if args.population:
        print(
            f"{args.population}-driver column: per-forest cost scaled by training frames x log ({scale:.2f}x)"
        )
    print(table.to_markdown(index=False, floatfmt=".1f"))
    sample = chunked.groupby(["engine", "features"])[["accuracy", "kept_share", "accuracy_all"]].mean()
    print("\nsample means (the same folds and repeats):")
    print(sample.to_markdown(floatfmt=".3f"))
    return 0


def grow_folds(
    eligible: list[str], folds: list[str], engines: list[str], args, rule: bool = False
) -> tuple[dict[str, pd.DataFrame], dict[str, float]]:
    """``loso_fold`` at ``--trees`` x ``--repeats`` for each fold and engine, fold by fold (a run
    stopped early leaves paired folds); each fold saved under ``--save/<engine>/<driver>.parquet``
    and read back instead of grown again, or grown on from its last repeat when ``--repeats`` asks
    for more. With ``rule`` (and ``--repeats`` at least 5) ``paper_stop``'s stopping rule ends a
    fold where that preset would end it. The results per engine, and the seconds per forest of each
    engine that grew any in this run."""
    from gaze_pipeline.learning import Preset, loso_fold
    from gaze_pipeline.warehouse.atomic import write_atomic

    features = warehouse_features(args.warehouse)
    stop = dict(stop_se=STOP_SE, min_repeats=MIN_REPEATS) if rule and args.repeats >= MIN_REPEATS else {}
    parts = {e: [] for e in engines}
    seconds, grown = dict.fromkeys(engines, 0.0), dict.fromkeys(engines, 0)
    for d in folds:
        for engine in engines:
            saved = args.save / engine / f"{d}.parquet" if args.save else None
            done = pd.read_parquet(saved) if saved is not None and saved.exists() else None
            if done is not None and done.groupby("features").size().min() >= args.repeats:
                parts[engine].append(done)
                continue
            preset = Preset(n_estimators=args.trees, repeats=args.repeats, engine=engine, **stop)
            start = time.perf_counter()
            result = loso_fold(features, d, eligible, preset, 1, n_jobs=args.jobs, done=done)
            parts[engine].append(result)
            new = len(result) - (0 if done is None else len(done))
            if not new:  # the rule had already stopped this fold
                continue
            seconds[engine] += time.perf_counter() - start
            grown[engine] += new
            if saved is not None:
                write_atomic(saved, result.to_parquet)
            print(f"  fold {d}, {engine}: repeats {result.groupby('features').size().to_dict()}; "
                  f"{seconds[engine] / grown[engine]:.1f} s per forest so far", flush=True)  # fmt: skip
    for engine in engines:
        if grown[engine]:
            print(f"  {engine}: {seconds[engine]:.0f} s for {grown[engine]} forests, "
                  f"{seconds[engine] / grown[engine]:.1f} s per forest", flush=True)  # fmt: skip
    results = {e: pd.concat(p, ignore_index=True) for e, p in parts.items()}
    return results, {e: seconds[e] / grown[e] for e in engines if grown[e]}


def _sampled_folds(eligible: list[str], args) -> list[str]:
    """The folds a run samples: ``--drivers`` (each must be eligible), or ``--folds`` evenly spaced."""
    if not args.drivers:
        return eligible[:: max(1, len(eligible) // args.folds)][: args.folds]
    folds = args.drivers.split(",")
    missing = sorted(set(folds) - set(eligible))
    if missing:
        raise SystemExit(f"{args.warehouse}: not eligible drivers: {', '.join(missing)}")
    return folds


def agreement(args) -> int:
    """The exact protocol (scikit-learn) and each other engine of ``--engines`` on the same folds,
    repeats and draws."""
    from gaze_pipeline.evaluation import overall

    eligible = warehouse_eligible(args.warehouse)
    folds = _sampled_folds(eligible, args)
    engines = ["sklearn"] + [e for e in args.engines.split(",") if e != "sklearn"]
    print(f"agreement: {len(folds)} folds x {args.repeats} repeats x 2 feature sets at {args.trees} trees, "
          f"{args.jobs} cores per forest, engines {', '.join(engines)}", flush=True)  # fmt: skip
    results, _ = grow_folds(eligible, folds, engines, args)
    rows = []
    for engine, res in results.items():
        o = overall(res).set_index("features")
        per = res.groupby(["driver", "features"]).accuracy.mean().unstack()
        rows.append(
            {"engine": engine}
            | {f"accuracy {fs}": o.loc[fs, "accuracy"] for fs in ("head", "head_eye")}
            | {f"kept share {fs}": res[res.features == fs].kept_share.mean() for fs in ("head", "head_eye")}
            # Over every decision, none dropped: defined for every driver, however few decisions
            # it keeps.
            | {f"every decision {fs}": o.loc[fs, "accuracy_all"] for fs in ("head", "head_eye")}
            | {"increase": (per["head_eye"] - per["head"]).mean()}
        )
    table = pd.DataFrame(rows).set_index("engine")
    print(table.to_markdown(floatfmt=".3f"))
    per_driver = {e: r.groupby(["driver", "features"]).accuracy.mean().unstack() for e, r in results.items()}
    inc = pd.concat({e: p["head_eye"] - p["head"] for e, p in per_driver.items()}, axis=1).dropna()
    for engine in engines[1:]:
        diff = (table.loc[engine] - table.loc["sklearn"]).abs()
        r = float(np.corrcoef(inc.sklearn, inc[engine])[0, 1]) if len(inc) >= 3 else float("nan")
        accuracy, kept = diff.filter(like="accuracy").max(), diff.filter(like="kept").max()
        ok = accuracy <= 0.01 and kept <= 0.01 and r >= 0.9
        print(f"{engine}: largest |difference| in overall accuracy {accuracy:.3f}, in kept share {kept:.3f}; "
              f"per-driver increase r = {r:.3f} over {len(inc)} drivers; agreement criteria (each within "
              f"1 point, r >= 0.9): {'met' if ok else 'NOT met'}")  # fmt: skip
    return 0


def stop_sample(args) -> int:
    """The stopping rule's repeats at full forest size: the sampled folds grown with each engine of
    ``--engines``, the repeats each driver and feature set needs (:func:`stop_needs`), and what the
    whole ``paper_stop`` protocol on this warehouse costs with them."""
    warehouse = args.warehouse
    eligible = warehouse_eligible(warehouse)
    folds = _sampled_folds(eligible, args)
    engines = args.engines.split(",")
    print(f"stopping rule at {args.trees} trees: {len(folds)} fold(s) ({', '.join(folds)}) x {args.repeats} "
          f"repeats x 2 feature sets, engines {', '.join(engines)}", flush=True)  # fmt: skip
    results, measured = grow_folds(eligible, folds, engines, args, rule=True)
    # The other drivers: the forests their stored results imply, summed over the sets (whatever
    # preset wrote them; a small forest spreads more over repeats, so mostly an overestimate),
    # else the minimum.
    stored = warehouse / "loso_folds"
    others = (
        stop_needs(pd.read_parquet(stored))["repeats needed"].groupby("driver").sum()
        if stored.exists()
        else pd.Series()
    )
    for engine, res in results.items():
        g = res.groupby(["driver", "features"])
        table = pd.DataFrame({
            "repeats": g.size(),
            "kept decisions / repeat": g.kept_decisions.mean(),
            "repeats with a kept decision": g.accuracy.count(),
            "accuracy": g.accuracy.mean(),
            "sd over repeats": g.accuracy.std(ddof=1),
        }).join(stop_needs(res))  # fmt: skip
        need = table["repeats needed"]
        print(f"\n{engine}:")
        print(table.round(4).to_markdown(floatfmt="g"))
        seconds = args.forest_seconds or measured.get(engine)
        if seconds is None:
            print("(no forest grown in this run and no --forest-seconds: no hours)")
            continue
        sampled = need.groupby("driver").sum()  # forests: each set repeats on its own
        rest = [d for d in eligible if d not in sampled.index]
        stored_rest = others.reindex(rest).fillna(2 * MIN_REPEATS)
        h = seconds / 3600
        low = sampled.sum() + 2 * MIN_REPEATS * len(rest)
        # Had both sets repeated until both settle: at least the later set's stop, for both.
        together = 2 * need.groupby("driver").max().sum()
        print(f"paper_stop on {len(eligible)} drivers at {seconds:.1f} s per forest ({args.jobs} cores), "
              f"each feature set repeating until its own mean settles:")  # fmt: skip
        print(f"  the {len(sampled)} sampled folds: {sampled.sum()} forests, {sampled.sum() * h:.1f} h "
              f"({int(table['rule stopped'].sum())} of {len(need)} feature sets stopped by the rule, the "
              f"others estimated from their spread; at least {together} forests, {together * h:.1f} h, had "
              f"both sets repeated until both settle)")  # fmt: skip
        if len(others):
            total = sampled.sum() + stored_rest.sum()
            print(f"  the other {len(rest)} by their stored results: {stored_rest.sum():.0f} forests; "
                  f"in all {total:.0f} forests, {total * h:.1f} h")  # fmt: skip
        print(f"  the other {len(rest)} at the minimum of {MIN_REPEATS} repeats: in all at least {low:.0f} "
              f"forests, {low * h:.1f} h")  # fmt: skip
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--warehouse", type=Path, default=Path("data/warehouse"))
    parser.add_argument("--folds", type=int, default=2, help="held-out drivers sampled (default 2)")
    parser.add_argument(
        "--repeats", type=int, default=1,
        help="repeats per sampled fold (default 1); with --stop-sample, 5 or more let the stopping rule end "
        "a fold",
    )  # fmt: skip
    parser.add_argument("--trees", type=int, default=2000)
    parser.add_argument("--jobs", type=int, default=2, help="cores per forest (default 2)")
    parser.add_argument("--engines", default="sklearn,ydf")
    parser.add_argument("--skip-whole", action="store_true", help="no whole-forest (as today) measurement")
    parser.add_argument("--population", type=int, default=40, help="also extrapolate to this many drivers")
    parser.add_argument("--pilot-trees", type=int, default=0, help="pilot for the stopping rule's repeats")
    parser.add_argument("--pilot-repeats", type=int, default=8)
    parser.add_argument("--pilot-folds", type=int, default=4)
    parser.add_argument("--pilot-engine", default="sklearn")
    parser.add_argument(
        "--agreement", action="store_true", help="the exact protocol against each other engine of --engines"
    )
    parser.add_argument(
        "--stop-sample", action="store_true",
        help="the stopping rule's repeats per driver at --trees, on the sampled folds, and the whole "
        "paper_stop protocol's hours from them",
    )  # fmt: skip
    parser.add_argument("--drivers", help="comma-separated folds to sample instead of --folds evenly spaced")
    parser.add_argument(
        "--forest-seconds",
        type=float,
        help="seconds per forest for --stop-sample's hours (default: measured)",
    )
    parser.add_argument(
        "--save", type=Path, help="folder for the per-repeat results, a file per engine and fold (read back)"
    )
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(json.loads(args.child))))
        return 0
    if args.agreement:
        return agreement(args)
    return stop_sample(args) if args.stop_sample else cost(args)


if __name__ == "__main__":
    sys.exit(main())
