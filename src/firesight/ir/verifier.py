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

Evaluation walks all trees at once, one NumPy step per depth level (no per-sample loop).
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

__all__ = ["TreeEnsemble", "VerifierModel", "load_verifier", "DEFAULT_MODEL"]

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
        """Raw scores ``baseline + Σ leaf values`` of the rows of ``x`` (n × F)."""
        x = np.asarray(x, np.float64)
        n = x.shape[0]
        feat, thr, mleft, left, right = self._walk_tables()
        xt = np.ascontiguousarray(x.T).ravel()  # feature-major: x[i, f] = xt[f·n + i]
        col = np.arange(n)
        node = np.repeat(self.roots[:, None], n, axis=1)  # trees × n
        for _ in range(self.depth):
            v = xt[feat[node] * n + col]
            go_left = (v <= thr[node]) | (np.isnan(v) & mleft[node])
            node = np.where(go_left, left[node], right[node])
        return self.baseline + self.value[node].sum(axis=0)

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


@functools.lru_cache(maxsize=8)
def load_verifier(path: str = "") -> VerifierModel:
    """The model file at ``path`` (empty: the shipped model)."""
    if path:
        p = Path(path)
        if not p.is_file():
            raise InputError("ir.learned_model", f"no such model file {path!r}")
        text, name = p.read_text(), str(p)
    else:
        ref = resources.files("firesight.ir") / "models" / DEFAULT_MODEL
        if not ref.is_file():
            raise InputError("ir-learned", f"the shipped model {DEFAULT_MODEL} is missing; "
                             "train one with `firesight train ir`")
        text, name = ref.read_text(), DEFAULT_MODEL
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(name, f"not JSON: {exc}") from exc
    return VerifierModel.from_json(data, name)
