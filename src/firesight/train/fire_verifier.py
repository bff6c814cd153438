"""Training of the fire candidate verifier of method ``learned`` (train time only; scikit-learn).

**Candidates** (:func:`collect`): each image of a source (stored with the long side ≤ 640 px
by default,
as the detector's validation reads it; video frames every ``frame_step``-th) goes through the
network file; its fire candidate mask ``p ≥`` the *candidate threshold* (default
:data:`CANDIDATE_THRESHOLD`, below the network's own fire threshold: faint and small flames
become candidates and the trees, not the network's threshold, decide), opened as the shared
tail opens it, splits into pieces (:func:`firesight.learned.verifier.candidate_pieces`), and
pieces of at least ``[blobs] min_area`` pixels get their features. The *network alone* — its
mask at its own threshold, opened, pieces ≥ ``min_area`` — is recorded per item too: the
reference the threshold rule compares with. A *two-scale* verifier (``second_side``) adds the
network's probability over each piece from a second run at that long side
(:data:`firesight.learned.verifier.SECOND`). A piece is labelled by the
source's fire target (:mod:`firesight.train.data`):

- *fire* (1) when ≥ 30 % of its pixels are fire (pixel masks) or inside a fire box / polygon;
  on an image labelled fire as a whole (class folders) only its most probable piece is fire
  (the others may be look-alikes in the same photo: no label);
- *not fire* (0) when ≥ 99 % of its pixels are labelled background (flame-free images,
  outside every box, outside the masks);
- else no label (unknown pixels, pieces that straddle a label's edge).

**Protocol** (:func:`train`): the trees are fitted on the candidates of the training sources
only — the detector's training sources, never its validation sources. The threshold is chosen
on the validation sources' candidates (:func:`choose_threshold`): the highest threshold at which
every validation source with fire keeps ≥ ``keep`` × the labelled fire pixels and ≥ ``keep`` ×
the share of its images / frames with a fire detection that the network alone has. The score's
temperature (:func:`fit_temperature`) is fitted on the labelled validation pieces too. The
per-source scores of the card are at that threshold on those same validation sources (the
threshold was chosen on them; the trees never saw them).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Config
from ..learned.runtime import SegmentationModel
from ..learned.scene import SceneEncoder, SceneProjection
from ..learned.verifier import FEATURES, candidate_features, candidate_pieces, has_core
from ..methods.learned import NetworkPass, second_scale
from ..pipeline.morphology import opening
from .data import load_sources
from .validate import fit_temperature as _fit_logit_temperature

__all__ = ["PieceData", "collect", "choose_threshold", "source_scores", "fit_temperature",
           "fit_scene_projection", "meets_rule", "GRID", "HYPER"]

HYPER = {"max_iter": 300, "learning_rate": 0.05, "max_leaf_nodes": 15,
         "l2_regularization": 1.0}
"""scikit-learn ``HistGradientBoostingClassifier`` settings (no early stopping: deterministic)."""

VIDEO_LAYOUTS = frozenset({"frame-masks", "furg-xml"})
"""Training layouts whose items are video frames (method ``learned`` runs a video's frames
after the first once each; every other layout is read as stills, as the harness reads it)."""

GRID = tuple(round(0.05 * k, 2) for k in range(1, 20))
"""Thresholds tried by :func:`choose_threshold` (0.05 … 0.95)."""

TEMPERATURES = np.exp(np.linspace(np.log(0.25), np.log(8.0), 121))
"""Temperatures tried by :func:`fit_temperature` (log-spaced, 0.25 … 8)."""

POSITIVE_SHARE, NEGATIVE_SHARE = 0.3, 0.99

CANDIDATE_THRESHOLD = 0.3
"""Default calibrated fire probability of a candidate pixel (the network's own threshold is
0.5): chosen on the validation sources (docs/learned.md, "Candidates below the network's
threshold")."""


@dataclass
class PieceData:
    """Every labelled-or-not candidate piece of the sources read, row-aligned arrays."""

    x: list[np.ndarray] = field(default_factory=list)
    label: list[int] = field(default_factory=list)  # 1 fire, 0 not fire, -1 no label
    area: list[int] = field(default_factory=list)
    fire_px: list[int] = field(default_factory=list)  # labelled fire pixels kept with it
    source: list[str] = field(default_factory=list)
    item: list[int] = field(default_factory=list)  # index into items
    items: list[tuple[str, str, int]] = field(default_factory=list)  # (source, name, image label)
    network_found: list[bool] = field(default_factory=list)  # per item: the network alone
    network_fire_px: list[int] = field(default_factory=list)  # … and its fire pixels
    scene: list[np.ndarray] = field(default_factory=list)  # per piece: its image's scene vector

    def scene_array(self) -> np.ndarray:
        """The pieces' scene vectors (n × DIMS; empty without a scene encoder)."""
        return np.vstack(self.scene) if self.scene else np.zeros((len(self.label), 0),
                                                                  np.float32)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        x = np.vstack(self.x) if self.x else np.zeros((0, len(FEATURES)), np.float32)
        # (with no piece at all the width does not matter: nothing is fitted or predicted)
        return (x, np.asarray(self.label, int), np.asarray(self.area, float),
                np.asarray(self.source), np.asarray(self.item, int))


def _image_label(fire: np.ndarray) -> int:
    """1 = fire somewhere, 0 = no fire anywhere, -1 = unknown."""
    if np.any((fire == 1) | (fire == 2)):
        return 1
    return 0 if np.all(fire == 0) else -1


def _pieces(p: np.ndarray, threshold: float, cfg: Config
            ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """``(n, labels, stats, big)``: the opened mask ``p ≥ threshold`` in pieces, and the indices
    (0-based, into rows 1 …) of those of at least ``[blobs] min_area`` px."""
    cand = opening(p >= threshold, cfg.opening.size, cfg.opening.shape)  # type: ignore[arg-type]
    n, labels, stats = candidate_pieces(cand)
    return n, labels, stats, np.flatnonzero(stats[1:, 4] >= cfg.blobs.min_area)


def collect(root: Path, model: SegmentationModel, include: Sequence[str],
            config: Config | None = None, frame_step: int = 3,
            split_events: Sequence[str] = (), exclude: Sequence[str] = (),
            progress: bool = True, candidate_threshold: float = CANDIDATE_THRESHOLD,
            second_side: int = 0, max_side: int = 640, still_side: int = 0,
            still_combine: str = "mean", scene: SceneEncoder | None = None) -> PieceData:
    """The candidate pieces (at ``candidate_threshold``) of the sources matching ``include`` and
    not ``exclude``, and what the network alone (at its own threshold) finds (module
    docstring). ``second_side`` > 0: the features of a two-scale verifier (:data:`SECOND`, the
    network's map on the image shrunk to that long side; the runtime's
    :func:`firesight.methods.learned.second_scale`). Images are read with the long side at
    most ``max_side`` px (0 = at their own size, as the harness reads them). ``still_side`` >
    0: the images of still sources (every layout but video frames, :data:`VIDEO_LAYOUTS`) get
    the map method ``learned`` gives a still with ``[learned] still_second_side`` = that side
    (the two runs combined by ``still_combine``); video frames get one run, as after a video's
    first frame."""
    cfg = config or Config()
    th = model.info.thresholds["fire"]
    still = NetworkPass(model, ("fire",), second_combine=still_combine,
                        still_second_side=still_side)
    out = PieceData()
    t0 = time.perf_counter()
    for src in load_sources(root, list(include), list(exclude), max_side=max_side or 1 << 30,
                            frame_step=frame_step, split_events=list(split_events)):
        for it in src.items:
            fire = it.target[0]
            is_fire = ((fire == 1) | (fire == 2)).ravel()
            p = still.run(it.image, src.layout not in VIDEO_LAYOUTS).maps["fire"]
            n, labels, stats, big = _pieces(p, candidate_threshold, cfg)
            if th != candidate_threshold:
                rn, rlabels, _, rbig = _pieces(p, th, cfg)
            else:
                rn, rlabels, rbig = n, labels, big
            k = len(out.items)
            img_label = _image_label(fire)
            out.items.append((src.name, it.name, img_label))
            out.network_found.append(bool(rbig.size))
            out.network_fire_px.append(
                int(np.bincount(rlabels.ravel(), is_fire, rn)[1:][rbig].sum()) if rn > 1 else 0)
            if big.size == 0:
                continue
            p2 = second_scale(model, it.image, p, second_side) if second_side else None
            x = candidate_features(it.image, p, labels, stats, p2)
            v = scene.encode(it.image) if scene is not None else None
            area = stats[1:, 4]
            pos = np.bincount(labels.ravel(), is_fire, n)[1:]
            # a kept piece holding ≥ min_area pixels of the network's own mask is cut to them
            # (FireVerifier.keep's core): its fire pixels are those
            core = (rlabels > 0).ravel()
            cut = has_core(labels.ravel()[core], n, cfg.blobs.min_area)[1:]
            fire_px = np.where(cut, np.bincount(labels.ravel(), is_fire & core, n)[1:], pos)
            neg = np.bincount(labels.ravel(), (fire == 0).ravel(), n)[1:]
            lab = np.full(n - 1, -1)
            if np.all(fire == 2):  # a whole image labelled fire: its most probable piece
                lab[big[np.argmax(x[big, 0])]] = 1
            else:
                lab[pos >= POSITIVE_SHARE * area] = 1
                lab[neg >= NEGATIVE_SHARE * area] = 0
            for j in big:
                out.x.append(x[j])
                out.label.append(int(lab[j]))
                out.area.append(int(area[j]))
                out.fire_px.append(int(fire_px[j]))
                out.source.append(src.name)
                out.item.append(k)
                if v is not None:
                    out.scene.append(v)
        if progress:  # the trainer's progress line (like the detector's), on stdout
            print(f"[fire-verifier] candidates of {src.name}: {len(src.items)} items, "
                  f"{len(out.label)} pieces so far ({time.perf_counter() - t0:.0f} s)",
                  flush=True)
    return out


def source_scores(data: PieceData, prob: np.ndarray, threshold: float | None
                  ) -> dict[str, dict[str, Any]]:
    """Per source, with the pieces of ``P ≥ threshold`` kept (``None``: every candidate kept,
    no verifier): fire-piece area kept (of the candidates'), labelled fire pixels covered
    relative to the network alone (``fire_px_vs_network``), share of fire items with a kept
    piece (found), share of fire-free items with one (flagged), not-fire pieces kept; and the
    network alone's found / flagged (at its own threshold)."""
    x, y, area, src, item = data.arrays()
    fire_px = np.asarray(data.fire_px, float)
    kept = np.ones(len(y), bool) if threshold is None else prob >= threshold
    out: dict[str, dict[str, Any]] = {}
    labels = np.array([lab for _, _, lab in data.items], int)
    srcs = np.array([s for s, _, _ in data.items])
    net_found = np.asarray(data.network_found, bool)
    net_px = np.asarray(data.network_fire_px, float)
    has = np.zeros(len(data.items), bool)
    np.logical_or.at(has, item[kept], True)
    for s in sorted(set(srcs)):
        m = src == s
        pos, neg = m & (y == 1), m & (y == 0)
        mi = srcs == s
        fire_items, free_items = mi & (labels == 1), mi & (labels == 0)
        ref_px = net_px[mi].sum()
        out[s] = {
            "fire_area_kept": (float(area[pos & kept].sum() / area[pos].sum())
                               if pos.any() else None),
            "fire_px_vs_network": (float(fire_px[m & kept].sum() / ref_px)
                                   if ref_px > 0 else None),
            "not_fire_pieces_kept": (float((neg & kept).sum() / neg.sum())
                                     if neg.any() else None),
            "found": float(has[fire_items].mean()) if fire_items.any() else None,
            "flagged": float(has[free_items].mean()) if free_items.any() else None,
            "network_found": (float(net_found[fire_items].mean())
                              if fire_items.any() else None),
            "network_flagged": (float(net_found[free_items].mean())
                                if free_items.any() else None),
            "fire_items": int(fire_items.sum()), "fire_free_items": int(free_items.sum()),
        }
    return out


def choose_threshold(data: PieceData, prob: np.ndarray, keep: float = 0.95
                     ) -> tuple[float, dict[str, dict[str, Any]]]:
    """The highest :data:`GRID` threshold at which every source with fire keeps ≥ ``keep`` ×
    the labelled fire pixels the network alone covers and finds ≥ ``keep`` × the network
    alone's found share (module docstring, :func:`meets_rule`); ``(GRID[0], scores)`` when
    none does (the trainer then warns)."""
    best = GRID[0]
    for t in GRID:
        if meets_rule(source_scores(data, prob, t), keep):
            best = t
    return best, source_scores(data, prob, best)


def meets_rule(scores: dict[str, dict[str, Any]], keep: float) -> bool:
    """Whether every source of ``scores`` (:func:`source_scores`) keeps ≥ ``keep`` × the
    labelled fire pixels and the found share of the network alone (:func:`choose_threshold`'s
    rule)."""
    return all((v["fire_px_vs_network"] is None or v["fire_px_vs_network"] >= keep)
               and (v["found"] is None or not v["network_found"]
                    or v["found"] >= keep * v["network_found"])
               for v in scores.values())


def fit_temperature(prob: np.ndarray, label: np.ndarray) -> float:
    """The temperature ``T`` minimising the log-loss of ``σ(logit(prob) / T)`` on the labelled
    pieces (``label`` 1/0; others ignored), on a log grid 0.25 … 8
    (:func:`firesight.train.validate.fit_temperature`, the network's temperature scaling);
    1.0 without both classes."""
    m = label >= 0
    if len(set(label[m])) < 2:
        return 1.0
    q = np.clip(prob[m], 1e-12, 1 - 1e-12)
    return _fit_logit_temperature([np.log(q / (1 - q))], [label[m] == 1], TEMPERATURES, 4)


def fit_scene_projection(vectors: np.ndarray, k: int, encoder: str = "",
                         encoder_sha256: str = "") -> SceneProjection:
    """The first ``k`` principal components of the training pieces' scene vectors (each piece
    counts once, so an image weighs as many pieces as it has; full SVD: deterministic up to
    sign, the sign fixed so each component's largest coefficient is positive)."""
    v = np.asarray(vectors, np.float64)
    if len(v) <= k:
        raise ValueError(f"{len(v)} scene vectors for {k} components")
    mean = v.mean(0)
    _, _, vt = np.linalg.svd(v - mean, full_matrices=False)
    comps = vt[:k]
    comps *= np.sign(comps[np.arange(k), np.abs(comps).argmax(1)])[:, None]
    return SceneProjection(mean, comps, encoder, encoder_sha256)
