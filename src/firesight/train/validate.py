"""Validation on held-out sources: temperature calibration, threshold choice, per-source scores.

Runs the *exported* model through the run-time path (:class:`~firesight.learned.runtime.
SegmentationModel`, ONNX Runtime), so the numbers are those of what ships.

- **Calibration** (per class): the temperature ``T`` minimising the cross-entropy of
  ``sigmoid(logit / T)`` on the labelled (``POS``/``NEG``) validation pixels, on a grid
  0.5–4.
- **Image decision** at threshold ``t``: the frame is flagged when the mask ``p ≥ t`` after the
  3×3 opening still has a connected component of ≥ ``min_area`` pixels (the method's tail,
  blobs ``min_area`` = 10 by default).
- **Threshold choice** (per class, on the grid 0.05…0.95): the largest *balance* — pooled pixel
  F1 + image-level TPR − image-level FPR (pixel F1 plus Youden's J) — among the thresholds
  whose image-level FPR on the validation negatives is ≤ ``max_fpr`` (default 1: no limit);
  if none qualifies, the largest balance among all. (A hard 5 % limit, the earlier default,
  pushed the fire threshold to 0.9 where the validation network found 0.40 of the fire
  images: the limit was met on indoor look-alikes by missing small and dim fires.)
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..learned.runtime import SegmentationModel
from .data import IGNORE, NEG, POS, WEAK, SourceData

__all__ = ["PIXEL_LAYOUTS", "THRESHOLDS", "validate", "Validation"]

PIXEL_LAYOUTS = ("frame-masks", "image-masks", "class-masks")
THRESHOLDS = tuple(round(0.05 * k, 2) for k in range(1, 20))
_KERNEL = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))


def _flag(prob: np.ndarray, t: float, min_area: int) -> bool:
    m = (prob >= t).astype(np.uint8)
    if not m.any():
        return False
    m = cv2.morphologyEx(m, cv2.MORPH_OPEN, _KERNEL)
    n, _, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    return bool(n > 1 and stats[1:, cv2.CC_STAT_AREA].max() >= min_area)


@dataclass
class _Acc:
    tp: np.ndarray
    fp: np.ndarray
    fn: np.ndarray
    img_tp: np.ndarray
    img_fp: np.ndarray
    img_pos: int = 0
    img_neg: int = 0
    pixel_items: int = 0

    @classmethod
    def new(cls) -> _Acc:
        z = np.zeros(len(THRESHOLDS))
        return cls(z.copy(), z.copy(), z.copy(), z.copy(), z.copy())

    def add(self, o: _Acc) -> None:
        for k in ("tp", "fp", "fn", "img_tp", "img_fp"):
            setattr(self, k, getattr(self, k) + getattr(o, k))
        self.img_pos += o.img_pos
        self.img_neg += o.img_neg
        self.pixel_items += o.pixel_items

    def at(self, k: int) -> dict[str, float | None]:
        tp, fp, fn = self.tp[k], self.fp[k], self.fn[k]
        out: dict[str, float | None] = {}
        if self.pixel_items:
            out["pixel_precision"] = None if tp + fp == 0 else float(tp / (tp + fp))
            out["pixel_recall"] = None if tp + fn == 0 else float(tp / (tp + fn))
            out["pixel_f1"] = None if 2 * tp + fp + fn == 0 else float(2 * tp / (2 * tp + fp + fn))
        if self.img_pos:
            out["image_tpr"] = float(self.img_tp[k] / self.img_pos)
        if self.img_neg:
            out["image_fpr"] = float(self.img_fp[k] / self.img_neg)
        out["images_positive"] = self.img_pos
        out["images_negative"] = self.img_neg
        return out


@dataclass
class Validation:
    temperature: dict[str, float]
    thresholds: dict[str, float]
    per_source: dict[str, dict[str, dict[str, float | None]]]
    pooled: dict[str, dict[str, float | None]]
    curves: dict[str, list[dict[str, float | None]]]
    source_curves: dict[str, dict[str, list[dict[str, float | None]]]] | None = None
    """Per source and class, the scores at every threshold of :data:`THRESHOLDS`."""


def fit_temperature(logits: list[np.ndarray], labels: list[np.ndarray],
                    grid: np.ndarray | None = None, decimals: int = 2) -> float:
    """Temperature scaling: the ``T`` of ``grid`` (default 0.5, 0.6, …, 4.0) minimising the mean
    log-loss of ``σ(z / T)`` over the logits ``z`` and their 0/1 ``labels``, rounded to
    ``decimals``; 1.0 without logits. Also the score calibration of the fire verifier."""
    if not logits:
        return 1.0
    z = np.concatenate(logits).astype(np.float64)
    y = np.concatenate(labels).astype(np.float64)
    best, best_t = np.inf, 1.0
    for t in np.arange(0.5, 4.01, 0.1) if grid is None else grid:
        s = z / t
        nll = float(np.mean(np.logaddexp(0, s) - y * s))
        if nll < best:
            best, best_t = nll, float(round(t, decimals))
    return best_t


def _balance(rows: list[dict[str, float | None]], j: int) -> tuple[float, int]:
    """Pixel F1 + Youden's J (image TPR − image FPR) of threshold ``j``; ties → lower ``j``."""
    r = rows[j]
    return ((r.get("pixel_f1") or 0.0) + (r.get("image_tpr") or 0.0)
            - (r.get("image_fpr") or 0.0), -j)


def validate(model_path, sources: list[SourceData], max_fpr: float = 1.0, min_area: int = 10,
             pixel_sample: int = 4000, seed: int = 0) -> Validation:
    """Calibrate, choose thresholds and score every validation source (module doc)."""
    seg = SegmentationModel(model_path)
    classes = seg.classes
    rng = np.random.default_rng(seed)
    logits_by: dict[str, list[np.ndarray]] = {c: [] for c in classes}
    labels_by: dict[str, list[np.ndarray]] = {c: [] for c in classes}
    raw: list[tuple[str, str, np.ndarray, np.ndarray]] = []  # source, layout, logits, target
    for src in sources:
        for it in src.items:
            lg = seg.logits(it.image)
            raw.append((src.name, src.layout, lg, it.target))
            h, w = it.image.shape[:2]
            for k, c in enumerate(classes):
                up = cv2.resize(lg[k], (w, h), interpolation=cv2.INTER_LINEAR)
                t = it.target[k]
                lab = (t == POS) | (t == NEG)
                if (t == POS).any():
                    idx = np.flatnonzero(lab)
                    idx = rng.choice(idx, min(pixel_sample, idx.size), replace=False)
                    logits_by[c].append(up.ravel()[idx])
                    labels_by[c].append(t.ravel()[idx] == POS)
    temperature = {c: fit_temperature(logits_by[c], labels_by[c]) for c in classes}
    acc: dict[str, dict[str, _Acc]] = {c: {} for c in classes}
    for name, layout, lg, target in raw:
        h, w = target.shape[1:]
        for k, c in enumerate(classes):
            t = target[k]
            if not (t != IGNORE).any():
                continue  # this class is not labelled in this item
            p = 1 / (1 + np.exp(-lg[k] / temperature[c]))
            p = cv2.resize(p.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
            a = acc[c].setdefault(name, _Acc.new())
            pos_px, neg_px = t == POS, t == NEG
            pixel = layout in PIXEL_LAYOUTS
            present = bool(pos_px.any() or (t == WEAK).any())
            negative = bool(neg_px.all())
            a.pixel_items += pixel
            a.img_pos += present
            a.img_neg += negative
            for j, thr in enumerate(THRESHOLDS):
                m = p >= thr
                if pixel:
                    a.tp[j] += np.count_nonzero(m & pos_px)
                    a.fp[j] += np.count_nonzero(m & neg_px)
                    a.fn[j] += np.count_nonzero(~m & pos_px)
                if present or negative:
                    f = _flag(p, thr, min_area)
                    if present:
                        a.img_tp[j] += f
                    else:
                        a.img_fp[j] += f
    thresholds: dict[str, float] = {}
    per_source: dict[str, dict[str, dict[str, float | None]]] = {}
    pooled: dict[str, dict[str, float | None]] = {}
    curves: dict[str, list[dict[str, float | None]]] = {}
    source_curves: dict[str, dict[str, list[dict[str, float | None]]]] = {}
    for c in classes:
        tot = _Acc.new()
        for a in acc[c].values():
            tot.add(a)
        rows = [tot.at(j) for j in range(len(THRESHOLDS))]
        curves[c] = [{"threshold": THRESHOLDS[j], **rows[j]} for j in range(len(THRESHOLDS))]
        ok = [j for j, r in enumerate(rows)
              if r.get("image_fpr") is None or r["image_fpr"] <= max_fpr]
        if rows:  # the best balance among the thresholds within max_fpr (else among all)
            j = max(ok or range(len(rows)), key=lambda j, rows=rows: _balance(rows, j))
        else:
            j = 9
        thresholds[c] = THRESHOLDS[j] if tot.pixel_items or tot.img_pos or tot.img_neg else 0.5
        pooled[c] = {"threshold": thresholds[c], **tot.at(j)}
        for name, a in sorted(acc[c].items()):
            per_source.setdefault(name, {})[c] = {"threshold": thresholds[c], **a.at(j)}
            source_curves.setdefault(name, {})[c] = [
                {"threshold": THRESHOLDS[i], **a.at(i)} for i in range(len(THRESHOLDS))]
    return Validation(temperature, thresholds, per_source, pooled, curves, source_curves)
