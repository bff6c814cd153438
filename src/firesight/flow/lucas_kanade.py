"""Lucas–Kanade optical flow (spec §3, eqs. (8)–(9)).

In a window Ω around each pixel with weights W, the flow ``(u, v)`` solves the 2×2 system (8)–(9)::

    [ΣW²I_x²    ΣW²I_xI_y] [u]     [ΣW²I_xI_t]
    [ΣW²I_xI_y  ΣW²I_y²  ] [v] = − [ΣW²I_yI_t]

**Dense** (:func:`lucas_kanade_dense`): the window sums are filters over the gradient products
(``box``: W² = 1 on a ``window``×``window`` square, ``gaussian``: W² = a Gaussian kernel of that
size), normalised to unit total weight (this scales both sides of (8) alike, so the flow is
unchanged and the conditioning threshold does not depend on the window size); the 2×2 systems of
all pixels are solved in closed form at once. With ``levels > 1`` the solve runs coarse to fine on
an image pyramid, warping the second frame by the current estimate (``cv2.remap``) and adding the
increment at each level, for motions of more than a pixel or two.

**Sparse** (:func:`lucas_kanade_sparse`): OpenCV's pyramidal LK (``cv2.calcOpticalFlowPyrLK``) at
given points, with the same minimum-eigenvalue test.

A pixel whose matrix is ill-conditioned — smallest eigenvalue ``λ_min`` of the (normalised)
structure matrix below ``min_eigenvalue`` (flat regions, and straight edges: the aperture
problem) — gets **no flow**: ``valid`` is False there and ``u = v = 0`` (never NaN, never an
invented value). Intensities are scaled to [0, 1] (uint8 ÷ 255; other dtypes as given), gradients
are per pixel (Sobel ÷ 8), so ``λ_min`` is in (intensity / px)²; the default 1e-4 asks for
gradients of about 0.01/px (≈ 2.5 grey levels per pixel on 8-bit images) in both directions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from ..errors import InputError
from ..validate import check_gray

__all__ = [
    "Flow",
    "Weighting",
    "structure_sums",
    "solve_2x2",
    "lucas_kanade_dense",
    "lucas_kanade_sparse",
    "SparseFlow",
]

Weighting = Literal["box", "gaussian"]


@dataclass(frozen=True, eq=False)
class Flow:
    """A dense flow field: ``u`` (x, right), ``v`` (y, down) in px/frame, float32 H×W.

    ``valid`` is False where the LK matrix was ill-conditioned (there ``u = v = 0``);
    ``min_eig`` is the smallest eigenvalue of the normalised structure matrix (conditioning).
    """

    u: np.ndarray
    v: np.ndarray
    valid: np.ndarray
    min_eig: np.ndarray

    @property
    def speed(self) -> np.ndarray:
        """``‖f‖`` per pixel (0 where invalid)."""
        return np.hypot(self.u, self.v)

    @property
    def direction(self) -> np.ndarray:
        """``atan2(v, u)`` mapped to [0, 2π) (eq. (52)); 0 where invalid."""
        d = np.arctan2(self.v, self.u)
        return np.where(d < 0, d + 2 * np.pi, d).astype(np.float32)


def _as_float(image: np.ndarray, name: str) -> np.ndarray:
    img = check_gray(image, name)
    if img.dtype == np.uint8:
        return img.astype(np.float32) * np.float32(1.0 / 255.0)
    return img.astype(np.float32, copy=False)


def _window_filter(x: np.ndarray, window: int, weighting: Weighting) -> np.ndarray:
    if weighting == "box":
        return cv2.blur(x, (window, window), borderType=cv2.BORDER_REFLECT)
    return cv2.GaussianBlur(x, (window, window), 0, borderType=cv2.BORDER_REFLECT)


def _check_params(window: int, weighting: str, min_eigenvalue: float, levels: int) -> None:
    if int(window) != window or window < 3 or window % 2 == 0:
        raise InputError("window", f"must be an odd integer ≥ 3, got {window}")
    if weighting not in ("box", "gaussian"):
        raise InputError("weighting", f"must be 'box' or 'gaussian', got {weighting!r}")
    if not min_eigenvalue > 0:
        raise InputError("min_eigenvalue", f"must be positive, got {min_eigenvalue}")
    if int(levels) != levels or levels < 1:
        raise InputError("levels", f"must be an integer ≥ 1, got {levels}")


def structure_sums(
    i0: np.ndarray, i1: np.ndarray, window: int = 7, weighting: Weighting = "gaussian"
) -> tuple[np.ndarray, ...]:
    """The five window sums of (8)–(9): ``ΣW²I_x², ΣW²I_xI_y, ΣW²I_y², ΣW²I_xI_t, ΣW²I_yI_t``.

    ``I_x``, ``I_y`` are Sobel derivatives (÷ 8, i.e. per pixel) of the mean of the two frames,
    ``I_t = i1 − i0``. Inputs are float32 arrays of equal shape.
    """
    mean = 0.5 * (i0 + i1)
    ix = cv2.Sobel(mean, cv2.CV_32F, 1, 0, ksize=3, scale=0.125, borderType=cv2.BORDER_REFLECT)
    iy = cv2.Sobel(mean, cv2.CV_32F, 0, 1, ksize=3, scale=0.125, borderType=cv2.BORDER_REFLECT)
    it = i1 - i0
    f = _window_filter
    return (f(ix * ix, window, weighting), f(ix * iy, window, weighting),
            f(iy * iy, window, weighting), f(ix * it, window, weighting),
            f(iy * it, window, weighting))


def solve_2x2(
    sxx: np.ndarray, sxy: np.ndarray, syy: np.ndarray, sxt: np.ndarray, syt: np.ndarray,
    min_eigenvalue: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Solve (8) at every element in closed form: ``(u, v, valid, λ_min)``.

    ``λ_min = (a + c)/2 − sqrt(((a − c)/2)² + b²)`` of the matrix ``[a b; b c]``;
    ``valid = λ_min > min_eigenvalue``; invalid elements get ``u = v = 0``.
    """
    half_tr = 0.5 * (sxx + syy)
    half_diff = 0.5 * (sxx - syy)
    lam_min = half_tr - np.sqrt(half_diff * half_diff + sxy * sxy)
    valid = lam_min > min_eigenvalue
    det = sxx * syy - sxy * sxy
    det[~valid] = 1.0
    inv = np.float32(1.0) / det
    u = (sxy * syt - syy * sxt) * inv
    v = (sxy * sxt - sxx * syt) * inv
    u[~valid] = 0.0
    v[~valid] = 0.0
    return u.astype(np.float32, copy=False), v.astype(np.float32, copy=False), valid, \
        lam_min.astype(np.float32, copy=False)


def _dense_level(i0: np.ndarray, i1: np.ndarray, window: int, weighting: Weighting,
                 min_eigenvalue: float, mask: np.ndarray | None = None) -> Flow:
    if mask is None:
        return Flow(*solve_2x2(*structure_sums(i0, i1, window, weighting), min_eigenvalue))
    u = np.zeros(i0.shape, np.float32)
    v = np.zeros(i0.shape, np.float32)
    valid = np.zeros(i0.shape, bool)
    lam = np.zeros(i0.shape, np.float32)
    gidx = np.flatnonzero(mask)  # row-major
    if not len(gidx):
        return Flow(u, v, valid, lam)
    sums = _masked_sums(i0, i1, gidx, window, weighting)
    su, sv, sval, slam = solve_2x2(*sums, min_eigenvalue)
    for full, part in ((u, su), (v, sv), (valid, sval), (lam, slam)):
        full.ravel()[gidx] = part
    return Flow(u, v, valid, lam)


TILE = 12
"""Tile side (px) of :func:`_masked_sums`."""

ALIGN = 64
"""Column alignment (px) kept by :func:`_masked_sums`: a multiple of every SIMD width."""


def _box_sums(i0: np.ndarray, i1: np.ndarray, gidx: np.ndarray, window: int,
              weighting: Weighting) -> list[np.ndarray]:
    """The five :func:`structure_sums` at the pixels ``gidx`` (flat, row-major), filtered on
    the pixels' bounding box plus a margin covering the Sobel and window supports, so the sums
    equal the full-frame ones (border reflection only touches the margin)."""
    hh, ww = i0.shape
    m = window + 2
    gy, gx = np.divmod(gidx, ww)
    y0, y1 = max(0, int(gy.min()) - m), min(hh, int(gy.max()) + 1 + m)
    x0, x1 = max(0, int(gx.min()) - m), min(ww, int(gx.max()) + 1 + m)
    crop = np.s_[y0:y1, x0:x1]
    sums = structure_sums(np.ascontiguousarray(i0[crop]), np.ascontiguousarray(i1[crop]),
                          window, weighting)
    idx = (gy - y0) * (x1 - x0) + (gx - x0)
    return [s_.ravel().take(idx) for s_ in sums]


def _masked_sums(i0: np.ndarray, i1: np.ndarray, gidx: np.ndarray, window: int,
                 weighting: Weighting) -> list[np.ndarray]:
    """The five :func:`structure_sums` at the pixels ``gidx`` (flat, row-major), equal — bit
    for bit — to filtering the pixels' bounding box plus a margin ``m`` (the reference, and
    the path taken when it is the smaller area). A pixel's sums depend only on the image
    within ``m`` of it (or on the image edge, where the filters reflect) — and, in the last
    bits, on whether OpenCV's row loop reaches it in a SIMD block or in the scalar tail at the
    crop's right end. So:

    - pixels in the bounding box's last ``ALIGN`` columns are filtered in crops ``[c0, x1)``
      with the box's right end ``x1`` and ``c0 ≡ x0 (mod ALIGN)`` — the same tail as the box;
    - the others, which the box reaches in SIMD blocks, in ``S × S`` crops (``S = TILE +
      2m``) around their ``TILE × TILE`` tiles, moved inside the image at its edges, stacked
      side by side in one image padded to a multiple of ``ALIGN`` columns (no tail; a crop at
      the image's top or bottom edge has it at the stack's), and those at the image's left
      edge one above the other in ``ALIGN``-wide crops (top to bottom: a crop at the image's
      top or bottom edge is at the stack's).
    """
    hh, ww = i0.shape
    m = window + 2
    gy, gx = np.divmod(gidx, ww)
    y0, y1 = max(0, int(gy.min()) - m), min(hh, int(gy.max()) + 1 + m)
    x0, x1 = max(0, int(gx.min()) - m), min(ww, int(gx.max()) + 1 + m)
    size = TILE + 2 * m
    out = [np.empty(len(gidx), np.float32) for _ in range(5)]
    ty, tx = gy // TILE, gx // TILE
    cy = np.clip(ty * TILE - m, 0, hh - size)  # crop rows, moved inside the image
    strip = gx >= x1 - ALIGN
    c0 = x0 + ALIGN * max(0, (x1 - ALIGN - m - x0) // ALIGN)
    left = ~strip & (tx * TILE - m < 0)
    wide = ~strip & ~left
    # the area each way: the box, or the crops (strip rows × its width, left crops, tiles)
    n_strip = len(np.unique(cy[strip])) * (x1 - c0)
    n_left = len(np.unique(cy[left])) * ALIGN
    n_wide = len(np.unique(ty[wide] * (ww // TILE + 1) + tx[wide]))
    if (hh < 2 * size or ww < 2 * ALIGN
            or (n_strip + n_left + n_wide * size) * size >= (y1 - y0) * (x1 - x0)):
        return _box_sums(i0, i1, gidx, window, weighting)
    a0f, a1f = i0.ravel(), i1.ravel()
    ar = np.arange(size)

    def run(pick: np.ndarray, oy: np.ndarray, ox: np.ndarray, width: int,
            side_by_side: bool) -> None:
        """Filter the crops of origins (oy, ox) (each ``size × width``) of the pixels ``pick``
        (``oy``, ``ox`` per pixel), stacked, and store their sums."""
        key = oy * ww + ox
        crops, inv = np.unique(key, return_inverse=True)  # sorted: top to bottom, left first
        k = len(crops)
        cols = np.arange(width)
        if side_by_side:
            flat = ar[:, None, None] * ww + crops[None, :, None] + cols[None, None, :]
            flat = flat.reshape(size, k * width)
            pad = -flat.shape[1] % ALIGN  # no scalar tail: whole SIMD blocks, the last
            if pad:  # column repeated (beyond the last crop's margin: no influence)
                flat = np.concatenate([flat, np.repeat(flat[:, -1:], pad, axis=1)], axis=1)
            b0, b1 = a0f.take(flat), a1f.take(flat)
            pos = (gy[pick] - oy) * b0.shape[1] + inv * width + (gx[pick] - ox)
        else:
            flat = crops[:, None, None] + ar[None, :, None] * ww + cols[None, None, :]
            b0, b1 = (a.take(flat.reshape(k * size, width)) for a in (a0f, a1f))
            pos = (inv * size + gy[pick] - oy) * width + (gx[pick] - ox)
        sums = structure_sums(b0, b1, window, weighting)
        for o, s_ in zip(out, sums, strict=True):
            o[pick] = s_.ravel().take(pos)

    for group, width, side in ((wide, size, True), (left, ALIGN, False),
                               (strip, x1 - c0, False)):
        pick = np.flatnonzero(group)
        if not len(pick):
            continue
        if group is wide:
            ox = np.clip(tx[pick] * TILE - m, 0, ww - size)
        elif group is left:
            ox = np.zeros(len(pick), np.intp)
        else:
            ox = np.full(len(pick), c0, np.intp)
        run(pick, cy[pick], ox, width, side)
    return out


def _warp(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    h, w = image.shape
    gx, gy = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    return cv2.remap(image, gx + u, gy + v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def lucas_kanade_dense(
    i0: np.ndarray,
    i1: np.ndarray,
    window: int = 7,
    weighting: Weighting = "gaussian",
    min_eigenvalue: float = 1e-4,
    levels: int = 1,
    iterations: int = 1,
    mask: np.ndarray | None = None,
) -> Flow:
    """Dense Lucas–Kanade flow from ``i0`` to ``i1`` (eqs. (8)–(9)); see the module docstring.

    Parameters
    ----------
    i0, i1:
        Two 2-D frames of the same shape (uint8 → [0, 1]; float used as given).
    window:
        Side of the window Ω in pixels (odd, ≥ 3), at every pyramid level.
    weighting:
        ``"box"`` (W² = 1) or ``"gaussian"`` (W² = Gaussian of that size, OpenCV's default σ).
    min_eigenvalue:
        Pixels with ``λ_min`` at or below this get no flow (``valid`` False).
    levels:
        Pyramid levels (1 = single-level LK, only sub-pixel to ~1-px motions).
    iterations:
        Solves per level, each warping ``i1`` by the flow so far (1 = classic one-step LK; more
        remove the linearisation bias of larger motions).
    mask:
        Optional bool H×W: solve (8) only there; pixels outside are ``valid`` False. The sums
        are filtered over the mask's bounding box plus a margin wider than the filter supports,
        so the values equal the full-frame ones. Used for the single-level, single-iteration
        case (the IR hot pixels); ignored otherwise.
    """
    _check_params(window, weighting, min_eigenvalue, levels)
    a = _as_float(i0, "i0")
    b = _as_float(i1, "i1")
    if a.shape != b.shape:
        raise InputError("i1", f"shape {b.shape} differs from i0's {a.shape}")
    if int(iterations) != iterations or iterations < 1:
        raise InputError("iterations", f"must be an integer ≥ 1, got {iterations}")
    if mask is not None and (not isinstance(mask, np.ndarray) or mask.dtype != np.bool_
                             or mask.shape != a.shape):
        raise InputError("mask", f"expected a bool mask of shape {a.shape}")
    if levels == 1 and iterations == 1:
        return _dense_level(a, b, window, weighting, min_eigenvalue, mask)
    pyr0, pyr1 = [a], [b]
    for _ in range(levels - 1):
        if min(pyr0[-1].shape) < 2 * window:
            break
        pyr0.append(cv2.pyrDown(pyr0[-1]))
        pyr1.append(cv2.pyrDown(pyr1[-1]))
    u = v = None
    flow = None
    for lvl in range(len(pyr0) - 1, -1, -1):
        p0, p1 = pyr0[lvl], pyr1[lvl]
        h, w = p0.shape
        if u is None:
            u = np.zeros((h, w), np.float32)
            v = np.zeros((h, w), np.float32)
        else:
            u = cv2.resize(u, (w, h), interpolation=cv2.INTER_LINEAR) * 2.0
            v = cv2.resize(v, (w, h), interpolation=cv2.INTER_LINEAR) * 2.0
        for _ in range(iterations):
            warped = _warp(p1, u, v)
            flow = _dense_level(p0, warped, window, weighting, min_eigenvalue)
            u = u + flow.u
            v = v + flow.v
    assert flow is not None and u is not None and v is not None
    valid = flow.valid
    return Flow(np.where(valid, u, 0.0).astype(np.float32),
                np.where(valid, v, 0.0).astype(np.float32), valid, flow.min_eig)


@dataclass(frozen=True, eq=False)
class SparseFlow:
    """Flow at points: ``points`` (N×2, x y), ``flow`` (N×2, px/frame; 0 where not ``valid``)."""

    points: np.ndarray
    flow: np.ndarray
    valid: np.ndarray


def lucas_kanade_sparse(
    i0: np.ndarray,
    i1: np.ndarray,
    points: np.ndarray,
    window: int = 15,
    levels: int = 3,
    min_eigenvalue: float = 1e-4,
    iterations: int = 30,
) -> SparseFlow:
    """Pyramidal sparse LK at ``points`` (N×2 x, y) via ``cv2.calcOpticalFlowPyrLK``.

    A point is ``valid`` when OpenCV tracked it (status 1), which includes OpenCV's own
    conditioning test (minimum eigenvalue of the window-averaged structure matrix, on OpenCV's
    internal derivative scale, above ``min_eigenvalue``); else its flow is 0. Float inputs are
    taken as [0, 1] and converted to 8 bits.
    """
    _check_params(window, "box", min_eigenvalue, levels)
    pts = np.asarray(points, np.float32).reshape(-1, 2)
    if pts.size == 0:
        raise InputError("points", "no points given")
    if not np.isfinite(pts).all():
        raise InputError("points", "contains NaN or infinite coordinates")
    a = check_gray(i0, "i0")
    b = check_gray(i1, "i1")
    if a.shape != b.shape:
        raise InputError("i1", f"shape {b.shape} differs from i0's {a.shape}")

    def to8(x: np.ndarray) -> np.ndarray:
        if x.dtype == np.uint8:
            return x
        return np.clip(np.asarray(x, np.float32) * 255.0, 0, 255).astype(np.uint8)

    nxt, status, _err = cv2.calcOpticalFlowPyrLK(
        to8(a), to8(b), pts.reshape(-1, 1, 2), None, winSize=(window, window),
        maxLevel=levels - 1,
        criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, iterations, 0.01),
        flags=cv2.OPTFLOW_LK_GET_MIN_EIGENVALS, minEigThreshold=min_eigenvalue,
    )
    valid = status.reshape(-1).astype(bool)
    flow = (nxt.reshape(-1, 2) - pts) if nxt is not None else np.zeros_like(pts)
    flow = np.where(valid[:, None], flow, 0.0).astype(np.float32)
    return SparseFlow(pts, flow, valid)
