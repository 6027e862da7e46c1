"""gaze_pipeline.learning.forest_store: a forest file that loads back to the same predictions bit for bit,
and refuses clearly what it cannot read or keep."""

import json
import pickle

import numpy as np
import pandas as pd
import pytest
import sklearn
from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier

from gaze_pipeline.learning.forest_store import (
    FORMAT,
    ForestFileError,
    load_forest,
    read_header,
    round_down_float32,
    save_forest,
)

CLASSES = np.array(["left", "road", "right"], dtype=object)


def _data(n: int, seed: int, nan_share: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Features with a learnable class and some ties (the quantised column), so trees have both
    pure and impure leaves at the depth limit."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 7))
    X[:, 3] = np.round(X[:, 3])
    y = CLASSES[np.digitize(X[:, 0] + 0.5 * X[:, 1] + rng.normal(scale=0.7, size=n), [-0.5, 0.5])]
    X[rng.random(X.shape) < nan_share] = np.nan
    return X, y


@pytest.fixture(scope="module")
def forest() -> RandomForestClassifier:
    X, y = _data(600, 0, nan_share=0.05)  # NaNs in training: missing_go_to_left carries meaning
    return RandomForestClassifier(n_estimators=12, max_depth=8, random_state=0, n_jobs=1).fit(X, y)


def _thresholds(forest) -> tuple[np.ndarray, np.ndarray]:
    trees = [e.tree_ for e in forest.estimators_]
    splits = [t.children_left != -1 for t in trees]
    return (
        np.concatenate([t.feature[s] for t, s in zip(trees, splits)]),
        np.concatenate([t.threshold[s] for t, s in zip(trees, splits)]),
    )


def test_round_down_float32_keeps_every_comparison():
    rng = np.random.default_rng(1)
    big = float(np.finfo(np.float32).max)
    a = rng.normal(scale=10, size=4000).astype(np.float32)
    t = np.concatenate(
        [
            # scikit-learn's thresholds: midway between two float32 feature values, here neighbours
            # (the float64 midpoint is a tie that rounding to nearest float32 may send up)
            (a.astype(np.float64) + np.nextafter(a, np.float32(np.inf))) / 2,
            (a.astype(np.float64) + rng.normal(scale=10, size=4000).astype(np.float32)) / 2,
            a.astype(np.float64),  # exactly float32
            a * (1 + 2**-40),
            [0.0, -0.0, 1e-45, -1e-45, 1e-300, -1e-300, big, -big, 2 * big, -2 * big, np.inf, -np.inf],
        ]
    )
    r = round_down_float32(t)
    assert r.dtype == np.float32
    with np.errstate(over="ignore"):
        up, down, nearest = (
            np.nextafter(r, np.float32(np.inf)),
            np.nextafter(r, np.float32(-np.inf)),
            t.astype(np.float32),
        )
    assert (r.astype(np.float64) <= t).all() and ((up.astype(np.float64) > t) | (r == t)).all()  # the largest
    assert (nearest != r).sum() > 1000  # the ties and others where rounding to nearest goes up
    for x in [r, up, down, nearest, rng.normal(scale=10, size=len(t)).astype(np.float32)]:
        assert np.array_equal(x.astype(np.float64) <= t, x <= r)  # x <= r: float32 against float32


def test_predictions_equal_bit_for_bit(forest, tmp_path):
    path = save_forest(tmp_path / "model.gf", forest)
    loaded = load_forest(path)
    X_held, _ = _data(3000, 2, nan_share=0.05)  # held out, NaNs included
    feature, threshold = _thresholds(forest)
    rng = np.random.default_rng(3)
    finite = np.flatnonzero(np.isfinite(threshold))  # inf: a split that sends only NaNs right
    pick = rng.choice(finite, size=5000)
    down = round_down_float32(threshold[pick])
    # Each row has one feature on a split: its stored threshold, the float32 on either side, or the
    # float64 threshold rounded to the nearest float32.
    near = np.stack(
        [down, np.nextafter(down, np.float32(np.inf)), np.nextafter(down, np.float32(-np.inf)),
         threshold[pick].astype(np.float32)], axis=1,
    )  # fmt: skip
    on_edges = X_held[rng.integers(len(X_held), size=5000)].astype(np.float32)
    on_edges[np.arange(5000), feature[pick]] = near[np.arange(5000), rng.integers(4, size=5000)]
    for X in (X_held, on_edges, rng.normal(scale=100, size=(2000, 7))):
        assert np.array_equal(loaded.predict_proba(X), forest.predict_proba(X))
        assert np.array_equal(loaded.apply(X), forest.apply(X))
    assert np.array_equal(loaded.feature_importances_, forest.feature_importances_)
    assert list(loaded.classes_) == list(forest.classes_) and loaded.classes_.dtype == forest.classes_.dtype
    assert loaded.get_params() == forest.get_params()
    assert all(np.array_equal(a, b) for a, b in zip(loaded.estimators_samples_, forest.estimators_samples_))
    assert (loaded.estimators_[0].tree_.n_node_samples == -1).all()  # not stored


def test_impure_leaves_and_integer_classes(tmp_path):
    X, y = _data(500, 4)
    y = (y == "road").astype(int) + 2 * (y == "right")
    forest = RandomForestClassifier(n_estimators=6, max_depth=3, random_state=1).fit(X, y)
    assert any((e.tree_.value[e.tree_.children_left == -1].max(axis=2) < 1).any() for e in forest.estimators_)
    loaded = load_forest(save_forest(tmp_path / "m.gf", forest))
    assert loaded.classes_.dtype == forest.classes_.dtype
    assert np.array_equal(loaded.predict(X), forest.predict(X))
    assert np.array_equal(loaded.predict_proba(X), forest.predict_proba(X))


def test_header_names_versions_classes_features(forest, tmp_path):
    names = [f"f{i}" for i in range(7)]
    path = save_forest(
        tmp_path / "model.gf", forest, features=names, metadata={"preset": {"n_estimators": 12}}
    )
    header = read_header(path)
    assert header["sklearn"] == sklearn.__version__
    assert header["classes"] == sorted(CLASSES)
    assert header["features"] == names and header["n_trees"] == 12
    assert header["metadata"] == {"preset": {"n_estimators": 12}}
    assert path.read_bytes().startswith(f"{FORMAT} 1\n".encode())
    assert not hasattr(load_forest(path), "feature_names_in_")  # the forest was fitted on an array
    with pytest.raises(ValueError, match="3 feature names"):
        save_forest(tmp_path / "bad.gf", forest, features=names[:3])


def test_dataframe_feature_names_come_back(tmp_path):
    X, y = _data(300, 5)
    frame = pd.DataFrame(X, columns=[f"c{i}" for i in range(7)])
    forest = RandomForestClassifier(n_estimators=3, max_depth=5, random_state=0).fit(frame, y)
    loaded = load_forest(save_forest(tmp_path / "m.gf", forest))
    assert list(loaded.feature_names_in_) == list(frame.columns)
    assert np.array_equal(loaded.predict_proba(frame), forest.predict_proba(frame))


def test_much_smaller_than_a_pickle(forest, tmp_path):
    path = save_forest(tmp_path / "model.gf", forest)
    assert path.stat().st_size * 10 < len(pickle.dumps(forest))


def _rewrite_header(path, **changes):
    first, header, payload = path.read_bytes().split(b"\n", 2)
    path.write_bytes(first + b"\n" + json.dumps(json.loads(header) | changes).encode() + b"\n" + payload)


def test_unreadable_files_name_themselves(forest, tmp_path):
    good = save_forest(tmp_path / "model.gf", forest).read_bytes()
    cases = {
        "truncated": (good[: len(good) - 100], "truncated"),
        "damaged": (good[:-50] + bytes([good[-50] ^ 1]) + good[-49:], "checksum"),
        "header": (good[:40], "header is damaged or cut short"),
        "other": (b"PK\x03\x04 a zip", "not a gaze-forest file"),
        "version": (good.replace(b"gaze-forest 1\n", b"gaze-forest 7\n", 1), "format version 7"),
        "no version": (good.replace(b"gaze-forest 1\n", b"gaze-forest \n", 1), r"format version \(none\);"),
    }
    for name, (content, message) in cases.items():
        path = tmp_path / f"{name}.gf"
        path.write_bytes(content)
        with pytest.raises(ForestFileError, match=message) as err:
            load_forest(path)
        assert str(path) in str(err.value)
    path = tmp_path / "sklearn.gf"
    path.write_bytes(good)
    _rewrite_header(path, sklearn="0.24.2")
    with pytest.raises(ForestFileError, match=r"saved with scikit-learn 0\.24\.2") as err:
        load_forest(path)
    assert str(path) in str(err.value)
    with pytest.raises(ForestFileError, match="cannot read it"):
        load_forest(tmp_path / "missing.gf")


@pytest.mark.filterwarnings("ignore:Some inputs do not have OOB scores")
@pytest.mark.parametrize(
    "params, message",
    [
        ({"class_weight": "balanced_subsample"}, "whole-number sample weights"),
        ({"class_weight": "balanced"}, "class_weight='balanced'"),
        ({"max_leaf_nodes": 20}, "depth first"),
        ({"oob_score": True}, "oob_score_"),
    ],
)
def test_refuses_forests_it_would_not_give_back(params, message, tmp_path):
    X, y = _data(300, 6)
    forest = RandomForestClassifier(n_estimators=4, max_depth=6, random_state=0, **params).fit(X, y)
    path = tmp_path / "model.gf"
    path.write_bytes(b"the previous model")
    with pytest.raises(ValueError, match=message):
        save_forest(path, forest)
    assert path.read_bytes() == b"the previous model"  # untouched
    assert [p.name for p in tmp_path.iterdir()] == ["model.gf"]  # no temporary file left


def test_parameters_it_cannot_write_are_named(tmp_path):
    X, y = _data(100, 8)
    forest = RandomForestClassifier(n_estimators=2, random_state=np.random.RandomState(0)).fit(X, y)
    with pytest.raises(ValueError, match=r"random_state=RandomState"):
        save_forest(tmp_path / "m.gf", forest)


def test_only_fitted_scikit_learn_forests(tmp_path):
    with pytest.raises(ValueError, match="not fitted"):
        save_forest(tmp_path / "m.gf", RandomForestClassifier())
    with pytest.raises(ValueError, match=r"only \(this is a ExtraTreesClassifier\)"):
        save_forest(tmp_path / "m.gf", ExtraTreesClassifier(n_estimators=2).fit(*_data(50, 9)))


def test_save_replaces_atomically(forest, tmp_path):
    path = tmp_path / "model.gf"
    path.write_bytes(b"old")
    save_forest(path, forest)
    assert [p.name for p in tmp_path.iterdir()] == ["model.gf"]
    assert np.array_equal(
        load_forest(path).predict_proba(_data(50, 7)[0]), forest.predict_proba(_data(50, 7)[0])
    )
