"""Training loop of the fire/smoke network: sampling, augmentation, losses, determinism.

**Sampling.** Each step draws ``batch`` items: first a *group* (sources are grouped by layout
kind: video masks, web masks, box sets, image-level folders, smoke sets), with fixed group
weights, then a source and an item uniformly. Synthetic sources are drawn only during the first
``pretrain_fraction`` of the steps (pre-training), never afterwards and never scored.

**Hard-negative mining.** Every item whose fire target is all ``NEG`` (the flame-free photos,
box-set frames without fire) keeps a *hardness*: an exponential moving average of its last
image-level loss (how strongly the network still calls it fire), starting at 1. When a source
with such items is drawn, with probability ``mine_fraction`` the item is drawn among its
negatives with probability ∝ hardness instead of uniformly — the sunsets and autumn leaves the
network still confuses with flames come back more often than the ones it has learned.

**Source draw** (``source_draw``): within a group, a source is drawn uniformly
(``"uniform"``, the default) or with probability ∝ √(its items) (``"sqrt"``): with uniform draws
a one-image source (``smoke-polygons/fesb/val``) is drawn as often as a 27-image one.

**Augmentation** (numpy/OpenCV, seeded per step): random scale ``scale_range``, random
``crop``×``crop`` window (padding marked unknown), horizontal flip, mild
brightness/contrast/saturation jitter (no hue change: colour is the evidence).

**Positive-centred crops** (``positive_crops``, 0 = off): for an item with pixel or weak
positives, with this probability the window is placed so that it contains one positive pixel,
drawn by first choosing a class present in the item, then one of its positive pixels (with
``positive_crops_max_share`` < 1, only classes whose positives cover at most that share of the
item count: small fires and plumes, not the large flames a random window holds anyway) — a plume
covering 0.5 % of a mountain-top camera's frame, or a 16-px fire, is otherwise inside a random
192-px window of a 384-px image only now and then.

**Loss** per class over the output grid (1/2 resolution), with the target values of
:mod:`firesight.train.data`:

- pixel: binary cross-entropy on ``POS``/``NEG`` pixels + soft Dice over the batch;
- image (multiple-instance): the pooled score = mean of the top-``k`` logits (k = 1 % of the
  region, ≥ 4) over the region that must contain the class (``POS``∪``WEAK``) is pushed up; over
  a crop whose labelled pixels are all ``NEG`` the pooled score of those pixels is pushed down —
  this is where flame-free look-alikes (sunsets, autumn leaves) teach what is *not* fire.

**Determinism.** ``torch.manual_seed``, ``torch.use_deterministic_algorithms(True)``, a fixed
thread count and one numpy generator seeded by (seed, step) for every random choice: the same
seed, data and thread count give the same weights.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np
import torch
from torch.nn import functional as F  # noqa: N812

from .data import IGNORE, NEG, POS, WEAK, SourceData
from .model import FireSmokeNet

__all__ = ["TrainConfig", "TrainResult", "train", "group_of", "seed_everything"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainConfig:
    steps: int = 4500
    batch: int = 12
    crop: int = 192
    lr: float = 3e-3
    weight_decay: float = 1e-4
    seed: int = 0
    threads: int = 1
    width: float = 1.0
    pretrain_fraction: float = 0.2
    mine_fraction: float = 0.5
    scale_range: tuple[float, float] = (0.5, 1.5)
    min_fill: float = 0.75
    """A scaled item whose long side is below this × ``crop`` is scaled to 0.9 × ``crop``
    instead (small images stay near the crop's size); lower values let ``scale_range`` shrink
    flames to distant-fire sizes, the rest of the crop padded and ignored."""
    positive_crops: float = 0.0
    positive_crops_max_share: float = 1.0
    source_draw: str = "uniform"
    image_loss_weight: float = 0.5
    dice_weight: float = 0.5
    group_weights: dict[str, float] = field(default_factory=lambda: {
        "video-masks": 0.20, "web-masks": 0.22, "boxes": 0.18, "image-level": 0.25,
        "smoke": 0.15})


@dataclass
class TrainResult:
    model: FireSmokeNet
    losses: list[float]
    seconds: float
    steps: int


def group_of(src: SourceData) -> str:
    """Sampling group of a source (see module doc)."""
    if src.synthetic:
        return "synthetic"
    if src.layout == "frame-masks":
        return "video-masks"
    if src.layout in ("class-masks",):
        return "web-masks"
    if src.layout == "class-folders":
        return "image-level"
    if src.layout in ("yolo-boxes", "yolo-yaml", "furg-xml"):
        return "boxes"
    if "smoke" in src.name.lower():
        return "smoke"
    return "web-masks"


def seed_everything(seed: int, threads: int) -> None:
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)


def _window_start(n: int, crop: int, rng: np.random.Generator, inside: float | None) -> int:
    """Start of a ``crop`` window along an axis of length ``n``; with ``inside`` (a coordinate
    on that axis) the window is drawn among those that contain it."""
    hi = max(0, n - crop)
    if inside is None:
        return int(rng.integers(0, hi + 1))
    c = min(max(int(inside), 0), n - 1)
    lo, top = max(0, c - crop + 1), min(hi, c)
    return int(rng.integers(lo, max(lo, top) + 1))


def _augment(img: np.ndarray, tgt: np.ndarray, crop: int, rng: np.random.Generator,
             scale_range: tuple[float, float] = (0.6, 1.4),
             centre: tuple[int, int] | None = None,
             min_fill: float = 0.75) -> tuple[np.ndarray, np.ndarray]:
    """Scaled, cropped, flipped and jittered copy of an item (module doc); ``centre`` = a
    (row, column) of the item the window must contain; ``min_fill``:
    :attr:`TrainConfig.min_fill`."""
    h, w = img.shape[:2]
    s = float(rng.uniform(*scale_range))
    if max(h, w) * s < crop * min_fill:  # small images (250 px folders): keep them near crop size
        s = crop * 0.9 / max(h, w)
    nh, nw = max(8, round(h * s)), max(8, round(w * s))
    img = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
    t = np.stack([cv2.resize(m, (nw, nh), interpolation=cv2.INTER_NEAREST) for m in tgt])
    out_i = np.zeros((crop, crop, 3), np.uint8)
    out_t = np.full((2, crop, crop), IGNORE, np.uint8)
    y0 = _window_start(nh, crop, rng, None if centre is None else (centre[0] + 0.5) * nh / h)
    x0 = _window_start(nw, crop, rng, None if centre is None else (centre[1] + 0.5) * nw / w)
    ch, cw = min(crop, nh), min(crop, nw)
    oy, ox = (crop - ch) // 2, (crop - cw) // 2
    out_i[oy:oy + ch, ox:ox + cw] = img[y0:y0 + ch, x0:x0 + cw]
    out_t[:, oy:oy + ch, ox:ox + cw] = t[:, y0:y0 + ch, x0:x0 + cw]
    if rng.random() < 0.5:
        out_i, out_t = out_i[:, ::-1], out_t[:, :, ::-1]
    f = out_i.astype(np.float32)
    f = f * float(rng.uniform(0.75, 1.25)) + float(rng.uniform(-20, 20))  # contrast, brightness
    grey = f.mean(axis=2, keepdims=True)
    f = grey + (f - grey) * float(rng.uniform(0.7, 1.3))  # saturation
    return np.clip(f, 0, 255).astype(np.uint8), np.ascontiguousarray(out_t)


def _half(t: np.ndarray) -> np.ndarray:
    """Target at the output's 1/2 resolution: POS wins over WEAK over IGNORE over NEG in a 2×2."""
    c, h, w = t.shape
    b = t[:, : h // 2 * 2, : w // 2 * 2].reshape(c, h // 2, 2, w // 2, 2)
    pos = (b == POS).any(axis=(2, 4))
    weak = (b == WEAK).any(axis=(2, 4))
    ign = (b == IGNORE).any(axis=(2, 4))
    out = np.full(pos.shape, NEG, np.uint8)
    out[ign] = IGNORE
    out[weak] = WEAK
    out[pos] = POS
    return out


def _topk_mean(logits: torch.Tensor, region: torch.Tensor) -> torch.Tensor:
    """Mean of the top-k logits inside ``region`` (k = 1 % of it, at least 4)."""
    n = int(region.sum())
    k = max(4, math.ceil(0.01 * n))
    vals = logits[region]
    k = min(k, vals.numel())
    return torch.topk(vals, k).values.mean()


def losses(logits: torch.Tensor, target: torch.Tensor, cfg: TrainConfig,
           negative_terms: dict[int, float] | None = None) -> torch.Tensor:
    """Pixel BCE + Dice + multiple-instance image loss (module doc); ``target`` N×2×h×w uint8.

    With ``negative_terms``, the fire image loss of every all-``NEG`` crop is stored there by
    batch index (the hardness of :class:`Sampler`'s mining).
    """
    t = target.long()
    total = logits.new_zeros(())
    for c in range(logits.shape[1]):
        lc, tc = logits[:, c], t[:, c]
        lab = (tc == POS) | (tc == NEG)
        if lab.any():
            y = (tc[lab] == POS).float()
            total = total + F.binary_cross_entropy_with_logits(lc[lab], y)
            if (tc == POS).any():
                p = torch.sigmoid(lc[lab])
                dice = 1 - (2 * (p * y).sum() + 1) / (p.sum() + y.sum() + 1)
                total = total + cfg.dice_weight * dice
        img_terms = []
        for n in range(lc.shape[0]):
            tn, ln = tc[n], lc[n]
            present = (tn == POS) | (tn == WEAK)
            if present.any():
                img_terms.append(F.softplus(-_topk_mean(ln, present)))
            elif (tn == NEG).any():
                # every labelled pixel is background (padding and unlabelled pixels are not
                # evidence either way): the crop's pooled score is pushed down
                term = F.softplus(_topk_mean(ln, tn == NEG))
                img_terms.append(term)
                if negative_terms is not None and c == 0:
                    negative_terms[n] = float(term.detach())
        if img_terms:
            total = total + cfg.image_loss_weight * torch.stack(img_terms).mean()
    return total


class Sampler:
    """Deterministic group → source → item sampler (module doc)."""

    def __init__(self, sources: list[SourceData], cfg: TrainConfig):
        self.cfg = cfg
        self.groups: dict[str, list[SourceData]] = {}
        for s in sources:
            if s.items:
                self.groups.setdefault(group_of(s), []).append(s)
        # hard-negative mining: per source, the indices of its fire-negative items and their
        # hardness (module doc)
        self.negatives: dict[str, np.ndarray] = {}
        self.hardness: dict[str, np.ndarray] = {}
        for group in self.groups.values():
            for s in group:
                neg = np.array([k for k, it in enumerate(s.items) if (it.target[0] == NEG).all()],
                               np.int64)
                if neg.size:
                    self.negatives[s.name] = neg
                    self.hardness[s.name] = np.ones(neg.size)
        # positive-centred crops: per item, per class, the flat indices of its positive pixels
        self.positives: dict[tuple[str, int], list[np.ndarray]] = {}
        if cfg.positive_crops > 0:
            for group in self.groups.values():
                for s in group:
                    for k, it in enumerate(s.items):
                        pos = [np.flatnonzero((c == POS) | (c == WEAK)) for c in it.target]
                        # at most ~4096 per class, evenly spread (memory: a whole-image weak
                        # label would otherwise store every pixel)
                        limit = cfg.positive_crops_max_share * it.target[0].size
                        pos = [p[:: -(-p.size // 4096)] for p in pos if 0 < p.size <= limit]
                        if pos:
                            self.positives[(s.name, k)] = pos
        self.last: list[tuple[str, int] | None] = []

    def _item(self, src: SourceData, rng: np.random.Generator) -> int:
        neg = self.negatives.get(src.name)
        if neg is not None and self.cfg.mine_fraction > 0 and rng.random() < self.cfg.mine_fraction:
            h = self.hardness[src.name]
            return int(neg[int(rng.choice(neg.size, p=h / h.sum()))])
        return int(rng.integers(len(src.items)))

    def _source(self, group: list[SourceData], rng: np.random.Generator) -> SourceData:
        if self.cfg.source_draw == "sqrt" and len(group) > 1:
            w = np.sqrt([len(s.items) for s in group])
            return group[int(rng.choice(len(group), p=w / w.sum()))]
        return group[int(rng.integers(len(group)))]

    def _centre(self, src: SourceData, k: int, rng: np.random.Generator
                ) -> tuple[int, int] | None:
        pos = self.positives.get((src.name, k))
        if not pos or rng.random() >= self.cfg.positive_crops:
            return None
        flat = pos[int(rng.integers(len(pos)))]
        i = int(flat[int(rng.integers(flat.size))])
        w = src.items[k].target.shape[2]
        return i // w, i % w

    def update(self, terms: dict[int, float], decay: float = 0.5) -> None:
        """Feed back the image losses of the last batch's negative crops (mining hardness)."""
        for n, v in terms.items():
            ref = self.last[n] if n < len(self.last) else None
            if ref is None:
                continue
            name, k = ref
            neg = self.negatives[name]
            j = int(np.searchsorted(neg, k))
            if j < neg.size and neg[j] == k:
                h = self.hardness[name]
                h[j] = decay * h[j] + (1 - decay) * max(v, 1e-3)

    def weights(self, step: int) -> dict[str, float]:
        w = {g: self.cfg.group_weights.get(g, 0.1) for g in self.groups if g != "synthetic"}
        if "synthetic" in self.groups and step < self.cfg.pretrain_fraction * self.cfg.steps:
            w["synthetic"] = 0.3
        if not w:
            w = {g: 1.0 for g in self.groups}
        tot = sum(w.values())
        return {g: v / tot for g, v in w.items()}

    def batch(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng([self.cfg.seed, step])
        w = self.weights(step)
        names = sorted(w)
        p = np.array([w[g] for g in names])
        imgs, tgts = [], []
        self.last = []
        for _ in range(self.cfg.batch):
            g = names[int(rng.choice(len(names), p=p))]
            src = self._source(self.groups[g], rng)
            k = self._item(src, rng)
            it = src.items[k]
            self.last.append((src.name, k) if src.name in self.negatives else None)
            centre = self._centre(src, k, rng)
            i, t = _augment(it.image, it.target, self.cfg.crop, rng, self.cfg.scale_range,
                            centre, self.cfg.min_fill)
            imgs.append(i)
            tgts.append(_half(t))
        x = np.stack(imgs).transpose(0, 3, 1, 2).astype(np.float32) / 255.0
        return x, np.stack(tgts)


def train(sources: list[SourceData], cfg: TrainConfig,
          progress: Callable[[int, float, float], None] | None = None) -> TrainResult:
    """Train a :class:`FireSmokeNet` on ``sources`` for ``cfg.steps`` steps (AdamW, one-cycle
    cosine schedule); ``progress(step, loss, seconds)`` every 25 steps."""
    seed_everything(cfg.seed, cfg.threads)
    model = FireSmokeNet(cfg.width)
    sampler = Sampler(sources, cfg)
    if not sampler.groups:
        from ..errors import InputError

        raise InputError("training data", "no usable training items")
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=cfg.steps,
                                                pct_start=0.1)
    model.train()
    out: list[float] = []
    t0 = time.perf_counter()
    for step in range(cfg.steps):
        x, t = sampler.batch(step)
        logits = model(torch.from_numpy(x))
        terms: dict[int, float] = {}
        loss = losses(logits, torch.from_numpy(t), cfg, terms)
        sampler.update(terms)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        out.append(float(loss.detach()))
        if progress is not None and (step % 25 == 0 or step == cfg.steps - 1):
            progress(step, float(np.mean(out[-25:])), time.perf_counter() - t0)
    model.eval()
    return TrainResult(model, out, time.perf_counter() - t0, cfg.steps)
