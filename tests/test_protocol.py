"""The faster paths to the paper's protocol: chunked forests, the ydf and oneDAL engines, the stopping
rule."""

import json

import numpy as np
import pandas as pd
import pytest
from sklearn.ensemble import RandomForestClassifier

from gaze_pipeline.learning import (
    FEATURE_SETS,
    Preset,
    YdfForest,
    fold_key,
    forest_votes,
    frame_rate,
    loso_fold,
    onedal_forest,
    settled,
    standard_errors,
    train_forest,
    train_on_drivers,
    votes_on_drivers,
)

from .test_learning import _population


def _data(n=300, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 6))
    y = np.array(["a", "b", "c"])[(X[:, 0] + 0.5 * rng.normal(size=n) > 0).astype(int) + (X[:, 1] > 1)]
    return X, y, rng.normal(size=(80, 6))


def test_chunked_forest_votes_equal_one_forest_bit_for_bit():
    X, y, X_test = _data()
    preset = Preset(n_estimators=23, max_depth=25)
    whole = RandomForestClassifier(n_estimators=23, max_depth=25, random_state=7, n_jobs=1).fit(X, y)
    for chunk in (5, 23, 100):
        classes, proba = forest_votes(X, y, X_test, preset, 7, chunk=chunk)
        assert list(classes) == list(whole.classes_)
        assert np.array_equal(proba, whole.predict_proba(X_test)), chunk
    # A different seed is a different forest.
    assert not np.array_equal(forest_votes(X, y, X_test, preset, 8)[1], whole.predict_proba(X_test))


def test_ydf_forest_averages_probabilities_over_its_trees():
    X, y, X_test = _data()
    forest = YdfForest.fit(X, y, n_estimators=30, max_depth=25, random_state=1)
    proba = forest.predict_proba(X_test)
    assert list(forest.classes_) == ["a", "b", "c"]
    assert proba.shape == (80, 3) and np.allclose(proba.sum(axis=1), 1)
    train_pred = forest.classes_[forest.predict_proba(X).argmax(axis=1)]
    assert (train_pred == y).mean() > 0.95
    classes, chunked = forest_votes(X, y, X_test, Preset(30, engine="ydf"), 1, chunk=10)
    assert list(classes) == ["a", "b", "c"] and np.allclose(chunked.sum(axis=1), 1)
    agree = (classes[chunked.argmax(axis=1)] == forest.classes_[proba.argmax(axis=1)]).mean()
    assert agree > 0.8


def test_onedal_splits_on_every_distinct_value_and_onedal_hist_on_bins():
    # A class boundary between two neighbouring values of 5000: oneDAL's default 256 bins
    # (onedal_hist) cannot split there, one bin per value (onedal) can, as scikit-learn's exact
    # search does.
    rng = np.random.default_rng(0)
    X = rng.uniform(size=(5000, 1))
    y = np.where(X[:, 0] > 0.5003, "b", "a")

    def stumps(engine):
        return train_forest(X, y, Preset(5, max_depth=1, engine=engine), random_state=0)

    assert (stumps("onedal_hist").predict(X) == y).mean() < 1
    assert (stumps("onedal").predict(X) == y).all()
    assert (stumps("sklearn").predict(X) == y).all()


def test_onedal_forest_votes_are_averaged_and_reproducible():
    X, y, X_test = _data()
    preset = Preset(30, engine="onedal")
    classes, proba = forest_votes(X, y, X_test, preset, 1, chunk=10)
    assert list(classes) == ["a", "b", "c"] and np.allclose(proba.sum(axis=1), 1)
    assert np.array_equal(forest_votes(X, y, X_test, preset, 1, n_jobs=2, chunk=10)[1], proba)
    assert not np.array_equal(forest_votes(X, y, X_test, preset, 2, chunk=10)[1], proba)
    whole = onedal_forest(30, 25, 1, n_samples=len(X)).fit(X, y)
    assert (whole.predict(X) == y).mean() > 0.95
    assert (classes[proba.argmax(axis=1)] == whole.predict(X_test)).mean() > 0.8


def test_unknown_engine_and_bad_stopping_rule_are_refused():
    with pytest.raises(ValueError, match="engine"):
        Preset(10, engine="lightgbm")
    with pytest.raises(ValueError, match="stopping rule"):
        Preset(10, repeats=3, stop_se=0.005, min_repeats=5)


def test_standard_errors_and_stopping_rule():
    rows = [{"features": "head", "accuracy": a} for a in (0.5, 0.6, 0.7)]
    rows += [{"features": "head_eye", "accuracy": a} for a in (0.9, 0.9, float("nan"))]
    se = standard_errors(rows)
    assert se["head"] == pytest.approx(0.1 / np.sqrt(3))
    assert se["head_eye"] == 0.0  # two defined repeats, equal
    assert settled(rows, 0.05, 2) == {"head_eye"} and settled(rows, 0.06, 2) == {"head", "head_eye"}
    assert settled(rows, 0.06, 4) == set()  # three repeats each: too few
    assert standard_errors([{"features": "head", "accuracy": float("nan")}])["head"] == np.inf


@pytest.fixture(scope="module")
def fold_runs():
    """One fold of a small population without and with the stopping rule: (fold, plain, full, stop,
    early, eligible), ``fold(preset, **kw)`` running ``loso_fold`` on it."""
    features = _population(per_region=20)
    eligible = sorted(features.driver.unique())
    sets = {"x30": ["x30"], "pupil": ["right_pupil_x", "left_pupil_x"]}

    def fold(preset, driver=eligible[0], **kw):
        return loso_fold(features, driver, eligible, preset, 1000, feature_sets=sets, **kw)

    base = dict(n_estimators=10, max_depth=8, repeats=15, confidence_threshold=1.5)
    plain, stop = Preset(**base), Preset(**base, stop_se=0.01, min_repeats=3)
    return fold, plain, fold(plain), stop, fold(stop), eligible


def test_stopping_rule_runs_a_prefix_of_the_full_protocol_per_feature_set(fold_runs):
    _, _, full, _, early, _ = fold_runs
    n = early.groupby("features").repeat.nunique()
    assert n["x30"] < n["pupil"] < 15  # each set stops on its own, before the cap
    for name, k in n.items():
        mine = early[early.features == name].reset_index(drop=True)
        pd.testing.assert_frame_equal(
            mine, full[(full.features == name) & (full.repeat < k)].reset_index(drop=True)
        )
        rows = mine.to_dict("records")
        assert name in settled(rows, 0.01, 3)
        assert k == 3 or name not in settled(rows[:-1], 0.01, 3)


def test_a_fold_goes_on_from_its_saved_repeats(fold_runs):
    fold, plain, full, stop, early, eligible = fold_runs
    first = full[full.repeat < 2]
    pd.testing.assert_frame_equal(fold(plain, done=first), full)
    # The stopping rule counts the saved repeats: resuming stops where the whole run stops.
    pd.testing.assert_frame_equal(fold(stop, done=first), early)
    # One set settled, the other part-way: the rest grows, in the rows' order of a whole run.
    part = early[(early.features == "pupil") | (early.repeat < 1)]
    assert part.groupby("features").size().to_dict() == {"x30": 1, "pupil": 4}
    pd.testing.assert_frame_equal(fold(stop, done=part), early)
    pd.testing.assert_frame_equal(fold(stop, done=early), early)  # already settled: nothing grown
    with pytest.raises(ValueError, match="not repeats 0..k-1"):
        fold(stop, done=full[full.repeat == 1])
    with pytest.raises(ValueError, match="not repeats 0..k-1"):
        fold(stop, driver=eligible[1], done=first)


def test_a_fold_stopped_after_any_repeat_goes_on_from_what_it_saved(fold_runs):
    fold, _, _, stop, early, eligible = fold_runs
    saved = []
    pd.testing.assert_frame_equal(fold(stop, on_repeat=saved.append), early)
    # One snapshot per repeat that grew a forest, each the rows so far in a whole run's order.
    assert [len(s) for s in saved] == sorted({len(s) for s in saved}) and len(saved[-1]) == len(early)
    assert len(saved) == early.repeat.nunique()
    for snapshot in saved[:-1]:
        pd.testing.assert_frame_equal(fold(stop, done=snapshot), early)
    features = _population(per_region=20)
    key = fold_key(features, eligible, stop)
    assert key == fold_key(features.sample(frac=1, random_state=0), eligible[::-1], stop)  # any order
    moved = features.assign(x30=features.x30 + 1e-9)
    assert fold_key(moved, eligible, stop)["features"] != key["features"]
    assert fold_key(features, eligible, Preset(**(stop.as_dict() | {"stop_se": 0.02}))) != key
    # Another set of drivers is another key, and the key names none of them (a withdrawn
    # participant's id would stay in every other fold's stamp).
    assert fold_key(features, eligible[:-1], stop)["eligible"] != key["eligible"]
    assert not any(d in json.dumps(key) for d in eligible)


def test_decision_rates_use_the_videos_frame_rate():
    frames = np.arange(0, 500)
    assert frame_rate(frames, frames / 25.0) == pytest.approx(25.0)
    assert frame_rate(frames[3:], frames[3:] / 12.5) == pytest.approx(12.5)
    assert frame_rate(np.array([0]), np.array([0.0])) == 30.0
    features = _population(per_region=20)
    eligible = sorted(features.driver.unique())
    preset = Preset(n_estimators=5, max_depth=8, repeats=1, confidence_threshold=1.5)
    at = {
        fps: loso_fold(features, eligible[0], eligible, preset, 600, fps=fps).iloc[0] for fps in (25.0, 30.0)
    }
    assert at[25.0].natural_kept_share > 0
    assert at[25.0].decision_rate_detected_hz == pytest.approx(at[25.0].natural_kept_share * 25)
    # Over all frames: kept decisions per second of a 600-frame video, 24 s at 25 fps.
    kept = at[25.0].natural_kept_share * len(features[features.driver == eligible[0]])
    assert at[25.0].decision_rate_all_hz == pytest.approx(kept / 24.0)
    assert at[30.0].decision_rate_all_hz == pytest.approx(kept / 20.0)


def test_votes_on_drivers_equal_the_trained_forests_probabilities():
    features = _population(per_region=20)
    drivers = sorted(features.driver.unique())
    preset = Preset(n_estimators=30, max_depth=8)
    X_test = features[features.driver == drivers[0]][FEATURE_SETS["head_eye"]].to_numpy()
    forest, _ = train_on_drivers(features, drivers[1:], preset, salt=2)
    classes, proba = votes_on_drivers(features, drivers[1:], X_test, preset, salt=2)
    assert list(classes) == list(forest.classes_)
    assert np.array_equal(proba, forest.predict_proba(X_test))
