"""``table_stop``: repeats stop when the paper's table is precise enough (issue 48). The rule's
arithmetic, its limits refused when the config is read, a fold that reads the folds grown before
it, and the replay of the paper-size record on a slice of it."""

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pydantic
import pytest

from assets.evaluation import EvaluationSettings
from gaze_pipeline.learning import (
    PRESETS,
    Preset,
    between_driver_spread,
    driver_means,
    fold_bounds,
    fold_standard_errors,
    loso_fold,
    projected_repeats,
    settled,
    table_bounds,
    table_precision,
    table_settled,
)

from .test_learning import _population

RECORD = Path(__file__).resolve().parents[1] / "docs" / "results" / "paper-size"


def _rows(driver, head, head_eye=None, share=0.2, every=0.7):
    """One fold's rows: per repeat a head accuracy (and a head + eye one)."""
    rows = [{"driver": driver, "features": "head", "accuracy": a, "kept_share": share, "accuracy_all": every}
            for a in head]  # fmt: skip
    for a in head_eye if head_eye is not None else [0.99] * len(head):
        rows.append({"driver": driver, "features": "head_eye", "accuracy": a, "kept_share": share,
                     "accuracy_all": every + 0.1})  # fmt: skip
    return rows


def _others(accuracies):
    """Folds already grown: one driver per head accuracy, spread between them as given."""
    rows = []
    for k, a in enumerate(accuracies):
        rows += _rows(f"o{k}", [a] * 5, share=0.1 + 0.05 * k, every=0.5 + 0.05 * k)
    return driver_means(rows)


def test_the_spread_between_drivers_and_a_folds_standard_errors():
    means = driver_means(_rows("a", [0.5, 0.7]) + _rows("b", [0.9, 0.9], head_eye=[1.0, 1.0]))
    assert means.loc["a", ("head", "accuracy")] == pytest.approx(0.6)
    spread = between_driver_spread(means)
    assert spread[("head", "accuracy")] == pytest.approx(np.std([0.6, 0.9], ddof=1))
    # The increase: head + eye minus head, per driver (0.39 and 0.1).
    assert spread[("increase", "accuracy")] == pytest.approx(np.std([0.39, 0.1], ddof=1))
    errors = fold_standard_errors(_rows("a", [0.5, 0.7, np.nan]))
    assert errors[("head", "accuracy")] == pytest.approx(
        np.std([0.5, 0.7], ddof=1) / np.sqrt(2)
    )  # defined ones
    assert errors[("head", "kept_share")] == pytest.approx(0.0, abs=1e-12)
    # No repeat kept a decision: no kept accuracy, nothing to wait for; one: not known yet.
    assert fold_standard_errors(_rows("a", [np.nan] * 3))[("head", "accuracy")] == 0.0
    assert fold_standard_errors(_rows("a", [np.nan, np.nan, 0.5]))[("head", "accuracy")] == np.inf
    bounds = table_bounds(spread, 0.2, 0.005)
    assert bounds[("head", "accuracy")] == pytest.approx(
        0.2 * min(spread[("head", "accuracy")], spread[("increase", "accuracy")] / np.sqrt(2))
    )
    assert table_bounds(dict.fromkeys(spread, 0.0), 0.2, 0.005)[("head", "accuracy")] == 0.005  # the floor


def test_a_set_repeats_while_its_randomness_is_large_against_the_spread():
    noisy = [0.65, 0.75, 0.68, 0.72, 0.7]  # a standard error of 1.7 points
    wide, narrow = _others([0.3, 0.5, 0.7, 0.9, 0.99]), _others([0.69, 0.7, 0.71, 0.7, 0.71])
    args = dict(stop_spread=0.2, min_repeats=5, min_folds=5, stop_se=0.005)
    # Among drivers 25 points apart the fold's 1.7 points are small; among drivers 1 point apart, not.
    assert table_settled(_rows("a", noisy), wide, **args) == {"head", "head_eye"}
    assert table_settled(_rows("a", noisy), narrow, **args) == {"head_eye"}
    assert table_settled(_rows("a", noisy[:4]), wide, **args) == set()  # fewer than min_repeats
    # Until min_folds drivers define the spread, the floor alone: paper_stop's half a point.
    assert table_settled(_rows("a", noisy), wide.iloc[:3], **args) == {"head_eye"}
    steady = _rows("a", [0.9, 0.9, 0.9, 0.9, 0.902])
    assert table_settled(steady, None, **args) == settled(steady, 0.005, 5) == {"head", "head_eye"}
    # A driver that keeps no head decision in any repeat does not hold its head set back.
    assert "head" in table_settled(_rows("a", [np.nan] * 5), wide, **args)


def test_a_sets_repeats_are_projected_from_its_standard_errors():
    noisy = [0.65, 0.75, 0.68, 0.72, 0.7]
    rows = _rows("a", noisy)
    wide = _others([0.3, 0.5, 0.7, 0.9, 0.99])
    bounds = fold_bounds(rows, wide, stop_spread=0.2, min_folds=5, stop_se=0.005)
    se = fold_standard_errors(rows)[("head", "accuracy")]
    narrow = {**bounds, ("head", "accuracy"): se / 2.9}  # 2.9^2 = 8.41 times the repeats
    assert projected_repeats(rows, "head", narrow, 100) == 43  # ceil(5 x 8.41)
    assert projected_repeats(rows, "head", narrow, 30) == 30  # at most the cap
    assert projected_repeats(rows, "head", bounds, 100) == 5  # settled already: never below n
    # A kept accuracy that one repeat defines has no standard error: the cap, or what the caller says.
    once = _rows("a", [np.nan] * 4 + [0.5])
    assert projected_repeats(once, "head", bounds, 100) == 100
    assert projected_repeats(once, "head", bounds, 100, unknown=6) == 6


def test_the_tables_precision_sets_the_forests_against_the_drivers():
    a = _rows("a", [0.6, 0.8], head_eye=[0.9, 0.9])
    b = _rows("b", [0.9, 0.9], head_eye=[0.95, 1.0])
    c = _rows("c", [np.nan, np.nan], head_eye=[1.0, 1.0])  # kept no head decision
    d = _rows("d", [0.7, 0.9], head_eye=[0.9, 1.0])  # both sets vary
    rows = pd.DataFrame(d + c + a + b).sample(frac=1, random_state=0)  # in no order
    p = table_precision(rows)
    se = {"a": 0.1, "b": 0.0, "d": 0.1}  # head: sd over sqrt 2 of each driver's two repeats
    head = p.loc[("head", "accuracy")]
    assert head.drivers == 3 and head.value == pytest.approx(0.8)  # c is in no kept head figure
    assert head.drivers_se == pytest.approx(np.std([0.7, 0.9, 0.8], ddof=1) / np.sqrt(3))
    assert head.forests_se == pytest.approx(np.sqrt(sum(v**2 for v in se.values())) / 3)
    assert head.ratio == pytest.approx(head.forests_se / head.drivers_se)
    assert p.loc[("head_eye", "accuracy")].drivers == 4
    # The increase per driver (a 0.2, b 0.075, d 0.15), its spread paired over the same drivers; a
    # driver's forests add both sets' errors in quadrature (d: 0.1 and 0.05).
    inc = p.loc[("increase", "accuracy")]
    assert inc.drivers == 3 and inc.value == pytest.approx(np.mean([0.2, 0.075, 0.15]))
    assert inc.drivers_se == pytest.approx(np.std([0.2, 0.075, 0.15], ddof=1) / np.sqrt(3))
    assert inc.forests_se == pytest.approx(np.sqrt(0.1**2 + 0.025**2 + 0.1**2 + 0.05**2) / 3)
    # A driver with one defined repeat has no standard error yet: nor has the figure.
    once = pd.DataFrame(a + b + _rows("e", [np.nan, 0.5]))
    assert table_precision(once).loc[("head", "accuracy"), "forests_se"] == np.inf


@pytest.mark.parametrize(
    ("fields", "named"),
    [
        ({"repeats": 3}, "min_repeats \\(5\\) is above repeats \\(3\\)"),
        ({"min_repeats": 1}, "min_repeats"),
        ({"stop_spread": 0.0}, "stop_spread"),
        ({"stop_spread": -0.2}, "stop_spread"),
        ({"stop_se": 0.0}, "stop_se"),
        ({"min_folds": 1}, "min_folds"),
        ({"repeats": 0}, "repeats"),
        ({"n_estimators": 0}, "n_estimators"),
    ],
)
def test_inconsistent_limits_are_refused_when_the_config_is_read(fields, named):
    with pytest.raises(pydantic.ValidationError, match=named):
        EvaluationSettings(preset="table_stop", **fields)
    with pytest.raises(ValueError, match=named):
        Preset(**(PRESETS["table_stop"].as_dict() | fields))


def test_table_stop_is_the_papers_forests_with_the_rule():
    p = EvaluationSettings(preset="table_stop").resolve()
    assert (p.n_estimators, p.max_depth, p.repeats, p.confidence_threshold) == (2000, 25, 100, 10.0)
    assert (p.stop_spread, p.min_repeats, p.min_folds, p.stop_se) == (0.2, 5, 5, 0.005)
    assert EvaluationSettings(preset="paper_stop", stop_spread=0.3).resolve().stop_spread == 0.3
    with pytest.raises(ValueError, match="stop_spread needs stop_se"):
        Preset(10, stop_spread=0.2)


def test_a_fold_reads_the_folds_grown_before_it():
    features = _population(n_drivers=4, per_region=20)
    eligible = sorted(features.driver.unique())
    base = dict(n_estimators=10, max_depth=8, repeats=12, confidence_threshold=1.5, stop_se=0.005)
    rule = Preset(**base, min_repeats=3, stop_spread=0.2, min_folds=2)
    full = loso_fold(features, "d0", eligible, Preset(**(base | {"stop_se": None})), 1000)
    alone = loso_fold(features, "d0", eligible, rule, 1000)
    # Folds already grown that differ wildly: the spread is wide, so the rule stops sooner.
    others = pd.DataFrame(_rows("o1", [0.1] * 3, share=0.01, every=0.2) + _rows("o2", [1.0] * 3, share=0.9))
    seen = loso_fold(features, "d0", eligible, rule, 1000, others=others)
    n_alone, n_seen = (r.groupby("features").repeat.nunique() for r in (alone, seen))
    assert (n_seen <= n_alone).all() and n_seen.sum() < n_alone.sum()
    for rows in (alone, seen):  # each set's first repeats of the full protocol, draw for draw
        for fs, g in rows.groupby("features"):
            part = full[(full.features == fs) & (full.repeat < len(g))]
            np.testing.assert_array_equal(g.accuracy_all.to_numpy(), part.accuracy_all.to_numpy())
    # The held-out driver's own rows among the others are not counted twice.
    pd.testing.assert_frame_equal(
        loso_fold(features, "d0", eligible, rule, 1000, others=pd.concat([others, alone])), seen
    )


@pytest.fixture
def replay_module(bench):
    return bench("stopping_replay")


def test_the_replay_of_a_slice_of_the_record(replay_module, tmp_path):
    sr = replay_module
    if not (RECORD / "identities_folds_driver_median.json").is_file():
        pytest.skip(f"{RECORD}: the paper-size record is absent")
    record = sr.Record.read(RECORD)
    drivers = ["d002", "d003", "d004", "d005", "d006", "d013", "d019", "d029"]
    part = record.subset(drivers)
    # paper_stop grew the record: replayed, it grows the same rows.
    rows, hours, ran_out = sr.replay(part, PRESETS["paper_stop"], drivers)
    assert len(rows) == len(part.rows) and not ran_out
    assert hours == pytest.approx((part.rows.groupby("driver").size() * part.forest_seconds).sum() / 3600)
    table, about = sr.replay_table(part, {r: PRESETS[r] for r in sr.RULES})
    assert list(table.columns) == ["figure", "rule", "value", "full_record", "difference", "hours"]
    assert len(table) == 2 * len(sr.FIGURES) and set(table.rule) == set(sr.RULES)
    paper = table[table.rule == "paper_stop"]
    assert (paper.difference == 0).all()
    mine = table[table.rule == "table_stop"]
    assert about["table_stop"]["forests"] <= about["paper_stop"]["forests"]
    assert np.isfinite(mine.value).all() and (mine.hours <= paper.hours.iloc[0]).all()
    runs = sr.random_orders(part, {"table_stop": PRESETS["table_stop"]}, 2, 0)
    assert len(runs) == 2 and set(sr.spread_table(runs).figure) >= {f for f, _, _ in sr.FIGURES}


def test_the_replay_script_writes_its_csv(replay_module, tmp_path, monkeypatch):
    if not (RECORD / "identities_folds_driver_median.json").is_file():
        pytest.skip(f"{RECORD}: the paper-size record is absent")
    small = tmp_path / "record"
    small.mkdir()
    sr = replay_module
    record = sr.Record.read(RECORD)
    drivers = ["d002", "d003", "d004", "d005", "d006", "d008"]
    meta = json.loads((RECORD / "identities_folds_driver_median.json").read_text())
    meta["seconds"] = {d: meta["seconds"][d] for d in drivers}
    (small / "identities_folds_driver_median.json").write_text(json.dumps(meta))
    record.subset(drivers).rows.to_parquet(small / "identities_folds_driver_median.parquet")
    record.owl.to_parquet(small / "identities_owlness.parquet")
    out = tmp_path / "replay.csv"
    monkeypatch.setattr(sys, "argv", ["stopping_replay.py", "--record", str(small), "--csv", str(out),
                                      "--orders", "2"])  # fmt: skip
    assert sr.main() == 0
    csv = pd.read_csv(out)
    assert set(csv.figure) == {f for f, _, _ in sr.FIGURES} and set(csv.rule) == set(sr.RULES)


def test_the_makespan_of_a_slice_of_the_record(bench):
    so = bench("scale_out")
    if not (RECORD / "identities_folds_driver_median.json").is_file():
        pytest.skip(f"{RECORD}: the paper-size record is absent")
    drivers = ["d002", "d003", "d004", "d005", "d006", "d008"]
    part = so.Record.read(RECORD).subset(drivers)
    seconds = part.forest_seconds[drivers]
    preset = PRESETS["table_stop"]
    # One worker, a fold a task: the folds one after another, as replayed, plus the overhead once each.
    span, rows, worker_s = so.schedule(part, preset, 1, 2.0, "fold")
    replayed, hours, _ = so.replay(part, preset, drivers)
    assert len(rows) == len(replayed) and span == pytest.approx(hours * 3600 + 2.0 * len(drivers))
    assert worker_s == pytest.approx(span)
    # A forest a task on as many workers as a fold's first repeats: one forest's time per round.
    span, rows, _ = so.schedule(part, preset, 10 * len(drivers), 0.0, "repeat")
    assert len(rows) == 10 * len(drivers) and span == pytest.approx(seconds.max())
    runs = pd.DataFrame({"steps": [2, 8, 24], "seconds": [3.0, 6.0, 14.0]})
    slope, _ = np.polyfit([2, 8, 24], [3.0, 6.0, 14.0], 1)
    assert so.overhead_per_task(runs)[0] == pytest.approx(2 * slope)


def test_a_fold_grown_with_fewer_repeats_grows_into_one_with_more():
    from gaze_pipeline.learning import first_repeats, grows_into

    key = {"preset": {"repeats": 100, "min_repeats": 5, "seed": 0}, "features": "ab", "code_version": "3"}
    first_pass = {**key, "preset": {**key["preset"], "repeats": 5}}
    assert grows_into(first_pass, key) and grows_into(key, first_pass) and grows_into(key, key)
    for other in (
        {**key, "preset": {**key["preset"], "seed": 1}},  # other draws
        {**key, "preset": {**key["preset"], "min_repeats": 2}},  # another rule
        {**key, "features": "ac"},
        {**key, "code_version": "4"},
        None,
    ):
        assert not grows_into(other, key), other
    rows = pd.DataFrame({"repeat": [0, 0, 1, 1, 2], "features": ["head", "head_eye"] * 2 + ["head"]})
    assert first_repeats(rows, 2).repeat.tolist() == [0, 0, 1, 1]
