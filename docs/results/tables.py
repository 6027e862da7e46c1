"""Rewrite the tables of a results document from a record of ``benchmarks/identities.py --record``.

Everything from the document's "## The paper's table" heading (once every fold is grown) or "## Folds
grown so far" to its end, and the first sentence under "## How far it is", come from the record
folder's ``identities_folds_driver_median.{json,parquet}``, ``identities_repeats_driver_median.parquet``
and, once every fold is grown, ``identities_owlness.parquet``, with the figure
``owlness_increase.png`` written beside them. A record grown in two passes (``--two-pass``) keeps its
first pass in ``first-pass/``: until that pass has every fold, the folds shown are the first pass's,
and a fold's seconds are both passes'. The rest of the document is prose and is left as it is. Run
from the project root after a session's folds, then read the diff:

    python docs/results/tables.py                      # the paper-size record and its document
    python docs/results/tables.py --record docs/results/table-stop-seed1 \
        --doc docs/results/2026-12-25-table-stop-seed1.md
"""

import argparse
import json
import os
import re
import sys
import textwrap
from pathlib import Path

import pandas as pd

from gaze_pipeline import evaluation as ev
from gaze_pipeline.learning import (
    driver_means,
    fold_bounds,
    projected_repeats,
    standard_errors,
    table_precision,
)
from gaze_pipeline.learning.presets import PRESETS
from gaze_pipeline.report import owlness_figure

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "benchmarks"))
from identities import fold_table, owlness_path, paper_table  # noqa: E402  (as the run prints them)

RECORD = HERE / "paper-size"
DOC = HERE / "2026-12-21-paper-size.md"
#: The headings the generated part of the document starts at: the first one present.
GENERATED = ("## The paper's table", "## Folds grown so far")
SETS = (("head", "head"), ("head_eye", "head + eye"))


def fill(text: str) -> str:
    """Wrap prose at 100 columns as the rest of the document, never between a number and its unit."""
    bound = re.sub(r"(\d) (s|h)\b", "\\1\u00a0\\2", text)
    return textwrap.fill(bound, 100, break_on_hyphens=False).replace("\u00a0", " ")


def wrap_prose(lines: list[str]) -> str:
    """Join a section's lines: prose wrapped by :func:`fill`, table rows as they are."""
    return "\n".join(line if line.startswith("|") else fill(line) for line in lines)


def machine(driver: str, load: float, notes: dict[str, str]) -> str:
    """Whether the fold had the machine to itself: the record's ``machine`` note on the fold (for
    folds grown before the record kept the load), else from the 15-minute load when it ended."""
    if driver in notes:
        return notes[driver]
    if pd.isna(load):
        return "load not recorded"
    # 2 is both cores on the forest; more means something else ran beside the fold.
    return f"alone, load {load:.2f}" if load <= 2.1 else f"shared, load {load:.2f}"


def listed(items: list[str]) -> str:
    """a; a and b; a, b, and c."""
    if len(items) <= 2:
        return " and ".join(items)
    return ", ".join(items[:-1]) + ", and " + items[-1]


def percent(value: float) -> str:
    # Kept accuracy is undefined (NaN) where no repeat kept a decision.
    return "none kept" if pd.isna(value) else f"{100 * value:.1f}%"


def set_cells(per: pd.Series, errors: dict[str, float] | None = None) -> list[str]:
    """Per feature set, from a row of :func:`fold_table`: repeats / kept accuracy / kept share /
    every decision (/ standard error of kept accuracy, in points)."""
    cells = []
    for fs, _ in SETS:
        cell = [str(per[f"{fs} repeats"])] + [
            percent(per[f"{fs} {name}"]) for name in ("kept_accuracy", "kept_share", "every_decision")
        ]
        if errors is not None:
            cell.append(f"{100 * errors[fs]:.2f}")
        cells.append(" / ".join(cell))
    return cells


def precision_said(rows: pd.DataFrame, preset: str) -> list[str]:
    """How precise the table is: each figure's standard error from the drivers and from the forests'
    randomness (:func:`~gaze_pipeline.learning.table_precision`), in points."""
    p = table_precision(rows)
    n = rows.driver.nunique()
    lines = [
        f"How precise it is: each figure's standard error from the drivers (another {n} drivers give "
        "another table: their sd over sqrt N) and from the forests' randomness (sqrt(sum_d se_d^2) / N, "
        "se_d a driver's over its repeats; `learning.table_precision`), in points. `table_stop` grows a "
        "fold's set until its se_d is under 0.2 of the spread between drivers it sees, which keeps the "
        "ratio at about 0.2 at most (above it only where the half-point floor is over 0.2 of the "
        "spread, the 100-repeat cap stopped a set, or the spread narrowed after a fold stopped); these "
        f"folds were grown with `{preset}`:",
        "",
        "| figure | drivers | value | se, drivers | se, forests | forests / drivers |",
        "|:--|--:|--:|--:|--:|--:|",
    ]
    scores = (("kept accuracy", "accuracy"), ("kept share", "kept_share"), ("every decision", "accuracy_all"))
    figures = [(f"{what}, {name}", (fs, score)) for what, score in scores for fs, name in SETS]
    figures += [("increase, kept", ("increase", "accuracy")),
                ("increase, every decision", ("increase", "accuracy_all"))]  # fmt: skip
    for label, key in figures:
        x = p.loc[key]
        lines.append(f"| {label} | {int(x.drivers)} | {100 * x.value:.1f} | {100 * x.drivers_se:.2f} | "
                     f"{100 * x.forests_se:.2f} | {x.ratio:.2f} |")  # fmt: skip
    return lines


def paper_section(rows: pd.DataFrame, owl: pd.DataFrame, preset: str, figure: Path, doc: Path) -> str:
    """The paper's table over every fold, the owl / lizard groups, each driver's owlness and
    increase, and the figure of the two (written to ``figure``, linked from ``doc``)."""
    # The figures as the run prints them; the groups again only for what the dict leaves out (each
    # driver's row, the groups' bounds, sizes and spread, the drivers the kept r leaves out).
    f = paper_table(rows, owl)
    per_driver, summary = ev.owl_lizard_groups(owl, ev.per_driver_accuracy(rows))
    bounds = (float(per_driver.lizard_below.iloc[0]), float(per_driver.owl_above.iloc[0]))
    r = {
        c: f[f"r(owlness, increase), {label}"]
        for c, label in (("increase", "kept"), ("increase_all", "every decision"))
    }
    owlness_figure(per_driver, r, bounds, PRESETS[preset].confidence_threshold, figure)

    def row(label: str, key: str, show, paper: str = "", target: str = "") -> str:
        return (
            f"| {label} | {show(f[f'{key}, head'])} | {show(f[f'{key}, head + eye'])} | {paper} | {target} |"
        )

    def pct(v: float) -> str:
        return f"{100 * v:.1f}%"

    sd, low = "every decision per driver, {}: sd", "every decision per driver, {}: min"
    spread = {
        name: f"{100 * f[sd.format(name)]:.1f} / {100 * f[low.format(name)]:.1f} points" for _, name in SETS
    }
    repeats = {
        name: f"{f[f'repeats per fold, {name}: median']:.0f} / {f[f'repeats per fold, {name}: max']}"
        for _, name in SETS
    }
    s = summary.set_index("group")
    targets = [
        (
            f"head {pct(f['kept accuracy, head'])} on kept decisions with {pct(f['kept share, head'])} kept",
            "head >= 85% with >= 5% kept",
            f["kept accuracy, head"] >= 0.85 and f["kept share, head"] >= 0.05,
        ),
        (
            f"every decision head {pct(f['every decision, head'])}",
            "head >= 60%",
            f["every decision, head"] >= 0.6,
        ),
        (
            f"every decision head + eye {pct(f['every decision, head + eye'])}",
            "head + eye >= 72%",
            f["every decision, head + eye"] >= 0.72,
        ),
        (
            f"lizards gain {100 * f['lizard increase, every decision']:.1f} points over every decision, "
            f"owls {100 * f['owl increase, every decision']:.1f}",
            "lizards gain more than owls",
            f["lizard increase, every decision"] > f["owl increase, every decision"],
        ),
        (
            f"r(owlness, increase) over every decision {r['increase_all']:.2f}",
            "<= -0.3",
            r["increase_all"] <= -0.3,
        ),
    ]
    _, left_out = ev.owlness_increase_correlation(per_driver)
    lines = [
        "## The paper's table",
        "",
        f"Over all {rows.driver.nunique()} folds, each driver weighing the same, as the paper's table (its "
        "figures: 40 real drivers, 100 repeats each, from its text):",
        "",
        "| | head | head + eye | the paper | target |",
        "|:--|--:|--:|:--|:--|",
        row("kept accuracy", "kept accuracy", pct, "89.2% / 94.6%", "head >= 85%"),
        row("kept share", "kept share", pct, "7.1% (head + eye)", "head >= 5%"),
        row("every decision", "every decision", pct, "", "head >= 60%, head + eye >= 72%"),
        row(
            "decisions / s, frames with features", "decisions/s detected", "{:.2f}".format, "2.3 (head + eye)"
        ),
        row("decisions / s, all frames", "decisions/s all frames", "{:.2f}".format, "1.3 (head + eye)"),
        row("drivers keeping no decision", "drivers keeping no decision", str),
        f"| every decision per driver: sd / min | {spread['head']} | {spread['head + eye']} | | |",
        f"| repeats per fold: median / max | {repeats['head']} | {repeats['head + eye']} | 100 | |",
        "",
        "Targets (issue 26): "
        + "; ".join(f"{what} ({target}): {'met' if ok else 'NOT met'}" for what, target, ok in targets)
        + ".",
        "",
        *precision_said(rows, preset),
        "",
        f"r(owlness, increase) over kept decisions: {r['increase']:.2f}"
        + (f" ({listed(left_out)} left out: no kept head decision, so no increase)" if left_out else "")
        + f"; over every decision: {r['increase_all']:.2f}. Groups by owlness tercile (lizard below "
        f"{bounds[0]:.3f}, owl above {bounds[1]:.3f}); increase: head + eye minus head, in points, mean "
        "over the group's drivers:",
        "",
        "| group | drivers | owlness, mean | increase, kept: mean / sd | increase, every decision |",
        "|:--|--:|--:|--:|--:|",
    ]
    for g, x in s.iterrows():
        lines.append(
            f"| {g} | {int(x.drivers)} | {x.owlness:.3f} | {100 * x.increase:.1f} / "
            f"{100 * x.increase_std:.1f} | {100 * x.increase_all:.1f} |"
        )
    lines += [
        "",
        f"![owlness against the accuracy increase from eye pose]({os.path.relpath(figure, doc.parent)})",
        "",
        "Each driver, by owlness (owlness: the paper's M over the driver's usable frames; accuracy: the "
        "mean over repeats):",
        "",
        "| driver | owlness | group | every decision: head / head + eye / increase | kept: head / head + eye "
        "/ increase |",
        "|:--|--:|:--|:--|:--|",
    ]
    for _, d in per_driver.sort_values("owlness").iterrows():
        every = f"{pct(d.accuracy_all_head)} / {pct(d.accuracy_all_head_eye)} / {100 * d.increase_all:.1f}"
        increase = "none kept" if pd.isna(d.increase) else f"{100 * d.increase:.1f}"
        kept = f"{percent(d.accuracy_head)} / {percent(d.accuracy_head_eye)} / {increase}"
        lines.append(f"| {d.driver} | {d.owlness:.3f} | {d.group} | {every} | {kept} |")
    return wrap_prose(lines) + "\n\n"


def repeats_said(per_set: pd.DataFrame, cap: int, preset) -> tuple[str, list[tuple[str, str, int]]]:
    """The sentence on where the folds' feature sets stopped (``per_set``: repeats and kept
    decisions per driver and set; ``cap``: the pass's limit), and the sets that went past the
    minimum (driver, set, repeats)."""
    minimum = int(per_set.repeats.min())
    longer = [(d, fs, int(n)) for (d, fs), n in per_set.repeats.items() if n > minimum]
    if minimum == cap:
        return f"Every fold ran this pass's {cap} repeats per feature set.", longer
    below = "far under 0.5 points" if preset.stop_spread is None else "under the rule's bound"
    stopped = f"stopped at the stopping rule's minimum of {minimum} repeats per feature set "
    stopped += f"(standard errors {below})"
    if not longer:
        return f"Every fold {stopped}.", longer
    # With no kept decision in any repeat, kept accuracy has no standard error: only the cap stops.
    none_kept = set(per_set.index[per_set.kept == 0])
    capped = {(d, fs) for d, fs, n in longer if n >= cap and (d, fs) not in none_kept}
    said = [
        f"{d}'s {dict(SETS)[fs]} set took {n}" for d, fs, n in longer if (d, fs) not in none_kept | capped
    ]
    if capped:
        groups = []
        for fs, name in SETS:
            drivers = sorted(d for d, f in capped if f == fs)
            if drivers:
                owners = listed([f"{d}'s" for d in drivers])
                groups.append(f"{owners} {name} {'sets' if len(drivers) > 1 else 'set'}")
        said.append(f"{' and '.join(groups)} ran to the {cap}-repeat cap")
    said += [
        f"{d}'s {dict(SETS)[fs]} set kept no decision in any of its {n} repeats (so its kept accuracy "
        "has no standard error, and only the cap stops it)"
        for d, fs, n in longer
        if (d, fs) in none_kept
    ]
    return f"Every fold but {len({d for d, _, _ in longer})} {stopped}; {listed(said)}.", longer


def pace_said(seconds: dict, basis: list[str], where: str, longer: list, cap: int, left: int) -> str:
    """What a fold takes: the mean seconds of the ``basis`` folds whose sets stop within a few dozen
    repeats, and each fold with a set that ran to half the cap or more; with ``left`` folds to grow,
    as an estimate."""
    # Folds whose head set ran to or near the cap (lizards, or drivers with few
    # kept head decisions) take hours; the estimate for the others leaves them out.
    long = sorted({d for d, fs, n in longer if n >= cap // 2})
    quick = [d for d in basis if d not in long]
    if not quick:
        return ""
    mean_quick = sum(seconds[d] for d in quick) / len(quick)
    took = ", ".join(f"{seconds[d] / 3600:.1f} h ({d})" for d in long)
    left_out = f", {listed(long)} left out" if long else ""
    if left:
        return (
            f" {left} {'fold is' if left == 1 else 'folds are'} left: one whose sets stop within a few "
            f"dozen repeats takes about {mean_quick:.0f} s (the mean of {where}{left_out})"
            + (f"; one with a set that runs to {cap // 2} repeats or more took {took}." if long else ".")
        )
    return f" A fold whose sets stop within a few dozen repeats took {mean_quick:.0f} s on average " + (
        f"({where}{left_out}); one with a set that ran to {cap // 2} repeats or more took {took}."
        if long
        else f"({where})."
    )


def grown_section(
    meta: dict,
    rows: pd.DataFrame,
    repeats: pd.DataFrame,
    partway: list[str],
    passes: str,
    command: str,
    both: bool = False,
) -> str:
    """The folds grown so far (``meta["seconds"]``, ``rows``) and their figures, the folds part-way
    (``repeats``, their drivers ``partway``); ``passes``: a paragraph on a two-pass record's passes;
    ``both``: the folds are a second pass's, their seconds over both passes."""
    if rows.empty:
        lines = ["## Folds grown so far", "", "No fold is grown yet.", *(["", passes] if passes else [])]
        return wrap_prose(lines) + "\n"
    settings = meta["settings"]
    preset = PRESETS[settings["preset"]]
    cap = settings.get("repeats", preset.repeats)  # a first pass's limit is its own
    table = fold_table(rows, meta)
    folds = list(table.index)
    per_set = rows.groupby(["driver", "features"]).agg(
        repeats=("repeat", "nunique"), kept=("accuracy", "count")
    )
    opening, longer = repeats_said(per_set, cap, preset)
    none_kept = set(per_set.index[per_set.kept == 0])
    lines = [
        "## Folds grown so far",
        "",
        opening
        + (f" {listed(partway)} {'is' if len(partway) == 1 else 'are'} part-way (below)." if partway else ""),
        "",
        *([passes, ""] if passes else []),
        "| fold | head: repeats / kept accuracy / kept share / every decision | head + eye | seconds "
        "| s per forest | machine |",
        "|:--|:--|:--|--:|--:|:--|",
    ]
    alone = []
    for d, per in table.iterrows():
        where = machine(d, per["load, 15 min"], meta.get("machine", {}))
        if where.startswith("alone"):
            alone.append(d)
        cells = set_cells(per)
        lines.append(
            f"| {d} | {cells[0]} | {cells[1]} | {per.seconds:.0f} | {per['s per forest']:.0f} | {where} |"
        )

    t = ev.overall(rows).set_index("features")
    per = ev.per_driver_accuracy(rows).set_index("driver")
    every = {fs: 100 * per[f"accuracy_all_{fs}"] for fs, _ in SETS}

    def row(label: str, cell, target: str = "") -> str:
        return f"| {label} | {cell('head')} | {cell('head_eye')} |" + (f" {target} |" if target else " |")

    hours = sum(meta["seconds"].values()) / 3600
    left = len(meta["population"]) - len(folds)
    unkept = ""  # the mean of kept accuracy skips drivers that keep none
    for fs, name in SETS:
        drivers = sorted(d for d, f in none_kept if f == fs)
        if drivers:
            verb = "keep" if len(drivers) > 1 else "keeps"
            unkept += (
                f" {name.capitalize()} kept accuracy is over the drivers that keep a decision: "
                f"{listed(drivers)} {verb} none."
            )
    lines += [
        "",
        f"Over these {len(folds)} folds (each driver weighing the same, as the paper's table):",
        "",
        "| | head | head + eye | target |",
        "|:--|--:|--:|:--|",
        row("kept accuracy", lambda fs: f"{100 * t.accuracy[fs]:.1f}%", "head >= 85%"),
        row("kept share", lambda fs: f"{100 * t.kept_share[fs]:.1f}%", "head >= 5%"),
        row(
            "every decision", lambda fs: f"{100 * t.accuracy_all[fs]:.1f}%", "head >= 60%, head + eye >= 72%"
        ),
        row("decisions / s, frames with features", lambda fs: f"{t.decision_rate_detected_hz[fs]:.2f}"),
        row("decisions / s, all frames", lambda fs: f"{t.decision_rate_all_hz[fs]:.2f}"),
        row(
            "every decision per driver: sd / min",
            lambda fs: f"{every[fs].std(ddof=1):.1f} / {every[fs].min():.1f} points",
        ),
        "",
        f"{len(rows)} forests, {hours:.2f} h of folds.{unkept}"
        + (
            " r(owlness, increase) and the groups need every fold (the groups' bounds are quantiles over "
            "all drivers), so they wait for the table."
            if left
            else ""
        ),
        "",
    ]
    cpu = sorted(set(meta.get("cpu", {}).values())) or ["unknown"]
    basis, where = (alone, "the folds grown alone") if alone else (folds, "every fold, the machine shared")
    fastest, slowest = table["s per forest"][basis].min(), table["s per forest"][basis].max()
    lines += [
        f"This CPU ({', '.join(cpu)}, 2 cores) grows a {preset.n_estimators}-tree forest in {fastest:.0f}-"
        f"{slowest:.0f} s with both cores ({where})."
        + pace_said(meta["seconds"], basis, where + (", over both passes" if both else ""), longer, cap, left)
        + f" Written from the record by `{command}`; the run above prints the per-fold table too "
        "(`fold_table` in `benchmarks/identities.py`).",
    ]
    if partway:
        lines += [
            "",
            "### Folds part-way",
            "",
            "Means over the repeats so far; SE: standard error of kept accuracy, in points.",
            "",
            "| fold | head: repeats / kept accuracy / kept share / every decision / SE | head + eye "
            "| forests | seconds |",
            "|:--|:--|:--|--:|--:|",
        ]
        for d, per in fold_table(repeats, meta).iterrows():
            part = repeats[repeats.driver.astype(str) == d]
            cells = set_cells(per, standard_errors(part[["features", "accuracy"]].to_dict("records")))
            lines.append(f"| {d} | {cells[0]} | {cells[1]} | {len(part)} | {meta['repeat_seconds'][d]:.0f} |")
    return wrap_prose(lines) + "\n"


def read_record(folder: Path) -> tuple[dict, pd.DataFrame, pd.DataFrame] | None:
    """A record's json, its folds' rows and the repeats of folds part-way, kept as
    ``identities.load_record`` keeps them (a run writes the rows before the json, so rows of a fold
    the json does not list yet are left out); None without a json."""
    meta_path = folder / "identities_folds_driver_median.json"
    if not meta_path.is_file():
        return None
    meta = json.loads(meta_path.read_text())
    meta.setdefault("repeat_seconds", {})
    none = pd.DataFrame(columns=["driver", "repeat", "features"])
    rows_path, repeats_path = (folder / f"identities_{k}_driver_median.parquet" for k in ("folds", "repeats"))
    rows = pd.read_parquet(rows_path) if rows_path.is_file() else none
    repeats = pd.read_parquet(repeats_path) if repeats_path.is_file() else none
    grown = rows.driver.astype(str).isin(meta["seconds"])
    ended = repeats.driver.astype(str).isin(meta["seconds"])
    return meta, rows[grown].reset_index(drop=True), repeats[~ended].reset_index(drop=True)


def hours(meta: dict) -> float:
    """Hours of forests in a record: its folds grown and its folds part-way."""
    return (sum(meta["seconds"].values()) + sum(meta.get("repeat_seconds", {}).values())) / 3600


def part_way(repeats: pd.DataFrame) -> list[str]:
    return sorted(repeats.driver.astype(str).unique())


def two_passes(first: tuple, second: tuple, total: int) -> tuple[str | None, str, tuple, bool]:
    """A record grown in two passes (``first``, ``second``: each pass's :func:`read_record`): the
    status while a pass is going (None once both are done), the paragraph on the passes, the record
    to show (the first pass's until it has every fold and the second has ended one, then the
    second's, each fold's seconds over both passes: a second pass's fold goes on from its first),
    and whether that is the second."""
    (meta, rows, repeats), (first_meta, first_rows, first_repeats) = second, first
    first_grown, grown = len(first_meta["seconds"]), len(meta["seconds"])

    def pass_(name: str, m: dict, n: int, ahead: list[str]) -> str:
        part = f", {listed(ahead)} part-way" if ahead else ""
        return f"the {name} has {n} of {total} folds{part} ({hours(m):.2f} h)"

    passes = (
        f"Two passes: {pass_('first', first_meta, first_grown, part_way(first_repeats))}; "
        f"{pass_('second', meta, grown, part_way(repeats))}; "
        f"{hours(first_meta) + hours(meta):.2f} h of forests in all"
        + (" so far." if min(first_grown, grown) < total else ".")
        + (
            projected_said(first_meta, first_rows, rows, repeats, total, meta["settings"])
            if grown < total
            else ""
        )
    )
    # A fold's machine is the one of the pass that took it longer: a pass that grows no forest for
    # it ends in a second, at whatever load the fold before it left.
    longer = {
        d: first_meta if first_meta["seconds"].get(d, 0.0) > t else meta for d, t in meta["seconds"].items()
    }
    meta["load_15min"] = {d: m.get("load_15min", {}).get(d, float("nan")) for d, m in longer.items()}
    meta["machine"] = {d: m["machine"][d] for d, m in longer.items() if d in m.get("machine", {})}
    meta["seconds"] = {d: t + first_meta["seconds"].get(d, 0.0) for d, t in meta["seconds"].items()}
    if first_grown < total:
        return f"Not finished: the first pass has {first_grown} of {total} folds.", passes, first, False
    if grown == 0:
        return f"Not finished: the second pass has 0 of {total} folds.", passes, first, False
    if grown < total:
        return f"Not finished: the second pass has {grown} of {total} folds.", passes, second, True
    return None, passes, second, True


def projected_said(
    first_meta: dict,
    first_rows: pd.DataFrame,
    rows: pd.DataFrame,
    repeats: pd.DataFrame,
    total: int,
    settings: dict,
) -> str:
    """The second pass's forests projected from the first pass: each fold the second pass has not
    ended from its repeats so far (``repeats``, else its first pass's), its sets' standard errors
    falling as 1 / sqrt n to the rule's bounds from the first pass's spread; the folds it ended
    (``rows``) as grown; the folds not yet in the first pass at the mean of those in it. Hours at
    the median seconds per forest of the first pass's folds grown alone (else of all of them)."""
    preset = PRESETS[settings["preset"]]
    folds = sorted(first_rows.driver.astype(str).unique())
    if preset.stop_spread is None or len(folds) < preset.min_folds:
        return ""
    per = pd.Series(first_meta["seconds"]) / first_rows.groupby("driver").size()
    loads, notes = first_meta.get("load_15min", {}), first_meta.get("machine", {})
    alone = [d for d in per.index if machine(d, loads.get(d, float("nan")), notes).startswith("alone")]
    per_forest = float(per[alone or list(per.index)].median())
    which = "the median of the first pass's folds grown alone" if alone else "the first pass's median"
    means = driver_means(first_rows)
    ended = rows.driver.astype(str).value_counts()
    forests, long = 0, []
    for d in folds:
        if d in ended:
            forests += int(ended[d])
            continue
        mine = repeats[repeats.driver.astype(str) == d]
        if mine.empty:
            mine = first_rows[first_rows.driver.astype(str) == d]
        fold = mine.to_dict("records")
        bounds = fold_bounds(fold, means.drop(index=d), preset.stop_spread, preset.min_folds, preset.stop_se)
        for fs, name in SETS:
            n = projected_repeats(fold, fs, bounds, preset.repeats)
            forests += n
            if n >= 4 * preset.min_repeats:
                long.append(f"{d}'s {name} set {n}")
    every = forests * total / len(folds)
    return (
        f" Projected from the first pass (each set's standard errors falling as 1 / sqrt n to the rule's "
        f"bound from the spread of the first pass's folds, `learning.projected_repeats`), these "
        f"{len(folds)} folds end at about {forests} forests"
        + (f" ({listed(long)})" if long else "")
        + f"; at that rate all {total} at about {every:.0f}, {every * per_forest / 3600:.1f} h at "
        f"{per_forest:.0f} s a forest ({which})."
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Rewrite a results document's generated tables from a record of "
        "benchmarks/identities.py --record (run from the project root; then read the diff)."
    )
    parser.add_argument("--record", type=Path, default=RECORD, help="record folder (default: paper-size)")
    parser.add_argument("--doc", type=Path, default=DOC, help="the document (default: the paper-size one)")
    args = parser.parse_args(argv)
    record, doc_path = args.record.resolve(), args.doc.resolve()
    command = "python docs/results/tables.py" + (
        "" if (record, doc_path) == (RECORD, DOC) else f" --record {args.record} --doc {args.doc}"
    )
    second, first = read_record(record), read_record(record / "first-pass")
    if second is None and first is None:
        sys.exit(
            f"{record}: no identities_folds_driver_median.json; benchmarks/identities.py --record writes it"
        )
    if first is not None and second is None:  # the second pass has saved nothing yet
        m, none = first[0], first[1].iloc[:0]
        settings = {k: v for k, v in m["settings"].items() if k != "repeats"}
        second = ({"settings": settings, "population": m["population"], "seconds": {}, "repeat_seconds": {}},
                  none, none)  # fmt: skip
    meta, rows, repeats = second
    total = len(meta["population"])  # the population: eligible drivers
    status, passes, both = None, "", False
    if first is not None:
        status, passes, (meta, rows, repeats), both = two_passes(first, second, total)
    grown, partway = len(meta["seconds"]), part_way(repeats)
    if status is None and grown < total:
        verb = "is" if len(partway) == 1 else "are"
        status = f"Not finished: {grown} of {total} folds are grown" + (
            f", and {listed(partway)} {verb} part-way." if partway else "."
        )
    elif status is None:
        status = f"Finished: all {total} folds are grown."
    doc = doc_path.read_text()
    head = doc[: min(doc.index(h) for h in GENERATED if h in doc)]
    # The run records the population's owlness once every fold is grown (then the table, too).
    owl = owlness_path(record)
    paper = (
        paper_section(
            rows, pd.read_parquet(owl), meta["settings"]["preset"], record / "owlness_increase.png", doc_path
        )
        if grown == total and owl.is_file()
        else ""
    )
    # The first sentence under the heading ("Not finished: ..." or "Finished: ...") is the status,
    # and the paragraph is wrapped again, as the status's length changes.
    head = re.sub(
        r"(## How far it is\n\n)[^.]*\.(.*?)\n\n",
        lambda m: m.group(1) + fill(" ".join((status + m.group(2)).split())) + "\n\n",
        head,
        count=1,
        flags=re.S,
    )
    doc_path.write_text(head + paper + grown_section(meta, rows, repeats, partway, passes, command, both))


if __name__ == "__main__":
    main()
