"""Candidate hot spots and their features (method ``ir-learned``; not in the thesis).

Pure functions on arrays: :func:`ring_scores` (the per-radius spot scores S_r of
:mod:`firesight.ir.spots`), :func:`find_candidates` (spots at a low prominence, hysteresis
extent, 8-connected components) and :func:`candidate_features` (one row of
:data:`FEATURE_NAMES` per candidate). The learned verifier (:mod:`firesight.ir.verifier`) decides
on these rows.

Features of a candidate C (pixels p ∈ C, thermal intensity A, uint8):

- shape: ``area`` = |C|, bounding box ``box_w``, ``box_h``, ``fill`` = |C| / (w·h),
  ``aspect`` = max(w, h) / min(w, h);
- level: ``peak`` = max A, ``mean`` = mean A over C;
- contrast against its rings: ``ring_r`` = max over C of ``S_r = max(0, A − max A on the square
  annulus r < ‖·‖∞ ≤ 2r)`` for each radius r of :data:`RADII`;
- local background: ``background`` = lowest block background B under C, ``spread`` = highest
  background spread D (:func:`firesight.ir.spots.local_background`), ``contrast`` = peak − B,
  ``contrast_spread`` = (peak − B) / (D + 1);
- frame context: ``frame_mean``, ``frame_std``, ``frame_p99`` of A, ``peak_over_p99`` = peak −
  p99, ``log_candidates`` = log(1 + number of candidates in the frame);
- rank in the frame: ``score_rank`` / ``peak_rank`` = 0-based rank of the candidate's highest
  ring score max_r S_r / its peak among the frame's candidates (ties share the best rank),
  ``score_ratio`` = its ring score / the frame's best, ``peak_below_best`` = best peak − peak;
  ``frame_pixels`` = log10(H·W) (the sensor: 160×120 and 640×512 frames show fires at
  different sizes);
- temporal (NaN without history): ``flicker`` = mean over C of the temporal standard deviation
  of A over the history frames; ``diff`` = mean |A_t − A_{t−1}| over C; ``persistence`` = the
  fraction of the previous candidate masks that overlap C;
- motion (NaN without a previous frame), the statistics of the thesis's motion rule (51)–(53) per
  candidate, circular variant (spec §5 Choice), on the Lucas–Kanade flow (8)–(9) of A:
  ``lk_dir_var`` = b_k (circular direction variance, rad²), ``lk_speed`` = c_k (mean speed),
  ``lk_speed_var`` = e_k, ``lk_valid`` = k / |C| (fraction of C with a valid flow).

Everything is vectorised with ``np.bincount`` / ``np.maximum.at`` over the candidates' pixels;
no per-pixel or per-candidate Python loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError
from ..flow.lucas_kanade import Flow
from .components import box_stats, foreground, labelled
from .spots import annulus_max

__all__ = ["RADII", "FEATURE_NAMES", "ring_scores", "Candidates", "find_candidates",
           "candidate_features", "temporal_std"]

RADII: tuple[int, ...] = (1, 2, 4, 8, 16)
"""Ring radii r (px) of the contrast features (the ``ir-plus`` default radii)."""

FEATURE_NAMES: tuple[str, ...] = (
    "area", "box_w", "box_h", "fill", "aspect",
    "peak", "mean",
    *(f"ring_{r}" for r in RADII),
    "background", "spread", "contrast", "contrast_spread",
    "frame_mean", "frame_std", "frame_p99", "peak_over_p99", "log_candidates",
    "score_rank", "score_ratio", "peak_rank", "peak_below_best", "frame_pixels",
    "flicker", "diff", "persistence",
    "lk_dir_var", "lk_speed", "lk_speed_var", "lk_valid",
)
"""Column names of :func:`candidate_features` (module docstring)."""

_TWO_PI = 2.0 * np.pi


def ring_scores(a: np.ndarray, radii: Sequence[int] = RADII) -> np.ndarray:
    """``S_r`` (uint8, R×H×W) of a uint8 image for each radius r: how much hotter each pixel is
    than the hottest pixel on its square annulus r…2r (:func:`firesight.ir.spots.annulus_max`);
    ``max`` over axis 0 is the ``ir-plus`` spot score."""
    return np.stack([cv2.subtract(a, annulus_max(a, int(r))) for r in radii])


@dataclass(frozen=True, eq=False)
class Candidates:
    """Candidate spots of one frame: ``labels`` (int32 H×W, 0 = none, 1…n), ``n`` candidates,
    ``mask`` (bool), ``stats`` (n×5 ``x, y, w, h, area`` of each, row i = label i + 1);
    ``pixels``: the mask's pixels ``(idx, ys, xs, ids)`` in row-major order (flat index,
    coordinates, label) when the caller has them (:func:`find_candidates` does)."""

    labels: np.ndarray
    n: int
    mask: np.ndarray
    stats: np.ndarray
    pixels: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def pixel_list(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``pixels``, computed from ``mask`` and ``labels`` when not given."""
        if self.pixels is not None:
            return self.pixels
        idx, ys, xs = foreground(self.mask)
        return idx, ys, xs, self.labels.ravel()[idx]

    @property
    def boxes(self) -> list[tuple[int, int, int, int]]:
        return [(int(x), int(y), int(w), int(h)) for x, y, w, h, _ in self.stats]


def find_candidates(score: np.ndarray, prominence: float, extent: float = 0.5,
                    min_area: int = 1) -> Candidates:
    """Spots with a core ``score ≥ prominence`` and their hysteresis extent ``score ≥ extent ·
    prominence`` (as :func:`firesight.ir.spots.hot_spots`), as labelled 8-connected components
    of at least ``min_area`` pixels."""
    if not prominence > 0 or not 0 < extent <= 1:
        raise InputError("candidates", f"needs prominence > 0 and extent in (0, 1], got "
                         f"{prominence}, {extent}")
    core = score >= prominence
    low = score >= extent * prominence
    n, lab, idx, ys, xs, ids = labelled(low)  # boxes and areas below, of the kept ones only
    keep = np.zeros(n, bool)
    keep[lab.ravel()[np.flatnonzero(core)]] = True
    keep[0] = False
    if min_area > 1:
        keep &= np.bincount(ids, minlength=n) >= min_area
    k = int(keep.sum())
    new = np.zeros(n, np.int32)
    new[keep] = np.arange(1, k + 1, dtype=np.int32)
    sel = keep[ids]
    idx, ys, xs, ids = idx[sel], ys[sel], xs[sel], new[ids[sel]]
    labels = np.zeros(score.shape, np.int32)
    labels.ravel()[idx] = ids
    mask = np.zeros(score.shape, bool)
    mask.ravel()[idx] = True
    stats = box_stats(ids, ys, xs, k + 1, score.shape)[1:]
    return Candidates(labels, k, mask, stats, (idx, ys, xs, ids))


def temporal_std(history: Sequence[np.ndarray], mask: np.ndarray) -> np.ndarray:
    """Temporal standard deviation of the frames ``history`` at the ``mask`` pixels (float32
    vector, in ``mask`` pixel order)."""
    return _temporal_std(history, np.flatnonzero(mask))


def _temporal_std(history: Sequence[np.ndarray], idx: np.ndarray) -> np.ndarray:
    """:func:`temporal_std` at the flat pixel indices ``idx``."""
    stack = np.stack([h.ravel()[idx] for h in history]).astype(np.float32)
    return stack.std(axis=0)


def _rank_desc(v: np.ndarray) -> np.ndarray:
    """0-based rank of each value, largest first; ties share the best rank."""
    u = np.unique(-v)  # ascending of −v = descending of v
    dense = np.searchsorted(u, -v)
    counts = np.bincount(dense, minlength=len(u))
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return start[dense].astype(np.float64)


def _max_per(ids: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Maximum of ``values`` per candidate id 1…n (every candidate has ≥ 1 pixel)."""
    m = np.full(n + 1, -np.inf)
    np.maximum.at(m, ids, values)
    return m[1:]


def _per(ids: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Mean of ``values`` per candidate id 1…n (NaN where a candidate has no value)."""
    k = np.bincount(ids, minlength=n + 1)[1:].astype(np.float64)
    s = np.bincount(ids, values, minlength=n + 1)[1:]
    with np.errstate(invalid="ignore", divide="ignore"):
        return s / k


def candidate_features(
    a: np.ndarray,
    cands: Candidates,
    rings: np.ndarray,
    background: tuple[np.ndarray, np.ndarray, int],
    history: Sequence[np.ndarray] = (),
    past_masks: Sequence[np.ndarray] = (),
    flow: Flow | None = None,
) -> np.ndarray:
    """The ``n × len(FEATURE_NAMES)`` float32 feature table of the candidates (module
    docstring). ``rings`` from :func:`ring_scores` (radii :data:`RADII`); ``background`` = ``(B,
    D, block)`` from :func:`firesight.ir.spots.local_background`; ``history`` = the previous
    intensity frames, oldest first (``history[-1]`` = A_{t−1}; the temporal std is taken over
    ``history + [a]``); ``past_masks`` = the previous frames' candidate masks; ``flow`` = LK flow
    from A_{t−1} to A (valid at least on the candidates)."""
    n = cands.n
    out = np.full((n, len(FEATURE_NAMES)), np.nan, np.float32)
    if n == 0:
        return out
    col = {name: i for i, name in enumerate(FEATURE_NAMES)}
    idx, ys, xs, ids = cands.pixel_list()
    st = cands.stats.astype(np.float64)
    w, h, area = st[:, 2], st[:, 3], st[:, 4]
    out[:, col["area"]] = area
    out[:, col["box_w"]] = w
    out[:, col["box_h"]] = h
    out[:, col["fill"]] = area / (w * h)
    out[:, col["aspect"]] = np.maximum(w, h) / np.minimum(w, h)
    vals = a.ravel()[idx].astype(np.float64)
    peak = _max_per(ids, vals, n)
    out[:, col["peak"]] = peak
    out[:, col["mean"]] = _per(ids, vals, n)
    for k, r in enumerate(RADII):
        out[:, col[f"ring_{r}"]] = _max_per(ids, rings[k].ravel()[idx].astype(np.float64), n)
    bgs, dev, block = background
    by, bx = ys // block, xs // block
    bg = np.full(n + 1, 255.0)
    np.minimum.at(bg, ids, bgs[by, bx].astype(np.float64))
    d = np.zeros(n + 1)
    np.maximum.at(d, ids, dev[by, bx].astype(np.float64))
    out[:, col["background"]] = bg[1:]
    out[:, col["spread"]] = d[1:]
    out[:, col["contrast"]] = peak - bg[1:]
    out[:, col["contrast_spread"]] = (peak - bg[1:]) / (d[1:] + 1.0)
    mean, std = cv2.meanStdDev(a)
    hist = cv2.calcHist([a], [0], None, [256], [0, 256]).ravel().astype(np.int64).cumsum()
    p99 = float(np.searchsorted(hist, 0.99 * a.size))
    out[:, col["frame_mean"]] = float(mean[0, 0])
    out[:, col["frame_std"]] = float(std[0, 0])
    out[:, col["frame_p99"]] = p99
    out[:, col["peak_over_p99"]] = peak - p99
    out[:, col["log_candidates"]] = np.log1p(n)
    score = out[:, [col[f"ring_{r}"] for r in RADII]].max(axis=1).astype(np.float64)
    out[:, col["score_rank"]] = _rank_desc(score)
    out[:, col["score_ratio"]] = score / max(float(score.max()), 1.0)
    out[:, col["peak_rank"]] = _rank_desc(peak)
    out[:, col["peak_below_best"]] = float(peak.max()) - peak
    out[:, col["frame_pixels"]] = np.log10(a.size)
    hist_frames = [f for f in history if f.shape == a.shape]
    if hist_frames:
        out[:, col["flicker"]] = _per(ids, _temporal_std([*hist_frames, a], idx), n)
        prev = hist_frames[-1]
        out[:, col["diff"]] = _per(ids, np.abs(vals - prev.ravel()[idx]), n)
    masks = [m for m in past_masks if m.shape == a.shape]
    if masks:
        hits = np.zeros(n + 1)
        for m in masks:
            hits += np.bincount(ids[m.ravel()[idx]], minlength=n + 1) > 0
        out[:, col["persistence"]] = hits[1:] / len(masks)
    if flow is not None and flow.u.shape == a.shape:
        out[:, col["lk_valid"]] = 0.0
        ok = flow.valid.ravel()[idx]
        g = ids[ok]
        fu = flow.u.ravel()[idx][ok].astype(np.float64)
        fv = flow.v.ravel()[idx][ok].astype(np.float64)
        k = np.bincount(g, minlength=n + 1).astype(np.float64)
        out[:, col["lk_valid"]] = k[1:] / area
        if g.size:
            dirs = np.mod(np.arctan2(fv, fu), _TWO_PI)
            mdir = np.arctan2(np.bincount(g, np.sin(dirs), n + 1),
                              np.bincount(g, np.cos(dirs), n + 1))
            dv = np.angle(np.exp(1j * (dirs - mdir[g])))  # wrapped to (−π, π]
            s = np.hypot(fu, fv)
            with np.errstate(invalid="ignore", divide="ignore"):
                b = np.bincount(g, dv * dv, n + 1) / (k - 1)
                c = np.bincount(g, s, n + 1) / k
                e = np.bincount(g, (s - c[g]) ** 2, n + 1) / (k - 1)
            enough = k >= 2
            for name, arr in (("lk_dir_var", b), ("lk_speed", c), ("lk_speed_var", e)):
                arr = np.where(enough, arr, np.nan)
                out[:, col[name]] = arr[1:]
    return out
