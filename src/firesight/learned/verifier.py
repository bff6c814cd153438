"""The fire candidate verifier of method ``learned``: gradient-boosted trees on each candidate
piece of the network's fire mask (NumPy at run time; ``firesight train fire-verifier`` fits it).

Not in the thesis. The segmentation network sees 192-px crops, so it cannot weigh the scene a
flame-coloured piece sits in (a lamp in a room, the sun over a sea). Per frame, with the fire
candidate mask ``p ≥ threshold``:

1. the mask is opened as the shared tail opens it (``[opening]``: opening is idempotent, so the
   tail's own opening afterwards changes nothing) and split into 8-connected pieces;
2. each piece gets the :data:`FEATURES` (:func:`candidate_features`: ``np.bincount`` over the
   pieces' own pixels and rings, no per-pixel loop) — the network's probability inside it, its
   size and shape, its colour (CIE Lab, HSV, RGB differences), the colour and texture of a
   ring around it, and the whole frame's colour, brightness, texture (on a ≤ 160-px copy) and
   probability statistics;
3. the trees (:class:`~firesight.ir.verifier.TreeEnsemble`, the format of ``ir-learned``'s
   verifier) give P(fire) per piece; pieces below the verifier's threshold (chosen on
   validation sources, written in the model file and its card) leave the candidate mask; a
   kept piece's P, calibrated by a temperature fitted on the validation pieces, becomes the
   score of the detection it is part of (:meth:`FireVerifier.keep`).

The model file (JSON, :data:`MODEL_FORMAT`) names the network file it was trained on (its
sha256): its features include that network's probabilities, so another network needs another
verifier (:meth:`FireVerifier.check_network`).

A verifier with *scene features* (:attr:`FireVerifier.scene`; the shipped still verifier
:data:`STILLS_VERIFIER`) also reads, for every piece, the principal components of the whole
frame's scene vector from the ImageNet encoder of :mod:`firesight.learned.scene` (run once a
frame with pieces): whether the photo is a lit room, a dusk sky or a forest.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..errors import InputError
from ..ir.verifier import TreeEnsemble, read_model_json
from .scene import SceneEncoder, SceneProjection, load_scene_encoder

__all__ = ["FEATURES", "SECOND", "SECOND_ABOVE", "MODEL_FORMAT", "DEFAULT_VERIFIER",
           "STILLS_VERIFIER",
           "FireVerifier", "candidate_features", "candidate_pieces", "has_core",
           "load_fire_verifier", "file_sha256"]

MODEL_FORMAT = "firesight-fire-verifier-1"
DEFAULT_VERIFIER = "fire_verifier.json"
"""File name of the shipped verifier in the ``firesight.learned`` package data."""
STILLS_VERIFIER = "fire_verifier_stills.json"
"""File name of the shipped still-image verifier (with scene features; ``[learned]
still_fire_verifier``) in the ``firesight.learned`` package data."""

RING = 7
"""Width (px) of the ring around a piece whose colour and texture are its context."""

PIECE = ("p_max", "p_mean", "log_area_fraction", "aspect", "fill", "compactness",
         "L_mean", "L_std", "a_mean", "b_mean", "a_std", "b_std",
         "S_mean", "V_saturated", "H_mean", "H_std", "R_minus_G", "G_minus_B",
         "ring_L", "ring_a", "ring_b", "L_contrast", "gradient", "ring_gradient",
         "centre_y", "centre_x", "pieces")
FRAME = ("frame_L_mean", "frame_L_std", "frame_a_mean", "frame_b_mean", "frame_S_mean",
         "frame_p03", "frame_p_max", "frame_gradient", "frame_V_saturated")
FEATURES: tuple[str, ...] = PIECE + FRAME
"""Feature names, in column order (:func:`candidate_features`)."""

SECOND: tuple[str, ...] = ("scale2_p_max", "scale2_p_mean")
"""The two features a *two-scale* verifier adds after :data:`FEATURES`: the network's fire
probability over the piece from a second run on the frame shrunk to the verifier's
``second_side`` (:attr:`FireVerifier.second_side`; frames not above :data:`SECOND_ABOVE` ×
that side: the frame's own map).
A look-alike the network calls fire at the frame's scale but not at its training scale is
unlikely to be a flame (docs/learned.md, "A two-scale verifier")."""

SECOND_ABOVE = 1.25
"""A frame gets the second run only when its long side is above this × the second side; a
smaller one uses its own map as the second (a 400×256 frame shrunk to 384 px gives nearly its
own map, at the cost of a second full run)."""


def pieces_box(stats: np.ndarray) -> tuple[int, int, int, int]:
    """``(y0, y1, x0, x1)``: the box holding every piece of ``stats`` (rows 1 …)."""
    st = stats[1:]
    return (int(st[:, cv2.CC_STAT_TOP].min()),
            int((st[:, cv2.CC_STAT_TOP] + st[:, cv2.CC_STAT_HEIGHT]).max()),
            int(st[:, cv2.CC_STAT_LEFT].min()),
            int((st[:, cv2.CC_STAT_LEFT] + st[:, cv2.CC_STAT_WIDTH]).max()))


def candidate_pieces(candidate: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """``(n, labels, stats)`` of the 8-connected pieces of a bool mask (OpenCV stats rows in
    frame coordinates; row 0 = background). Only the box around the mask's pixels is labelled
    (the rest of ``labels`` is 0), so a frame with a few small pieces costs little."""
    rows = np.flatnonzero(candidate.any(axis=1))
    if rows.size == 0:
        return 1, np.zeros(candidate.shape, np.int32), np.zeros((1, 5), np.int32)
    cols = np.flatnonzero(candidate[rows[0]:rows[-1] + 1].any(axis=0))
    y0, y1, x0, x1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    n, lab, stats, _ = cv2.connectedComponentsWithStats(
        np.ascontiguousarray(candidate[y0:y1, x0:x1] != 0, dtype=np.uint8), 8, cv2.CV_32S)
    labels = np.zeros(candidate.shape, np.int32)
    labels[y0:y1, x0:x1] = lab
    stats[:, cv2.CC_STAT_LEFT] += x0
    stats[:, cv2.CC_STAT_TOP] += y0
    return n, labels, stats


WORK_SIDE = 320
"""The piece features are computed on the frame subsampled to at most this long side."""

FRAME_SIDE = 160
"""The frame features are computed on every f-th pixel of every f-th row, f the smallest step
that brings the long side to at most this many pixels."""


def _frame_features(rgb: np.ndarray, p: np.ndarray) -> list[float]:
    """:data:`FRAME` of the whole frame (colour, texture and probability on its ≤ 160-px
    subsample)."""
    h, w = p.shape
    f = max(1, int(np.ceil(max(h, w) / FRAME_SIDE)))
    small = np.ascontiguousarray(rgb[::f, ::f])
    ps = p[::f, ::f]
    lab = cv2.cvtColor(small, cv2.COLOR_RGB2LAB).astype(np.float32)
    hsv = cv2.cvtColor(small, cv2.COLOR_RGB2HSV)
    grey = lab[..., 0]
    gm = cv2.magnitude(cv2.Sobel(grey, cv2.CV_32F, 1, 0), cv2.Sobel(grey, cv2.CV_32F, 0, 1))
    return [float(grey.mean()), float(grey.std()), float(lab[..., 1].mean()),
            float(lab[..., 2].mean()), float(hsv[..., 1].mean()),
            float(np.count_nonzero(ps >= 0.3)) / ps.size, float(ps.max()), float(gm.mean()),
            float(np.count_nonzero(hsv[..., 2] >= 250)) / hsv[..., 2].size]


def work_step(h: int, w: int) -> int:
    """The pixel step of the piece features: the smallest step that brings the frame's long side
    to at most :data:`WORK_SIDE` px (1 for small frames)."""
    return max(1, -(-max(h, w) // WORK_SIDE))


def candidate_features(rgb: np.ndarray, p: np.ndarray, labels: np.ndarray, stats: np.ndarray,
                       p2: np.ndarray | None = None) -> np.ndarray:
    """The :data:`FEATURES` of pieces ``1 … n-1`` of ``labels`` (float32 (n-1) × F); with
    ``p2`` (the second scale's probability map, the frame's shape), :data:`SECOND` after them.

    ``rgb`` uint8 H×W×3, ``p`` the calibrated fire probability (float H×W), ``labels`` /
    ``stats`` from :func:`candidate_pieces`. The piece and ring features are computed on every
    :func:`work_step`-th pixel of every step-th row (the frame at ≤ 320 px: a 640×360 frame and
    its half-size copy give nearly the same values, and the cost does not grow with the frame),
    in the box that holds every piece and its ring (``np.bincount`` over the piece and ring
    pixels only); size and box shape come from ``stats`` at full resolution; the frame features
    on the frame's ≤ 160-px subsample. A piece with no sampled pixel gets zero colour features
    (:meth:`FireVerifier.keep` declines such pieces).
    """
    n = stats.shape[0]
    h, w = p.shape
    if n <= 1:
        return np.zeros((0, len(FEATURES) + (0 if p2 is None else len(SECOND))), np.float32)
    k = work_step(h, w)
    hs, ws = -(-h // k), -(-w // k)
    by0, by1, bx0, bx1 = pieces_box(stats)
    y0, x0 = max(0, by0 // k - RING), max(0, bx0 // k - RING)
    y1, x1 = min(hs, -(-by1 // k) + RING), min(ws, -(-bx1 // k) + RING)
    rows, cols_ = slice(y0 * k, y1 * k, k), slice(x0 * k, x1 * k, k)
    lb = np.ascontiguousarray(labels[rows, cols_])
    crop = np.ascontiguousarray(rgb[rows, cols_])
    lab = cv2.cvtColor(crop, cv2.COLOR_RGB2LAB).astype(np.float32)
    grey = lab[..., 0]
    gm = cv2.magnitude(cv2.Sobel(grey, cv2.CV_32F, 1, 0), cv2.Sobel(grey, cv2.CV_32F, 0, 1))
    inside = lb > 0
    pix = lb[inside]
    area = np.bincount(pix, minlength=n).astype(np.float64)  # sampled pixels

    def mean(v: np.ndarray) -> np.ndarray:
        return np.bincount(pix, v, n) / np.maximum(area, 1)

    def std(v: np.ndarray, m: np.ndarray) -> np.ndarray:
        return np.sqrt(np.maximum(mean(v * v) - m * m, 0))

    def max_mean(q: np.ndarray) -> list[np.ndarray]:
        v = q[rows, cols_][inside].astype(np.float64)
        top = np.zeros(n)
        np.maximum.at(top, pix, v)
        return [top, mean(v)]

    cols_in = crop[inside]
    hsv = (cv2.cvtColor(cols_in[:, None, :], cv2.COLOR_RGB2HSV)[:, 0].astype(np.float64)
           if len(cols_in) else np.zeros((0, 3)))
    L, a, b = (lab[..., i][inside].astype(np.float64) for i in range(3))
    rgbf = cols_in.astype(np.float64)
    # boundary pixels (the piece minus its 3×3 erosion) as the perimeter
    eroded = cv2.erode(inside.astype(np.uint8), np.ones((3, 3), np.uint8),
                       borderType=cv2.BORDER_CONSTANT, borderValue=0)
    boundary = np.bincount(lb[inside & (eroded == 0)], minlength=n).astype(np.float64)
    # the ring: pixels within RING px of a piece and in none (a ring pixel shared by two pieces
    # goes to the larger label)
    grown = cv2.dilate(lb.astype(np.float32), np.ones((2 * RING + 1, 2 * RING + 1),
                                                      np.uint8)).astype(np.int32)
    ring = (lb == 0) & (grown > 0)
    rl = grown[ring]
    rcount = np.maximum(np.bincount(rl, minlength=n).astype(np.float64), 1)

    def ring_mean(v: np.ndarray) -> np.ndarray:
        return np.bincount(rl, v[ring].astype(np.float64), n) / rcount

    Lm, am, bm, Hm = mean(L), mean(a), mean(b), mean(hsv[:, 0])
    yy, xx = np.nonzero(inside)
    full = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    bw = stats[:, cv2.CC_STAT_WIDTH].astype(np.float64)
    bh = stats[:, cv2.CC_STAT_HEIGHT].astype(np.float64)
    ring_L = ring_mean(lab[..., 0])
    pieces = float(np.count_nonzero(full[1:] >= 10))
    cols = [*max_mean(p), np.log(np.maximum(full, 1) / (h * w)), bw / np.maximum(bh, 1),
            full / np.maximum(bw * bh, 1), boundary ** 2 / (4 * np.pi * np.maximum(area, 1)),
            Lm, std(L, Lm), am, bm, std(a, am), std(b, bm),
            mean(hsv[:, 1]), mean((hsv[:, 2] >= 250).astype(np.float64)), Hm,
            std(hsv[:, 0], Hm), mean(rgbf[:, 0] - rgbf[:, 1]), mean(rgbf[:, 1] - rgbf[:, 2]),
            ring_L, ring_mean(lab[..., 1]), ring_mean(lab[..., 2]), Lm - ring_L,
            mean(gm[inside].astype(np.float64)), ring_mean(gm),
            (mean(yy.astype(np.float64)) + y0) / hs, (mean(xx.astype(np.float64)) + x0) / ws,
            np.full(n, pieces)]
    cols += [np.full(n, v) for v in _frame_features(rgb, p)]
    if p2 is not None:
        cols += max_mean(p2)
    return np.column_stack(cols)[1:].astype(np.float32)


def has_core(core_labels: np.ndarray, n: int, core_min: int = 1) -> np.ndarray:
    """Which of pieces ``0 … n-1`` hold at least ``core_min`` (≥ 1) core pixels, from the piece
    labels of the core pixels (the rule of :meth:`FireVerifier.keep`'s cut, shared with the
    verifier's trainer)."""
    return np.bincount(core_labels.ravel(), minlength=n) >= max(1, core_min)


def sampled(labels: np.ndarray, n: int) -> np.ndarray:
    """Which of pieces ``1 … n-1`` have a pixel on the :func:`work_step` grid."""
    k = work_step(*labels.shape)
    return np.bincount(labels[::k, ::k].ravel(), minlength=n)[1:n] > 0


def file_sha256(path: str | Path) -> str:
    """The sha256 of a file, read once per (path, modification time, size) in a process: every
    detector a harness run makes checks its network against its verifier."""
    p = Path(path).resolve()
    st = p.stat()
    return _sha256(str(p), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=16)
def _sha256(path: str, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@dataclass(frozen=True, eq=False)
class FireVerifier:
    """A loaded verifier file (module docstring)."""

    trees: TreeEnsemble
    features: tuple[str, ...]
    threshold: float
    network_sha256: str
    meta: dict[str, Any]
    path: str = ""
    temperature: float = 1.0
    """Calibration of the score: ``σ(margin / T)``, ``T`` fitted on validation pieces (the
    threshold applies to the uncalibrated ``σ(margin)``; the order is the same)."""
    candidate_threshold: float | None = None
    """The network's calibrated fire probability a candidate pixel needs — the one the trees
    were trained at (``None``, files before it was recorded: the network's own threshold)."""
    second_side: int = 0
    """A two-scale verifier (its features end with :data:`SECOND`): the long side (px) of the
    second network run its last two features come from; 0 = one scale."""
    scene: SceneProjection | None = None
    """A verifier with scene features (its features end with ``scene_00 …``): the projection of
    the frame's scene vector (:mod:`firesight.learned.scene`) the trees read next to each
    piece's own features; ``None`` = none."""

    @functools.cached_property
    def scene_encoder(self) -> SceneEncoder:
        """The encoder of a verifier with scene features, opened and checked against the one it
        was trained with (its sha256) on first use only: an error names the verifier."""
        assert self.scene is not None
        enc = load_scene_encoder(self.scene.encoder)
        if self.scene.encoder_sha256 and file_sha256(enc.path) != self.scene.encoder_sha256:
            raise InputError(f"fire verifier {self.path or DEFAULT_VERIFIER}",
                             f"its scene features come from the encoder with sha256 "
                             f"{self.scene.encoder_sha256[:12]}…, not from {enc.path}; "
                             "retrain it with `firesight train fire-verifier --scene …`")
        return enc

    def scene_columns(self, rgb: np.ndarray, n: int) -> np.ndarray:
        """The scene features of a frame (a verifier with scene features), repeated for its
        ``n`` pieces (n × k). The encoder runs once per call."""
        assert self.scene is not None
        return np.repeat(self.scene.project(self.scene_encoder.encode(rgb))[None], n, 0)

    def check_network(self, network_path: str | Path) -> None:
        """Refuse a network file other than the one this verifier was trained on."""
        got = file_sha256(network_path)
        if got != self.network_sha256:
            raise InputError(
                f"fire verifier {self.path or DEFAULT_VERIFIER}",
                f"trained on the network with sha256 {self.network_sha256[:12]}…, but the "
                f"configured network {network_path} has {got[:12]}…; train a verifier for it "
                "(`firesight train fire-verifier --model …`) or set [learned] fire_verifier = "
                "\"off\"")

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        if x.ndim != 2 or x.shape[1] != len(self.features):
            raise InputError("fire verifier features",
                             f"expected n × {len(self.features)} columns, got shape {x.shape}")
        return self.trees.predict_proba(x)

    def calibrated(self, prob: np.ndarray) -> np.ndarray:
        """The calibrated P(fire) ``σ(logit(prob) / T)`` of uncalibrated probabilities."""
        q = np.clip(np.asarray(prob, np.float64), 1e-12, 1 - 1e-12)
        return 1.0 / (1.0 + np.exp(-np.log(q / (1 - q)) / self.temperature))

    def keep(self, rgb: np.ndarray, p: np.ndarray, candidate: np.ndarray,
             threshold: float | None = None, core: np.ndarray | None = None,
             core_min: int = 1, hold: np.ndarray | None = None,
             hold_threshold: float = 0.0,
             second: Callable[[], np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(mask, score)``: the candidate mask without its pieces below ``threshold``
        (default the file's), and a float32 map holding each kept piece's calibrated P(fire)
        (:meth:`calibrated`) on its pixels, 0 elsewhere. ``candidate`` should already be
        opened (the tail's opening). A piece with no pixel on the feature grid
        (:func:`work_step`, only in frames above 320 px: thinner than the grid step in some
        direction, a line rather than a flame) has no features and is declined.

        ``core`` (bool, inside ``candidate``: the network's own opened mask when the candidates
        are cut below its threshold): a kept piece holding at least ``core_min`` core pixels
        (``[blobs] min_area``: enough for a detection of their own) is cut to them — the
        verifier decides which pieces are fire, the network's threshold which of their pixels;
        a kept piece with fewer (a faint or small flame the network alone would drop) stays
        whole.

        ``hold`` (bool, the frame's shape; with ``0 < hold_threshold``): a piece with any pixel
        in it is kept at ``prob ≥ hold_threshold`` instead (the previous frame's verified fire:
        hysteresis in time).

        ``second`` (a two-scale verifier: :attr:`second_side` > 0, required): gives the second
        scale's fire probability map (the frame's shape); called only when there is a piece."""
        n, labels, stats = candidate_pieces(candidate)
        if n <= 1:
            return candidate, np.zeros(candidate.shape, np.float32)
        if self.second_side and second is None:
            raise InputError(f"fire verifier {self.path or DEFAULT_VERIFIER}",
                             f"a two-scale verifier (second side {self.second_side} px) needs "
                             "the second scale's probability map")
        p2 = second() if self.second_side and second is not None else None
        x = candidate_features(rgb, p, labels, stats, p2)
        if self.scene is not None:
            x = np.hstack([x, self.scene_columns(rgb, len(x))])
        prob = self.predict_proba(x)
        t = self.threshold if threshold is None else threshold
        ok = prob >= t
        if hold is not None and 0 < hold_threshold < t:
            touches = np.bincount(labels[hold], minlength=n)[1:] > 0
            ok |= touches & (prob >= hold_threshold)
        # a piece too thin for the feature grid (a line, not a flame) has no features: declined
        ok &= sampled(labels, n)
        keep = np.concatenate([[False], ok])
        y0, y1, x0, x1 = pieces_box(stats)
        mask = np.zeros(candidate.shape, bool)
        region = labels[y0:y1, x0:x1]
        kept = keep[region]
        if core is not None:
            c = core[y0:y1, x0:x1]
            kept &= c | ~has_core(region[c], n, core_min)[region]
        mask[y0:y1, x0:x1] = kept
        score = np.zeros(candidate.shape, np.float32)
        piece = np.concatenate([[0.0], self.calibrated(prob)]).astype(np.float32)
        score[y0:y1, x0:x1] = np.where(kept, piece[region], 0)
        return mask, score

    def to_json(self) -> dict[str, Any]:
        return {"format": MODEL_FORMAT, "features": list(self.features),
                "threshold": self.threshold, "temperature": self.temperature,
                "candidate_threshold": self.candidate_threshold,
                **({"second_side": self.second_side} if self.second_side else {}),
                **({"scene": self.scene.to_json()} if self.scene is not None else {}),
                "network_sha256": self.network_sha256, "meta": self.meta,
                "trees": self.trees.to_json()}

    @classmethod
    def from_json(cls, d: dict[str, Any], path: str = "") -> FireVerifier:
        if not isinstance(d, dict) or d.get("format") != MODEL_FORMAT:
            raise InputError(path or "fire verifier", f"not a {MODEL_FORMAT} model file")
        second_side = int(d.get("second_side", 0))
        scene = SceneProjection.from_json(d["scene"], path) if "scene" in d else None
        if tuple(d["features"]) != (FEATURES + (SECOND if second_side > 0 else ())
                                    + (scene.names if scene is not None else ())):
            raise InputError(path or "fire verifier",
                             "its features are not this firesight's (another version), or "
                             "they do not match its second_side or scene; retrain it with "
                             "`firesight train fire-verifier`")
        return cls(TreeEnsemble.from_json(d["trees"]), tuple(d["features"]),
                   float(d["threshold"]), str(d["network_sha256"]), dict(d.get("meta", {})),
                   path, float(d.get("temperature", 1.0)),
                   None if d.get("candidate_threshold") is None
                   else float(d["candidate_threshold"]), max(0, second_side), scene)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), separators=(",", ":")) + "\n")


@functools.lru_cache(maxsize=8)
def load_fire_verifier(path: str = "", shipped: str = DEFAULT_VERIFIER,
                       setting: str = "[learned] fire_verifier") -> FireVerifier:
    """The verifier file at ``path`` (empty: the shipped file ``shipped``)."""
    data, name = read_model_json(path, setting, "firesight.learned", shipped,
                                 "train one with `firesight train fire-verifier`")
    try:
        return FireVerifier.from_json(data, name)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(name, f"malformed verifier file ({exc})") from exc
