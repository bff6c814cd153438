"""The learned candidate verifier of ``ir-learned``: a gradient-boosted tree ensemble evaluated
with NumPy (no scikit-learn, no PyTorch at run time).

The model file is JSON (``firesight/ir/models/ir_learned.json``, written by
:mod:`firesight.train.ir_verifier`): the feature names it was trained on, the candidate settings,
the input it was built for (thermal image kinds and the frame size range), the decision
threshold chosen on validation, and the trees of a binary
``sklearn.ensemble.HistGradientBoostingClassifier`` flattened into arrays — per node: feature
index, threshold, where missing values go, left/right child, leaf flag and leaf value. The
probability of fire is ``σ(baseline + Σ_trees leaf value)``; a sample goes left at a split
when ``x ≤ threshold`` (or when x is NaN and ``missing_left``), as in scikit-learn.

Evaluation tests every split of every tree at once and finds each tree's exit leaf from bit
masks (:meth:`TreeEnsemble.exit_leaves`, "QuickScorer"); the plain walk of all trees at once,
one NumPy step per depth level, is kept as its reference (:meth:`TreeEnsemble.decision_walk`).
Neither has a per-sample loop.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["TreeEnsemble", "VerifierModel", "load_verifier", "read_model_json", "DEFAULT_MODEL"]

DEFAULT_MODEL = "ir_learned.json"
"""File name of the shipped model in the ``firesight.ir.models`` package data."""

MODEL_FORMAT = "firesight-ir-verifier-1"


@dataclass(frozen=True, eq=False)
class TreeEnsemble:
    """Flattened trees (module docstring). Node arrays are concatenated over trees; ``roots``
    holds each tree's root index."""

    feature: np.ndarray  # int32
    threshold: np.ndarray  # float64
    missing_left: np.ndarray  # bool
    left: np.ndarray  # int32 (global node index)
    right: np.ndarray  # int32
    leaf: np.ndarray  # bool
    value: np.ndarray  # float64
    roots: np.ndarray  # int32
    baseline: float
    depth: int

    def decision(self, x: np.ndarray) -> np.ndarray:
        """Raw scores ``baseline + Σ leaf values`` of the rows of ``x`` (n × F): the leaf of
        every (tree, sample) by :meth:`exit_leaves`, then the same sum over trees as
        :meth:`decision_walk` (identical floats)."""
        x = np.asarray(x, np.float64)
        return self.baseline + self.value[self.exit_leaves(x)].sum(axis=0)

    def exit_leaves(self, x: np.ndarray, chunk: int = 1024) -> np.ndarray:
        """The leaf (global node index) each row of ``x`` reaches in each tree (trees × n),
        with every split of every tree tested at once (the bit-vector traversal of Lucchese et
        al., "QuickScorer", SIGIR 2015): the leaves of a tree are numbered left to right, and a
        split that sends the sample right rules out the leaves of its left subtree (a bit mask);
        with all the tree's splits that go right applied, the exit leaf is the lowest leaf left.
        Equal to walking the tree (:meth:`decision_walk`; the tests pin it).

        The comparisons run on small integers: per feature, the sorted distinct thresholds
        ``t`` of its splits; a value ``v`` becomes ``b = #{t < v}`` (``np.searchsorted``), and
        ``v ≤ t_k ⟺ b ≤ k`` exactly, ±inf included. A missing value (NaN) sorts after every
        threshold (goes right); the splits that send it left read a second copy of the
        feature where NaN is −1. Trees with more than 64 leaves fall back to the walk.
        ``chunk`` rows at a time (bounded memory)."""
        x = np.asarray(x, np.float64)
        n = x.shape[0]
        qs = self._quickscorer()
        if qs is None:
            return self._walk(x)
        cuts, feat, mleft, kbin, clear, leaf_of = qs
        n_feat = x.shape[1] if x.ndim == 2 else 0
        if len(cuts) > n_feat:
            raise InputError("verifier features", f"the trees read {len(cuts)} feature columns, "
                             f"got shape {x.shape}")
        col = feat + n_feat * mleft  # missing-left splits read the NaN → −1 copy
        trees = np.arange(leaf_of.shape[0])[:, None]
        out = np.empty((leaf_of.shape[0], n), np.intp)
        for i in range(0, n, chunk):
            xc = x[i:i + chunk]
            m = xc.shape[0]
            bins = np.zeros((2 * n_feat, m), np.int16)
            for f, t in enumerate(cuts):
                if len(t):
                    v = xc[:, f]
                    b = np.searchsorted(t, v)
                    bins[f] = b
                    bins[n_feat + f] = np.where(np.isnan(v), -1, b)
            right = bins[col] > kbin[:, :, None]  # trees × splits × m: goes right
            ruled_out = np.bitwise_or.reduce(right * clear[:, :, None], axis=1)  # trees × m
            left = ~ruled_out
            low = left & (ruled_out + clear.dtype.type(1))  # lowest set bit of ~ruled_out
            k = np.log2(low.astype(np.float64)).astype(np.intp)  # its index: the exit leaf
            out[:, i:i + m] = leaf_of[trees, k]
        return out

    def decision_walk(self, x: np.ndarray) -> np.ndarray:
        """:meth:`decision` by walking all trees at once, one NumPy step per depth level (the
        reference for :meth:`exit_leaves`)."""
        x = np.asarray(x, np.float64)
        return self.baseline + self.value[self._walk(x)].sum(axis=0)

    def _walk(self, x: np.ndarray) -> np.ndarray:
        n = x.shape[0]
        feat, thr, mleft, left, right = self._walk_tables()
        xt = np.ascontiguousarray(x.T).ravel()  # feature-major: x[i, f] = xt[f·n + i]
        col = np.arange(n)
        node = np.repeat(self.roots[:, None], n, axis=1)  # trees × n
        for _ in range(self.depth):
            v = xt[feat[node] * n + col]
            go_left = (v <= thr[node]) | (np.isnan(v) & mleft[node])
            node = np.where(go_left, left[node], right[node])
        return node

    def _walk_tables(self) -> tuple[np.ndarray, ...]:
        """Node tables where a leaf points to itself (so a walk needs no leaf test)."""
        cached = self.__dict__.get("_tables")
        if cached is None:
            idx = np.arange(len(self.leaf), dtype=np.int32)
            left = np.where(self.leaf, idx, self.left)
            right = np.where(self.leaf, idx, self.right)
            feat = np.where(self.leaf, 0, self.feature).astype(np.intp)
            thr = np.where(self.leaf, np.inf, self.threshold)
            cached = (feat, thr, self.missing_left & ~self.leaf, left, right)
            object.__setattr__(self, "_tables", cached)
        return cached

    def _quickscorer(self) -> tuple[Any, ...] | None:
        """Tables of :meth:`exit_leaves`: the sorted distinct thresholds of each feature; per
        (tree, split) — trees padded to the same number of splits with splits that never go
        right — the feature read, whether missing values go left, the threshold's rank in its
        feature's list, and the bits of the leaves it rules out when the sample goes right
        (its left subtree's); and the leaf node of each (tree, leaf number). None when a tree
        has more than 64 leaves."""
        if "_qs" in self.__dict__:
            return self.__dict__["_qs"]
        trees = []
        for root in self.roots.tolist():
            leaves: list[int] = []
            splits: list[tuple[int, int]] = []  # node, number of the first leaf under it
            stack: list[int] = [int(root)]
            while stack:  # pre-order, left first: the leaves come out left to right
                node = stack.pop()
                if self.leaf[node]:
                    leaves.append(node)
                else:
                    splits.append((node, len(leaves)))
                    stack.append(int(self.right[node]))
                    stack.append(int(self.left[node]))
            trees.append((leaves, splits))
        max_leaves = max(len(lv) for lv, _ in trees)
        if max_leaves > 64:
            object.__setattr__(self, "_qs", None)
            return None
        dt = next(t for t, b in ((np.uint16, 16), (np.uint32, 32), (np.uint64, 64))
                  if max_leaves <= b)
        split = ~self.leaf
        n_feat = int(self.feature[split].max()) + 1 if split.any() else 0
        cuts = [np.unique(self.threshold[split & (self.feature == f)]) for f in range(n_feat)]
        if max((len(c) for c in cuts), default=0) >= np.iinfo(np.int16).max:
            object.__setattr__(self, "_qs", None)
            return None
        n_split = max(1, max(len(sp) for _, sp in trees))
        shape = (len(trees), n_split)
        feat = np.zeros(shape, np.intp)
        mleft = np.zeros(shape, np.intp)
        kbin = np.full(shape, np.iinfo(np.int16).max, np.int16)  # padding: never right
        clear = np.zeros(shape, dt)
        leaf_of = np.zeros((len(trees), max_leaves), np.intp)
        below = self._left_leaves()
        for t, (leaves, splits) in enumerate(trees):
            leaf_of[t, :len(leaves)] = leaves
            for j, (node, first) in enumerate(splits):
                f = int(self.feature[node])
                feat[t, j] = f
                mleft[t, j] = int(self.missing_left[node])
                kbin[t, j] = int(np.searchsorted(cuts[f], self.threshold[node]))
                clear[t, j] = ((1 << int(below[node])) - 1) << first
        cached = (cuts, feat, mleft, kbin, clear, leaf_of)
        object.__setattr__(self, "_qs", cached)
        return cached

    def _left_leaves(self) -> np.ndarray:
        """Number of leaves under each node's left child (0 for leaves)."""
        m = len(self.leaf)
        count = np.zeros(m, np.int64)
        order = []  # post-order, iteratively
        for root in self.roots.tolist():
            stack = [int(root)]
            while stack:
                node = stack.pop()
                order.append(node)
                if not self.leaf[node]:
                    stack.extend((int(self.left[node]), int(self.right[node])))
        size = np.zeros(m, np.int64)
        for node in reversed(order):  # children before parents
            size[node] = 1 if self.leaf[node] else size[self.left[node]] + size[self.right[node]]
        count[~self.leaf] = size[self.left[~self.leaf]]
        return count

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        """P(fire) of each row of ``x``."""
        if len(x) == 0:
            return np.zeros(0)
        return 1.0 / (1.0 + np.exp(-self.decision(x)))

    def to_json(self) -> dict[str, Any]:
        return {"feature": self.feature.tolist(), "threshold": self.threshold.tolist(),
                "missing_left": self.missing_left.astype(int).tolist(),
                "left": self.left.tolist(), "right": self.right.tolist(),
                "leaf": self.leaf.astype(int).tolist(), "value": self.value.tolist(),
                "roots": self.roots.tolist(), "baseline": self.baseline, "depth": self.depth}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> TreeEnsemble:
        return cls(np.asarray(d["feature"], np.int32), np.asarray(d["threshold"], np.float64),
                   np.asarray(d["missing_left"], bool), np.asarray(d["left"], np.int32),
                   np.asarray(d["right"], np.int32), np.asarray(d["leaf"], bool),
                   np.asarray(d["value"], np.float64), np.asarray(d["roots"], np.int32),
                   float(d["baseline"]), int(d["depth"]))

    @classmethod
    def from_sklearn(cls, model: Any) -> TreeEnsemble:
        """Flatten a fitted binary ``HistGradientBoostingClassifier`` (train time only)."""
        preds = model._predictors  # one list of TreePredictor per iteration
        if any(len(p) != 1 for p in preds):
            raise InputError("model", "only binary classifiers can be flattened")
        parts: dict[str, list[np.ndarray]] = {k: [] for k in
                                              ("feature", "threshold", "missing_left", "left",
                                               "right", "leaf", "value")}
        roots, offset, depth = [], 0, 0
        for (tree,) in preds:
            nodes = tree.nodes
            m = len(nodes)
            roots.append(offset)
            parts["feature"].append(nodes["feature_idx"].astype(np.int32))
            parts["threshold"].append(nodes["num_threshold"].astype(np.float64))
            parts["missing_left"].append(nodes["missing_go_to_left"].astype(bool))
            leaf = nodes["is_leaf"].astype(bool)
            parts["left"].append(np.where(leaf, 0, nodes["left"] + offset).astype(np.int32))
            parts["right"].append(np.where(leaf, 0, nodes["right"] + offset).astype(np.int32))
            parts["leaf"].append(leaf)
            parts["value"].append(np.where(leaf, nodes["value"], 0.0).astype(np.float64))
            depth = max(depth, int(nodes["depth"].max()))
            offset += m
        cat = {k: np.concatenate(v) for k, v in parts.items()}
        baseline = float(np.ravel(model._baseline_prediction)[0])
        return cls(cat["feature"], cat["threshold"], cat["missing_left"], cat["left"],
                   cat["right"], cat["leaf"], cat["value"], np.asarray(roots, np.int32),
                   baseline, depth)


@dataclass(frozen=True, eq=False)
class VerifierModel:
    """A loaded model file (module docstring)."""

    trees: TreeEnsemble
    features: tuple[str, ...]
    threshold: float
    candidate: dict[str, float]
    kinds: tuple[str, ...]
    min_size: tuple[int, int]
    max_size: tuple[int, int]
    meta: dict[str, Any]
    path: str = ""

    def check_input(self, shape: tuple[int, ...], kind: str) -> None:
        """Refuse a thermal image of a kind (depth) or size the model was not built for."""
        if kind not in self.kinds:
            raise InputError(
                f"thermal image for model {self.path or DEFAULT_MODEL}",
                f"image kind {kind!r} (e.g. uint16 counts without a °C conversion) — the model "
                f"was built for {', '.join(self.kinds)}; convert counts to °C "
                "(ir.counts_to_kelvin) or use ir-plus")
        h, w = shape[:2]
        (h0, w0), (h1, w1) = self.min_size, self.max_size
        if not (h0 <= h <= h1 and w0 <= w <= w1):
            raise InputError(
                f"thermal image for model {self.path or DEFAULT_MODEL}",
                f"size {w}×{h} px outside the {w0}×{h0} … {w1}×{h1} px the model was built for")

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        if x.ndim != 2 or x.shape[1] != len(self.features):
            raise InputError("verifier features", f"expected n × {len(self.features)} columns, "
                             f"got shape {x.shape}")
        return self.trees.predict_proba(x)

    def to_json(self) -> dict[str, Any]:
        return {"format": MODEL_FORMAT, "features": list(self.features),
                "threshold": self.threshold, "candidate": self.candidate,
                "input": {"kinds": list(self.kinds), "min_size": list(self.min_size),
                          "max_size": list(self.max_size)},
                "meta": self.meta, "trees": self.trees.to_json()}

    @classmethod
    def from_json(cls, d: dict[str, Any], path: str = "") -> VerifierModel:
        if d.get("format") != MODEL_FORMAT:
            raise InputError(path or "verifier model", f"not a {MODEL_FORMAT} model file")
        inp = d["input"]
        return cls(TreeEnsemble.from_json(d["trees"]), tuple(d["features"]),
                   float(d["threshold"]), dict(d["candidate"]), tuple(inp["kinds"]),
                   tuple(inp["min_size"]), tuple(inp["max_size"]), dict(d.get("meta", {})),
                   path)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), separators=(",", ":")) + "\n")


def read_model_json(path: str, setting: str, package: str, filename: str, hint: str
                    ) -> tuple[Any, str]:
    """``(parsed JSON, name)`` of the model file at ``path``, or (empty ``path``) of the file
    ``filename`` shipped in ``package``; a missing or non-JSON file is an :class:`InputError`
    naming it (``setting`` names the option that points at it, ``hint`` how to make one)."""
    if path:
        p = Path(path)
        if not p.is_file():
            raise InputError(setting, f"no such model file {path!r}")
        text, name = p.read_text(), str(p)
    else:
        ref = resources.files(package).joinpath(*filename.split("/"))
        if not ref.is_file():
            raise InputError(setting, f"the shipped model {filename} is missing; {hint}")
        text, name = ref.read_text(), filename.rsplit("/", 1)[-1]
    try:
        return json.loads(text), name
    except json.JSONDecodeError as exc:
        raise InputError(name, f"not JSON: {exc}") from exc


@functools.lru_cache(maxsize=8)
def load_verifier(path: str = "") -> VerifierModel:
    """The model file at ``path`` (empty: the shipped model)."""
    data, name = read_model_json(path, "ir.learned_model", "firesight.ir",
                                 f"models/{DEFAULT_MODEL}", "train one with `firesight train ir`")
    return VerifierModel.from_json(data, name)
