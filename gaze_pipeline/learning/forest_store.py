"""A compact, exact file format for a fitted scikit-learn ``RandomForestClassifier``: the deployable
``gaze_model``.

A pickled forest keeps every node's 64-byte record (children, feature, threshold, impurity, sample
counts) and a float64 class-probability row for every node, inner ones included: about 112 bytes a
node, 1.2 GB for 2000 trees of depth 25 on a 40-driver population. Prediction needs much less,
and this format keeps only that, with nothing rounded that prediction can see:

- **Structure.** scikit-learn's depth-first builder numbers nodes in preorder (a left child is its
  parent + 1), so one code per node says "leaf" or "split on feature f" (uint8 below 255 features)
  and the children follow from the order.
- **Thresholds** of split nodes as float32, each the largest float32 at or below the float64
  threshold. The tree casts X to float32 and tests ``x <= t`` in float64; for every float32 ``x``
  (and t, ``r`` the largest float32 ``<= t``): ``x <= t`` puts ``x`` among the float32 values at most
  ``t``, so ``x <= r``; ``x <= r`` and ``r <= t`` give ``x <= t``. The same split, for every input.
  ``missing_go_to_left`` (where a NaN goes) is kept as one bit per split node.
- **Leaves** as integer class counts: with bootstrap the sample weights are whole numbers, a node's
  value is ``count / weight`` in float64, and the same division on the same integers gives the
  same bits. A pure leaf (nearly all at depth 25) is its class and its weight; the few others
  keep their whole count row. Inner nodes' counts are the sums of their leaves', so the value,
  ``weighted_n_node_samples`` and Gini ``impurity`` of every node are rebuilt bit for bit too, and
  with them ``feature_importances_``.

Not kept: ``n_node_samples`` (distinct training frames per node; no prediction or importance uses
it) is -1 on every loaded node, so ``export_graphviz``/``plot_tree`` show "samples = -1". Saving
re-builds every tree from what it wrote and refuses (``ValueError``) any forest it would not give
back exactly: trees grown best-first (``max_leaf_nodes``), fractional tree weights
(``class_weight="balanced_subsample"``), forests that keep sample weights for
``estimators_samples_`` (``sample_weight``, ``class_weight="balanced"``), several outputs, and
attributes it does not keep (``oob_score_``, or a new scikit-learn's).

File: a first line ``gaze-forest <format version>``, a line of JSON (scikit-learn's version, the
classes, the features, the forest's parameters, the caller's metadata, the payload's length and
SHA-256), then the payload: the arrays as an ``.npz``, xz-compressed. For 2000 trees of depth 25
on 35 rendered drivers (``benchmarks/model_size.py``): 26.6 MB, against 1163 MB pickled and 136 MB
with joblib's xz; thresholds are about 60% of it, node codes 20%, leaves 16%.
"""

import hashlib
import io
import json
import lzma
from pathlib import Path

import numpy as np
import sklearn
from sklearn.ensemble import RandomForestClassifier
from sklearn.tree import DecisionTreeClassifier
from sklearn.tree._tree import NODE_DTYPE, Tree

from gaze_pipeline.errors import ForestFileError
from gaze_pipeline.warehouse.atomic import write_atomic

FORMAT = "gaze-forest"
FORMAT_VERSION = 1

#: Fitted attributes of a forest and of its trees that the file keeps; any other one (a newer
#: scikit-learn's, ``oob_score_``) makes saving refuse rather than drop it.
_FOREST_FITTED = {"n_features_in_", "_n_samples", "n_outputs_", "classes_", "n_classes_", "_sample_weight",
                  "_n_samples_bootstrap", "estimator_", "estimators_", "feature_names_in_"}  # fmt: skip
_TREE_FITTED = {"n_features_in_", "n_outputs_", "classes_", "n_classes_", "max_features_", "tree_",
                "feature_names_in_"}  # fmt: skip


def _smallest_uint(maximum: int) -> type:
    return next(t for t in (np.uint8, np.uint16, np.uint32, np.uint64) if maximum <= np.iinfo(t).max)


def round_down_float32(threshold: np.ndarray) -> np.ndarray:
    """The largest float32 at or below each float64 threshold (``-inf`` below float32's range).

    For every float32 ``x``, ``x <= threshold`` exactly when ``x <= round_down_float32(threshold)``.
    """
    threshold = np.asarray(threshold, dtype=np.float64)
    with np.errstate(over="ignore"):  # beyond float32's range: +-inf, then the largest float32 below
        nearest = threshold.astype(np.float32)
        return np.where(nearest > threshold, np.nextafter(nearest, np.float32(-np.inf)), nearest)


def _scalar(value, name: str):
    """A parameter, class or fitted attribute as JSON (numpy scalars to Python's)."""
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise ValueError(f"{name}={value!r} cannot be stored (numbers, strings and None only)")


def _check_storable(forest: RandomForestClassifier) -> None:
    if not isinstance(forest, RandomForestClassifier):
        raise ValueError(f"scikit-learn's RandomForestClassifier only (this is a {type(forest).__name__})")
    if not hasattr(forest, "estimators_"):
        raise ValueError("the forest is not fitted")
    extra = set(vars(forest)) - _FOREST_FITTED - set(forest.get_params()) - {"estimator", "estimator_params"}
    extra |= {
        f"trees' {a}" for t in forest.estimators_ for a in set(vars(t)) - _TREE_FITTED - set(t.get_params())
    }
    if extra:
        raise ValueError(f"the file would not keep the forest's {', '.join(sorted(extra))}")
    params = forest.estimators_[0].get_params() | {"random_state": None}
    if any(t.get_params() | {"random_state": None} != params for t in forest.estimators_):
        raise ValueError("the trees' parameters differ (other than random_state)")
    if forest.n_outputs_ != 1:
        raise ValueError(f"one output only; this forest has {forest.n_outputs_}")
    if forest._sample_weight is not None:  # estimators_samples_ would need it
        raise ValueError("forests fitted with sample_weight or class_weight='balanced' are not stored")


def _encode_tree(tree: Tree, n_features: int, n_classes: int) -> dict[str, np.ndarray]:
    """One tree's node codes, split thresholds and directions, and leaf classes and counts."""
    left = tree.children_left
    leaf = left == -1
    splits = np.flatnonzero(~leaf)
    if not (np.array_equal(left[splits], splits + 1)):
        raise ValueError("trees must be grown depth first (nodes in preorder): max_leaf_nodes must be None")
    value = tree.value[:, 0, :]
    counts = np.rint(value[leaf] * tree.weighted_n_node_samples[leaf, None]).astype(np.int64)
    pure = (counts > 0).sum(axis=1) == 1
    leaf_class = np.where(pure, np.argmax(counts, axis=1), n_classes)
    return {  # small types already: a 2000-tree forest has some ten million nodes
        "code": np.where(leaf, n_features, tree.feature).astype(_smallest_uint(n_features)),
        "threshold": round_down_float32(tree.threshold[splits]),
        "missing_left": tree.missing_go_to_left[splits].astype(bool),
        "leaf_class": leaf_class.astype(_smallest_uint(n_classes)),
        "leaf_weight": counts[pure].sum(axis=1).astype(np.uint32),  # at most the bootstrap's size
        "impure_counts": counts[~pure].astype(np.uint32),
    }


def _subtree_ends(leaf: np.ndarray) -> np.ndarray:
    """For each node of a preorder tree, the last node of its subtree.

    With +1 for a split and -1 for a leaf, the running sum first falls one below its value before
    node ``i`` at the end of ``i``'s subtree.
    """
    n = len(leaf)
    step = np.where(leaf, -1, 1)
    total = np.cumsum(step)
    before = total - step
    lowest = int(total.min())
    order = np.argsort(total, kind="stable")
    keys = (total[order] - lowest) * n + order
    found = np.searchsorted(keys, (before - 1 - lowest) * n + np.arange(n))
    if total[-1] != -1 or (before < 0).any() or (found >= n).any():
        raise ForestFileError("a tree's node codes do not form a tree")
    return order[found]


def _decode_tree(code, threshold, missing_left, leaf_counts, max_depth, n_features, n_classes) -> Tree:
    """A scikit-learn ``Tree`` from :func:`_encode_tree`'s arrays (``leaf_counts``: one row a leaf)."""
    n = len(code)
    leaf = code == n_features
    ends = _subtree_ends(leaf)
    ids = np.arange(n)
    after = np.minimum(ids + 1, n - 1)  # only read for splits, whose next node exists
    counts = np.zeros((n + 1, n_classes), dtype=np.int64)
    counts[1:][leaf] = leaf_counts
    np.cumsum(counts, axis=0, out=counts)
    counts = counts[ends + 1] - counts[ids]  # a node's counts: those of the leaves in its subtree
    weight = counts.sum(axis=1).astype(np.float64)
    as_float = counts.astype(np.float64)
    nodes = np.zeros(n, dtype=NODE_DTYPE)
    nodes["left_child"] = np.where(leaf, -1, ids + 1)
    nodes["right_child"] = np.where(leaf, -1, ends[after] + 1)
    nodes["feature"] = np.where(leaf, -2, code)
    nodes["threshold"][leaf] = -2.0
    nodes["threshold"][~leaf] = threshold
    nodes["missing_go_to_left"][~leaf] = missing_left
    nodes["weighted_n_node_samples"] = weight
    # Gini as scikit-learn's criterion computes it; on whole numbers the sums are exact.
    nodes["impurity"] = 1.0 - (as_float * as_float).sum(axis=1) / (weight * weight)
    nodes["n_node_samples"] = -1  # not stored
    tree = Tree(n_features, np.array([n_classes], dtype=np.intp), 1)
    tree.__setstate__(
        {
            "max_depth": int(max_depth),
            "node_count": n,
            "nodes": nodes,
            "values": (as_float / weight[:, None])[:, None, :],
        }
    )
    return tree


def _same_tree(original: Tree, rebuilt: Tree) -> str | None:
    """What differs between a tree and its rebuilt copy that prediction or importances read."""
    splits = original.children_left != -1
    fields = {
        "children_left": (original.children_left, rebuilt.children_left),
        "children_right": (original.children_right, rebuilt.children_right),
        "feature": (original.feature[splits], rebuilt.feature[splits]),
        "missing_go_to_left": (original.missing_go_to_left[splits], rebuilt.missing_go_to_left[splits]),
        "value": (original.value, rebuilt.value),
        "weighted_n_node_samples": (original.weighted_n_node_samples, rebuilt.weighted_n_node_samples),
        "impurity": (original.impurity, rebuilt.impurity),
        "max_depth": (original.max_depth, rebuilt.max_depth),
    }
    return next((name for name, (a, b) in fields.items() if not np.array_equal(a, b)), None)


def _payload(forest: RandomForestClassifier) -> dict[str, np.ndarray]:
    n_features, n_classes = forest.n_features_in_, int(forest.n_classes_)
    trees = [e.tree_ for e in forest.estimators_]
    parts = [_encode_tree(t, n_features, n_classes) for t in trees]
    for i, (tree, part) in enumerate(zip(trees, parts)):
        rebuilt = _decode_tree(
            part["code"], part["threshold"], part["missing_left"], _leaf_counts(part, n_classes),
            tree.max_depth, n_features, n_classes,
        )  # fmt: skip
        differs = _same_tree(tree, rebuilt)
        if differs is not None:
            raise ValueError(
                f"tree {i} would not load back exactly ({differs} differs): this format needs whole-number "
                "sample weights (bootstrap, no class_weight or sample_weight)"
            )
    joined = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    most = max(int(joined["leaf_weight"].max(initial=0)), int(joined["impure_counts"].max(initial=0)))
    return {
        "node_count": np.array([t.node_count for t in trees], dtype=np.uint32),
        "max_depth": np.array([t.max_depth for t in trees], dtype=np.uint16),
        "code": joined["code"],
        "threshold": joined["threshold"],
        "missing_left": np.packbits(joined["missing_left"]),
        "leaf_class": joined["leaf_class"],
        "leaf_weight": joined["leaf_weight"].astype(_smallest_uint(most)),
        "impure_counts": joined["impure_counts"].reshape(-1, n_classes).astype(_smallest_uint(most)),
        "random_state": np.array([e.random_state for e in forest.estimators_], dtype=np.int64),
    }


def _leaf_counts(part: dict[str, np.ndarray], n_classes: int) -> np.ndarray:
    """Every leaf's class counts, in preorder, from its class and weight or its impure row."""
    leaf_class = part["leaf_class"].astype(np.intp)
    pure = leaf_class < n_classes
    counts = np.zeros((len(leaf_class), n_classes), dtype=np.int64)
    counts[np.flatnonzero(pure), leaf_class[pure]] = part["leaf_weight"]
    counts[~pure] = part["impure_counts"]
    return counts


def save_forest(
    path: str | Path,
    forest: RandomForestClassifier,
    features: list[str] | None = None,
    metadata: dict | None = None,
    preset: int = 6,
) -> Path:
    """Write a fitted forest to ``path`` in this module's format, atomically (a temporary file beside
    it, then a rename).

    Parameters
    ----------
    path : str or Path
    forest : RandomForestClassifier
        Fitted, one output, grown depth first with bootstrap weights (see the module's notes).
    features : list of str, optional
        The names of the columns of X, in order; default ``feature_names_in_`` if the forest has it.
    metadata : dict, optional
        Anything JSON to keep with the forest (e.g. the preset); :func:`read_header` returns it.
    preset : int, default 6
        xz preset (0-9). At 2000 trees 9 saves 0.4% (26.47 against 26.57 MB) for about 580 MB more
        memory while writing (a 64 MiB dictionary against 8 MiB).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        If the forest is not one this format gives back exactly, or ``features`` does not match it.
    """
    path = Path(path)
    _check_storable(forest)
    names = getattr(forest, "feature_names_in_", None)
    if features is not None and names is not None and list(features) != list(names):
        raise ValueError("features differ from the forest's feature_names_in_")
    features = list(features if features is not None else names if names is not None else [])
    if features and len(features) != forest.n_features_in_:
        raise ValueError(f"{len(features)} feature names for a forest of {forest.n_features_in_} features")
    arrays = _payload(forest)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    payload = lzma.compress(buffer.getbuffer(), format=lzma.FORMAT_XZ, preset=preset)
    first = forest.estimators_[0]
    header = {
        "sklearn": sklearn.__version__,
        "numpy": np.__version__,
        "classes": [_scalar(c, "a class") for c in forest.classes_],
        "classes_dtype": forest.classes_.dtype.str,
        "features": features,
        "feature_names_in": names is not None,
        "n_features": forest.n_features_in_,
        "n_trees": len(forest.estimators_),
        "params": {k: _scalar(v, k) for k, v in forest.get_params().items()},
        "fitted": {"_n_samples": forest._n_samples, "_n_samples_bootstrap": forest._n_samples_bootstrap},
        "tree_params": {k: _scalar(v, k) for k, v in first.get_params().items() if k != "random_state"},
        "max_features_": _scalar(first.max_features_, "max_features_"),
        "metadata": metadata or {},
        "payload_bytes": len(payload),
        "payload_sha256": hashlib.sha256(payload).hexdigest(),
    }

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as out:
            out.write(f"{FORMAT} {FORMAT_VERSION}\n".encode())
            out.write(json.dumps(header).encode() + b"\n")
            out.write(payload)

    return write_atomic(path, write)


def _read(path: Path, with_payload: bool) -> tuple[dict, bytes]:
    try:
        with open(path, "rb") as f:
            first = f.readline(64)
            if not first.startswith(FORMAT.encode() + b" "):
                raise ForestFileError(f"{path}: not a {FORMAT} file (it starts {first[:20]!r})")
            version = b" ".join(first.split()[1:]).decode(errors="replace") or "(none)"
            if version != str(FORMAT_VERSION):
                raise ForestFileError(
                    f"{path}: {FORMAT} format version {version}; this gaze_pipeline reads "
                    f"version {FORMAT_VERSION} (save the model again, or load it with the gaze_pipeline that "
                    "wrote it)"
                )
            try:
                header = json.loads(f.readline())
            except json.JSONDecodeError as err:
                raise ForestFileError(f"{path}: its header is damaged or cut short ({err})") from None
            payload = f.read() if with_payload else b""
    except OSError as err:
        raise ForestFileError(f"{path}: cannot read it ({err.strerror})") from err
    if with_payload and len(payload) != header["payload_bytes"]:
        raise ForestFileError(
            f"{path}: truncated or padded: {len(payload)} bytes of forest where the header says "
            f"{header['payload_bytes']} (the copy or the write did not finish; copy or save it again)"
        )
    if with_payload and hashlib.sha256(payload).hexdigest() != header["payload_sha256"]:
        raise ForestFileError(f"{path}: the forest's bytes do not match their checksum (the file is damaged)")
    return header, payload


def read_header(path: str | Path) -> dict:
    """The header of a forest file (versions, classes, features, parameters, metadata) without
    reading the forest."""
    return _read(Path(path), with_payload=False)[0]


def load_forest(path: str | Path) -> RandomForestClassifier:
    """The forest :func:`save_forest` wrote: a fitted ``RandomForestClassifier`` whose
    ``predict_proba``, ``apply`` and ``feature_importances_`` equal the saved forest's bit for bit
    (``n_node_samples`` is -1 throughout).

    Raises
    ------
    ForestFileError
        If the file is not this format or version, was written by another scikit-learn minor
        version, or is truncated or damaged; the message names the file.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from sklearn.ensemble import RandomForestClassifier
    >>> rng = np.random.default_rng(0)
    >>> X, y = rng.normal(size=(200, 3)), rng.integers(0, 2, 200)
    >>> forest = RandomForestClassifier(n_estimators=5, random_state=0).fit(X, y)
    >>> path = save_forest(pathlib.Path(tempfile.mkdtemp()) / "model.forest", forest)
    >>> bool((load_forest(path).predict_proba(X) == forest.predict_proba(X)).all())
    True
    """
    path = Path(path)
    header, payload = _read(path, with_payload=True)
    saved, here = header["sklearn"].split(".")[:2], sklearn.__version__.split(".")[:2]
    if saved != here:
        raise ForestFileError(
            f"{path}: saved with scikit-learn {header['sklearn']}, this is {sklearn.__version__}; "
            f"load it with scikit-learn {'.'.join(saved)}.x or train the model again"
        )
    with np.load(io.BytesIO(lzma.decompress(payload))) as npz:
        arrays = {k: npz[k] for k in npz.files}
    n_features, classes = header["n_features"], np.array(header["classes"], dtype=header["classes_dtype"])
    n_classes = len(classes)
    forest = RandomForestClassifier(**header["params"])
    fitted = {
        "n_features_in_": n_features, "n_outputs_": 1, "classes_": classes, "n_classes_": n_classes,
        "_sample_weight": None, "estimator_": DecisionTreeClassifier(), **header["fitted"],
    }  # fmt: skip
    if header["feature_names_in"]:
        fitted["feature_names_in_"] = np.array(header["features"], dtype=object)
    vars(forest).update(fitted)
    node_at = np.concatenate([[0], np.cumsum(arrays["node_count"], dtype=np.int64)])
    leaf_at = np.concatenate([[0], np.cumsum(np.add.reduceat(arrays["code"] == n_features, node_at[:-1]))])
    split_at = node_at - leaf_at
    missing_left = np.unpackbits(arrays["missing_left"], count=int(split_at[-1])).astype(bool)
    leaf_counts = _leaf_counts(arrays, n_classes)
    estimators = []
    for i, random_state in enumerate(arrays["random_state"]):
        tree = DecisionTreeClassifier(**header["tree_params"], random_state=int(random_state))
        split, leaves = slice(split_at[i], split_at[i + 1]), slice(leaf_at[i], leaf_at[i + 1])
        vars(tree).update(
            n_features_in_=n_features, n_outputs_=1, classes_=classes.copy(), n_classes_=np.int64(n_classes),
            max_features_=header["max_features_"],
            tree_=_decode_tree(
                arrays["code"][node_at[i] : node_at[i + 1]].astype(np.intp), arrays["threshold"][split],
                missing_left[split], leaf_counts[leaves], arrays["max_depth"][i], n_features, n_classes,
            ),
        )  # fmt: skip
        if header["feature_names_in"]:
            tree.feature_names_in_ = forest.feature_names_in_
        estimators.append(tree)
    forest.estimators_ = estimators
    return forest
