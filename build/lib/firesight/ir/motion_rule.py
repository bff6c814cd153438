"""The IR motion rule on Lucas–Kanade flow of hot pixels (spec §5, eqs. (51)–(54)).

For the k hot pixels with a valid flow ``f_i = (f_xi, f_yi)``:

- direction ``d_i = atan2(f_yi, f_xi)`` in [0, 2π) (52); ``a_k = mean d_i``,
  ``b_k = Σ(d_i − a_k)² / (k − 1)`` (51);
- speed ``s_i = ‖f_i‖``; ``c_k = mean s_i``, ``e_k = Σ(s_i − c_k)² / (k − 1)`` (53);
- fire pixel iff ``(d_i − a_k)² > b_k`` **and** ``(s_i − c_k)² > e_k`` (54).

Variants (spec §5 Choice): ``literal`` — exactly the formulas above (the arithmetic mean of
angles misbehaves for directions straddling 0/2π); ``circular`` — ``a_k`` is the circular mean
``atan2(Σ sin d_i, Σ cos d_i)`` and the deviations are wrapped to (−π, π] before squaring.
Scopes: ``frame`` — one set of statistics over all hot pixels of the frame (thesis); ``blob`` —
statistics per connected hot blob (a rigidly moving hot vehicle has coherent flow inside its own
blob, a fire does not, whatever else is in the frame).

**Blob decision** (:func:`incoherent_blobs`, not in the thesis — option ``ir.decision="blob"``):
(54) is a per-pixel outlier test, so it keeps a scattered fraction of the pixels of *every* group
(rigid or not) that the opening (25) then mostly erases. The blob decision uses the per-blob
statistics themselves: a hot blob is fire when its flow is incoherent — circular direction
variance ``b_k ≥ min_dir_var`` (rad²; a rigid translation gives ≈ 0, uniformly random
directions π²/3 ≈ 3.3) — and actually moving — mean speed ``c_k ≥ min_speed`` px/frame — with at
least ``min_pixels`` valid-flow pixels; the whole α blob is then kept.

Hot pixels without a valid flow (ill-conditioned LK matrix, or no previous frame) are never fire
pixels; groups with k < 2 valid pixels decide nothing. All statistics are computed with
``np.bincount`` over group labels — no per-pixel or per-blob Python loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError
from ..flow.lucas_kanade import Flow
from ..validate import check_mask

__all__ = ["MotionStats", "MotionResult", "motion_rule", "incoherent_blobs"]

_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True, eq=False)
class MotionStats:
    """Statistics (51), (53) of one group of hot pixels (the frame, or one blob per entry).

    Arrays are indexed by group (index 0 = the frame for ``scope="frame"``, the blob label for
    ``scope="blob"``; label 0 = background is unused there). ``k`` = hot pixels with valid flow;
    ``a_k``, ``b_k`` direction mean and variance (rad, rad²); ``c_k``, ``e_k`` speed mean and
    variance (px/frame, (px/frame)²); ``fire`` = pixels that passed (54). NaN where ``k < 2``.
    """

    k: np.ndarray
    a_k: np.ndarray
    b_k: np.ndarray
    c_k: np.ndarray
    e_k: np.ndarray
    fire: np.ndarray

    def as_dict(self, group: int = 0) -> dict[str, float]:
        """The statistics of one group as plain floats."""
        return {"k": float(self.k[group]), "a_k": float(self.a_k[group]),
                "b_k": float(self.b_k[group]), "c_k": float(self.c_k[group]),
                "e_k": float(self.e_k[group]), "fire": float(self.fire[group])}


@dataclass(frozen=True, eq=False)
class MotionResult:
    """The fire-pixel mask of (54), the statistics, and the group label image (0 = not hot)."""

    fire: np.ndarray
    stats: MotionStats
    labels: np.ndarray
    scope: str
    variant: str


def _wrap(x: np.ndarray) -> np.ndarray:
    """Angles wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - x, _TWO_PI)


def motion_rule(
    hot: np.ndarray,
    flow: Flow,
    variant: str = "literal",
    scope: str = "frame",
    connectivity: int = 8,
) -> MotionResult:
    """Apply (51)–(54) to the hot pixels ``hot`` (bool H×W) with their LK ``flow``."""
    check_mask(hot, "hot mask")
    if flow.u.shape != hot.shape:
        raise InputError("flow", f"shape {flow.u.shape} differs from the hot mask's {hot.shape}")
    if variant not in ("literal", "circular"):
        raise InputError("variant", f"must be 'literal' or 'circular', got {variant!r}")
    sel = np.flatnonzero(hot & flow.valid)
    if scope == "frame":
        n_groups = 1
        labels_out = hot.view(np.uint8)  # 1 = the frame's single group of hot pixels
        g = np.zeros(sel.size, np.intp)
    elif scope == "blob":
        n_groups, labels_out = cv2.connectedComponents(hot.view(np.uint8),
                                                       connectivity=connectivity,
                                                       ltype=cv2.CV_32S)
        g = labels_out.ravel().take(sel)
    else:
        raise InputError("scope", f"must be 'frame' or 'blob', got {scope!r}")
    fu = flow.u.ravel().take(sel)
    fv = flow.v.ravel().take(sel)
    d = np.arctan2(fv, fu)  # float32 for speed; the statistics accumulate in float64
    d[d < 0] += np.float32(_TWO_PI)  # (52): [0, 2π)
    d[d >= _TWO_PI] = 0.0  # float32 rounding of −ε + 2π
    s = np.hypot(fu, fv)
    k = np.bincount(g, minlength=n_groups).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        if variant == "literal":
            a = np.bincount(g, d, n_groups) / k
            dev = d - a[g]
        else:
            a = np.mod(np.arctan2(np.bincount(g, np.sin(d), n_groups),
                                  np.bincount(g, np.cos(d), n_groups)), _TWO_PI)
            dev = _wrap(d - a[g])
        b = np.bincount(g, dev * dev, n_groups) / (k - 1)
        c = np.bincount(g, s, n_groups) / k
        sdev = s - c[g]
        e = np.bincount(g, sdev * sdev, n_groups) / (k - 1)
    enough = k >= 2
    for arr in (a, b, c, e):
        arr[~enough] = np.nan
    passed = enough[g] & (dev * dev > b[g]) & (sdev * sdev > e[g])
    fire = np.zeros_like(hot)
    fire.ravel()[sel] = passed
    nfire = np.bincount(g, passed.astype(np.float64), n_groups)
    stats = MotionStats(k, a, b, c, e, nfire)
    return MotionResult(fire, stats, labels_out, scope, variant)


def incoherent_blobs(
    hot: np.ndarray, flow: Flow, min_dir_var: float = 1.0, min_speed: float = 0.2,
    min_pixels: int = 5, connectivity: int = 8,
) -> tuple[np.ndarray, MotionResult]:
    """The blob decision of the module docstring: ``(fire mask, per-blob circular result)``."""
    res = motion_rule(hot, flow, "circular", "blob", connectivity)
    st = res.stats
    with np.errstate(invalid="ignore"):
        keep = (st.k >= max(min_pixels, 2)) & (st.b_k >= min_dir_var) & (st.c_k >= min_speed)
    keep[0] = False
    return keep[res.labels] & hot, res
