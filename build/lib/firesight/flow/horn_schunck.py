"""Horn–Schunck optical flow (spec §3, eqs. (4)–(7)) — the "artificial" flow of the camera motion.

Minimises ``∬ (I_x u + I_y v + I_t)² + α²(|∇u|² + |∇v|²)`` by the Jacobi iteration (7)::

    u ← ū − I_x (I_x ū + I_y v̄ + I_t) / (α² + I_x² + I_y²)
    v ← v̄ − I_y (I_x ū + I_y v̄ + I_t) / (α² + I_x² + I_y²)

where ū, v̄ are Horn & Schunck's neighbourhood (Laplacian-kernel) averages, computed for the whole
image at once with ``cv2.filter2D``. The derivatives are Horn & Schunck's estimates averaged over
the 2×2×2 cube of the two frames. A warm start (``u0``, ``v0``, e.g. the previous frame's flow)
replaces the zero start.

The linearisation (4) holds for displacements of about a pixel, so the camera flow is computed on
a coarse pyramid level (``level`` halvings by ``cv2.pyrDown``): a 4 px pan at full resolution is
a 1 px pan at level 2, and the iteration costs 1/16 as much. :func:`horn_schunck` scales the flow
back to the input resolution; :func:`horn_schunck_coarse` returns it at the coarse level (in
full-resolution pixels per frame), which is all the motion rule (24) needs.

Images: 2-D arrays (any numeric dtype; uint8 is read as 0–255 and scaled to [0, 1]).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..config.motion import HSConfig
from ..errors import InputError
from ..validate import check_gray

__all__ = [
    "HS_AVERAGE_KERNEL",
    "hs_derivatives",
    "horn_schunck_level",
    "horn_schunck_coarse",
    "horn_schunck",
    "pyramid_down",
]

HS_AVERAGE_KERNEL = np.array(
    [[1 / 12, 1 / 6, 1 / 12], [1 / 6, 0.0, 1 / 6], [1 / 12, 1 / 6, 1 / 12]], np.float32
)
"""Horn & Schunck's neighbourhood-average kernel (the ū of (7)); ``ū − u`` ∝ the Laplacian."""

_KX = np.array([[-1.0, 1.0], [-1.0, 1.0]], np.float32) * 0.25
_KY = np.array([[-1.0, -1.0], [1.0, 1.0]], np.float32) * 0.25
_KT = np.ones((2, 2), np.float32) * 0.25

_HS = HSConfig()  # α and the sweep count default to the [motion.hs] section's


def _as_float(image: np.ndarray, name: str) -> np.ndarray:
    check_gray(image, name)
    if image.dtype == np.uint8:
        return image.astype(np.float32) * np.float32(1 / 255)
    return image.astype(np.float32, copy=False)


def _check_pair(i0: np.ndarray, i1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = _as_float(i0, "frame0")
    b = _as_float(i1, "frame1")
    if a.shape != b.shape:
        raise InputError("frame1", f"size {b.shape} differs from frame0's {a.shape}")
    return a, b


def pyramid_down(image: np.ndarray, level: int) -> np.ndarray:
    """``level`` successive ``cv2.pyrDown`` halvings of a float32 image (level 0 = unchanged)."""
    if int(level) != level or level < 0:
        raise InputError("level", f"must be a non-negative integer, got {level}")
    out = image
    for _ in range(int(level)):
        if min(out.shape[:2]) < 4:
            raise InputError("level", f"image of shape {image.shape} too small for level {level}")
        out = cv2.pyrDown(out)
    return out


def hs_derivatives(
    i0: np.ndarray, i1: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Horn & Schunck's ``(I_x, I_y, I_t)``: first differences averaged over the 2×2×2 cube."""
    a, b = _check_pair(i0, i1)
    border = cv2.BORDER_REPLICATE
    ix = cv2.filter2D(a, -1, _KX, anchor=(0, 0), borderType=border)
    ix += cv2.filter2D(b, -1, _KX, anchor=(0, 0), borderType=border)
    iy = cv2.filter2D(a, -1, _KY, anchor=(0, 0), borderType=border)
    iy += cv2.filter2D(b, -1, _KY, anchor=(0, 0), borderType=border)
    it = cv2.filter2D(b - a, -1, _KT, anchor=(0, 0), borderType=border)
    return ix, iy, it


def horn_schunck_level(
    i0: np.ndarray,
    i1: np.ndarray,
    alpha: float = _HS.alpha,
    n_iter: int = _HS.iter,
    u0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Horn–Schunck (5)–(7) at the images' own resolution: ``n_iter`` Jacobi sweeps.

    ``alpha`` is the smoothness weight α of (5) in intensity units (images in [0, 1]); ``u0``,
    ``v0`` warm-start the iteration. Returns float32 ``(u, v)`` in pixels per frame.
    """
    if not alpha > 0:
        raise InputError("alpha", f"must be positive, got {alpha}")
    if int(n_iter) != n_iter or n_iter < 0:
        raise InputError("n_iter", f"must be a non-negative integer, got {n_iter}")
    ix, iy, it = hs_derivatives(i0, i1)
    shape = ix.shape
    u = np.zeros(shape, np.float32) if u0 is None else _warm(u0, shape, "u0")
    v = np.zeros(shape, np.float32) if v0 is None else _warm(v0, shape, "v0")
    inv = 1.0 / (np.float32(alpha) ** 2 + ix * ix + iy * iy)
    ixn = ix * inv
    iyn = iy * inv
    border = cv2.BORDER_REPLICATE
    for _ in range(int(n_iter)):
        ub = cv2.filter2D(u, -1, HS_AVERAGE_KERNEL, borderType=border)
        vb = cv2.filter2D(v, -1, HS_AVERAGE_KERNEL, borderType=border)
        r = ix * ub
        r += iy * vb
        r += it
        u = ub - ixn * r
        v = vb - iyn * r
    return u, v


def _warm(w: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
    if not isinstance(w, np.ndarray) or w.shape != shape:
        raise InputError(name, f"warm start must have shape {shape}, got {getattr(w, 'shape', w)}")
    return w.astype(np.float32, copy=True)


def horn_schunck_coarse(
    i0: np.ndarray,
    i1: np.ndarray,
    level: int = 2,
    alpha: float = _HS.alpha,
    n_iter: int = _HS.iter,
    u0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Horn–Schunck on pyramid level ``level``; flow at that level, in **full-resolution** pixels.

    A warm start ``u0, v0`` is given at the coarse level, in full-resolution pixels (i.e. the
    previous call's output).
    """
    a, b = _check_pair(i0, i1)
    a = pyramid_down(a, level)
    b = pyramid_down(b, level)
    s = np.float32(2.0 ** level)
    u0 = None if u0 is None else u0 / s
    v0 = None if v0 is None else v0 / s
    u, v = horn_schunck_level(a, b, alpha, n_iter, u0, v0)
    return u * s, v * s


def horn_schunck(
    i0: np.ndarray,
    i1: np.ndarray,
    level: int = 0,
    alpha: float = _HS.alpha,
    n_iter: int = _HS.iter,
    u0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Horn–Schunck flow ``(u, v)`` (float32, pixels per frame) at the input resolution.

    With ``level`` > 0 the iteration runs on the coarse level and the flow is resized back
    (bilinear) and scaled by ``2**level``. ``u0, v0`` (input resolution) warm-start it.
    """
    a, _ = _check_pair(i0, i1)
    h, w = a.shape
    if level == 0:
        return horn_schunck_level(i0, i1, alpha, n_iter, u0, v0)
    cshape = pyramid_down(a, level).shape
    cu0 = cv2.resize(u0, cshape[::-1], interpolation=cv2.INTER_AREA) if u0 is not None else None
    cv0 = cv2.resize(v0, cshape[::-1], interpolation=cv2.INTER_AREA) if v0 is not None else None
    if (u0 is None) != (v0 is None):
        raise InputError("u0, v0", "give both warm-start components or neither")
    u, v = horn_schunck_coarse(i0, i1, level, alpha, n_iter, cu0, cv0)
    up = cv2.INTER_LINEAR
    return cv2.resize(u, (w, h), interpolation=up), cv2.resize(v, (w, h), interpolation=up)
