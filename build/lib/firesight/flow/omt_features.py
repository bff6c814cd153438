"""OMT region features (spec §3, eqs. (20)–(23)): transport energy f1 and source matching f2.

Over an image region Ω with OMT flow ``u = (u, v)`` and mass I:

- essential pixels ``Ω_e = {‖u‖ > c·max_Ω ‖u‖}``, ``0 ≤ c < 1`` (20);
- ``f1 = mean_{Ω_e} (I/2)·‖u‖²`` — the transport energy per pixel (21);
- ``u_T(x, y) = exp(−√(x² + y²))·(x, y)`` on a ``(2r+1)²`` centred grid (22);
  ``f2 = max_Ω |u_T ∗ (u/‖u‖) + v_T ∗ (v/‖u‖)|`` — how well an ideal source matches (23).

A rigid translation has parallel unit vectors, and the antisymmetric template sums to 0 against a
constant field, so f2 ≈ 0; a source (outward radial flow) matches the template, so f2 peaks.
Pixels with ‖u‖ = 0 contribute a zero unit vector. Both features are 0 on an empty region or a
zero flow.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from ..errors import InputError
from ..validate import check_mask

__all__ = ["essential_pixels", "source_template", "transport_energy", "source_matching",
           "omt_features"]


def _check_flow(u: np.ndarray, v: np.ndarray) -> None:
    for name, a in (("u", u), ("v", v)):
        if not isinstance(a, np.ndarray) or a.ndim != 2:
            raise InputError(name, f"expected a 2-D flow component, got {getattr(a, 'shape', a)}")
    if u.shape != v.shape:
        raise InputError("v", f"shape {v.shape} differs from u's {u.shape}")


def _check_c(c: float) -> None:
    if not 0.0 <= c < 1.0:
        raise InputError("c", f"essential-pixel fraction must be in [0, 1), got {c}")


def essential_pixels(
    u: np.ndarray, v: np.ndarray, region: np.ndarray | None = None, c: float = 0.1,
    quantile: float = 1.0,
) -> np.ndarray:
    """Ω_e of (20): bool mask of pixels in ``region`` with ``‖u‖ > c·max_region ‖u‖``.

    A zero flow has no essential pixels (the inequality is strict). ``quantile`` < 1 replaces
    the max by that quantile of ‖u‖ over the region (robust to a few outlier vectors; not in the
    thesis, used by ``visible-plus``).
    """
    _check_flow(u, v)
    _check_c(c)
    mag = np.hypot(u, v)
    if region is None:
        region = np.ones(u.shape, bool)
    else:
        check_mask(region, "region")
        if region.shape != u.shape:
            raise InputError("region", f"shape {region.shape} differs from the flow {u.shape}")
    if not region.any():
        return np.zeros(u.shape, bool)
    vals = mag[region]
    top = float(vals.max()) if quantile >= 1.0 else float(np.quantile(vals, quantile))
    return region & (mag > c * top)


@lru_cache(maxsize=8)
def source_template(radius: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The source template (22) on the grid ``x, y ∈ {−r, …, r}``: ``(u_T, v_T)`` float32."""
    if int(radius) != radius or radius < 1:
        raise InputError("radius", f"must be a positive integer, got {radius}")
    y, x = np.mgrid[-radius:radius + 1, -radius:radius + 1].astype(np.float32)
    g = np.exp(-np.sqrt(x * x + y * y))
    ut, vt = g * x, g * y
    ut.setflags(write=False)
    vt.setflags(write=False)
    return ut, vt


def transport_energy(
    u: np.ndarray, v: np.ndarray, mass: np.ndarray, region: np.ndarray | None = None,
    c: float = 0.1,
) -> float:
    """f1 (21): mean over Ω_e of ``(I/2)·‖u‖²`` (0 when Ω_e is empty)."""
    ess = essential_pixels(u, v, region, c)
    if mass.shape != u.shape:
        raise InputError("mass", f"shape {mass.shape} differs from the flow {u.shape}")
    if not ess.any():
        return 0.0
    e = 0.5 * mass[ess] * (u[ess] ** 2 + v[ess] ** 2)
    return float(e.mean(dtype=np.float64))


def source_matching(
    u: np.ndarray, v: np.ndarray, region: np.ndarray | None = None, radius: int = 3
) -> float:
    """f2 (22)–(23): ``max_Ω |u_T ∗ û + v_T ∗ v̂|`` with ``(û, v̂) = u/‖u‖`` (0 where ‖u‖ = 0).

    ∗ is 2-D convolution with zero padding (|·| makes the kernel flip's sign irrelevant).
    """
    _check_flow(u, v)
    mag = np.hypot(u, v)
    safe = np.where(mag > 0, mag, 1.0)
    uh = np.where(mag > 0, u / safe, 0.0).astype(np.float32)
    vh = np.where(mag > 0, v / safe, 0.0).astype(np.float32)
    ut, vt = source_template(radius)
    # filter2D correlates; convolution = correlation with the flipped kernel.
    b = cv2.BORDER_CONSTANT
    resp = cv2.filter2D(uh, -1, ut[::-1, ::-1].copy(), borderType=b)
    resp += cv2.filter2D(vh, -1, vt[::-1, ::-1].copy(), borderType=b)
    resp = np.abs(resp)
    if region is None:
        return float(resp.max())
    check_mask(region, "region")
    if region.shape != u.shape:
        raise InputError("region", f"shape {region.shape} differs from the flow {u.shape}")
    return float(resp[region].max()) if region.any() else 0.0


def omt_features(
    u: np.ndarray, v: np.ndarray, mass: np.ndarray, region: np.ndarray | None = None,
    c: float = 0.1, radius: int = 3,
) -> dict[str, float]:
    """``{"f1": …, "f2": …}`` of a region (the descriptors Kolesov fed to a classifier)."""
    return {
        "f1": transport_energy(u, v, mass, region, c),
        "f2": source_matching(u, v, region, radius),
    }
