"""Radiometric evidence: the contextual fire test of the satellite active-fire algorithms, and
the documented conversion of linear radiometric counts to temperature (not in the thesis).

**Contextual test** (after Giglio, Descloitres, Justice & Kaufman, "An enhanced contextual fire
detection algorithm for MODIS", *Remote Sensing of Environment* 87 (2003) 273–282, §2.2.4–2.2.5,
kept in Collection 6: Giglio, Schroeder & Justice, RSE 178 (2016) 31–41; and the VIIRS 375 m
product, Schroeder et al., RSE 143 (2014) 85–96). A candidate fire is confirmed when its hottest
temperature ``T`` exceeds the statistics of the *valid background* pixels of a window around it:

    T > μ_b + k·σ_b      and      T − μ_b ≥ ΔT

where the valid background excludes every candidate pixel (potential fires, as MODIS excludes
background fire pixels). The window (square, centred on the candidate's centroid, half-sizes
:data:`HALF_SIZES` px: 3×3 up to 65×65) is grown until it holds at least ``min_valid`` of its
area in valid pixels and at least 8 of them (MODIS: 25 %, 8 pixels, 3×3 → 21×21). A candidate
whose largest window still lacks valid background is *unclassified* and not confirmed — which is
why a large warm roof, which fills its own window, is not a fire, while a small hot spot on a
warm textured background is. Box sums over the valid mask (``cv2.boxFilter``, one pass per
window size) make the test O(pixels · sizes), with no per-candidate loop.

Defaults ``k = 3``, ``ΔT = 10 K`` (MODIS uses 3.5 MAD and 6 K on 4 µm brightness temperature
at 1 km; a UAV pixel sees a much larger fire fraction, so the contrasts are larger).

**Counts → temperature** (:func:`counts_to_celsius`). Radiometric cameras in "TLinear" mode (FLIR
Lepton 3.5, Boson, A-series with TLinear enabled) output ``T[K] = gain · counts + offset``, gain
0.01 K/count (high-resolution) or 0.1 (low-resolution), offset 0. ``ir.counts_to_kelvin =
[gain, offset]`` turns uint16 frames into °C for every IR method. Cameras outputting raw
(non-linear, Planck-curve) counts — as the FLAME-T A35 raw TIFFs do (values ≈ 2,700–11,000,
no Planck constants in the files) — have no such documented conversion here; they stay ``counts``.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import InputError

__all__ = ["HALF_SIZES", "contextual_test", "counts_to_celsius", "celsius_to_counts",
           "KELVIN_OFFSET"]

HALF_SIZES: tuple[int, ...] = (1, 2, 4, 8, 16, 32)
"""Window half-sizes tried in order (window side 2h + 1)."""

KELVIN_OFFSET = 273.15


def counts_to_celsius(counts: np.ndarray, gain: float, offset_k: float = 0.0) -> np.ndarray:
    """Linear radiometric counts → °C (float32): ``gain · counts + offset_k − 273.15``."""
    if not gain > 0:
        raise InputError("ir.counts_to_kelvin", f"gain must be positive, got {gain}")
    c = np.asarray(counts)
    if not np.issubdtype(c.dtype, np.integer):
        raise InputError("radiometric counts", f"expected an integer array, got {c.dtype}")
    return (c.astype(np.float64) * gain + (offset_k - KELVIN_OFFSET)).astype(np.float32)


def celsius_to_counts(celsius: np.ndarray, gain: float, offset_k: float = 0.0,
                      dtype: type = np.uint16) -> np.ndarray:
    """The inverse of :func:`counts_to_celsius`, rounded and clipped to ``dtype``."""
    if not gain > 0:
        raise InputError("ir.counts_to_kelvin", f"gain must be positive, got {gain}")
    info = np.iinfo(dtype)
    c = np.rint((np.asarray(celsius, np.float64) + KELVIN_OFFSET - offset_k) / gain)
    return np.clip(c, info.min, info.max).astype(dtype)


def contextual_test(
    temperature_c: np.ndarray,
    labels: np.ndarray,
    n: int,
    k: float = 3.0,
    min_delta_k: float = 10.0,
    min_valid: float = 0.25,
    half_sizes: tuple[int, ...] = HALF_SIZES,
) -> np.ndarray:
    """Confirm candidates 1…n of ``labels`` on the °C map (module docstring): a bool vector of
    length n (True = hotter than its valid background by k·σ and by ΔT kelvin)."""
    t = np.asarray(temperature_c, np.float32)
    if t.ndim != 2 or labels.shape != t.shape:
        raise InputError("contextual test", f"temperature {t.shape} and labels {labels.shape} "
                         "must be the same 2-D shape")
    if n == 0:
        return np.zeros(0, bool)
    if not k >= 0 or not min_delta_k >= 0 or not 0 < min_valid <= 1:
        raise InputError("contextual test", "needs k ≥ 0, ΔT ≥ 0 and min_valid in (0, 1]")
    lab = labels.ravel()
    idx = np.nonzero(lab)[0]
    ids = lab[idx]
    peak = np.full(n + 1, -np.inf)
    np.maximum.at(peak, ids, t.ravel()[idx].astype(np.float64))
    h, w = t.shape
    ys, xs = np.divmod(idx, w)
    cnt = np.bincount(ids, minlength=n + 1).astype(np.float64)
    cy = np.rint(np.bincount(ids, ys, n + 1) / np.maximum(cnt, 1)).astype(np.int64)[1:]
    cx = np.rint(np.bincount(ids, xs, n + 1) / np.maximum(cnt, 1)).astype(np.int64)[1:]
    valid = (labels == 0) & np.isfinite(t)
    v = valid.astype(np.float64)
    tv = np.where(valid, t, 0).astype(np.float64)
    mean = np.full(n, np.nan)
    std = np.full(n, np.nan)
    done = np.zeros(n, bool)
    for hs in half_sizes:
        if done.all():
            break
        size = (2 * hs + 1, 2 * hs + 1)
        args = dict(ddepth=-1, ksize=size, normalize=False, borderType=cv2.BORDER_CONSTANT)
        nv = cv2.boxFilter(v, **args)[cy, cx]
        s1 = cv2.boxFilter(tv, **args)[cy, cx]
        s2 = cv2.boxFilter(tv * tv, **args)[cy, cx]
        # the part of the window inside the image
        area = ((np.minimum(cy + hs, h - 1) - np.maximum(cy - hs, 0) + 1)
                * (np.minimum(cx + hs, w - 1) - np.maximum(cx - hs, 0) + 1))
        ok = ~done & (nv >= 8) & (nv >= min_valid * area)
        m = s1[ok] / nv[ok]
        mean[ok] = m
        std[ok] = np.sqrt(np.maximum(s2[ok] / nv[ok] - m * m, 0.0))
        done |= ok
    p = peak[1:]
    with np.errstate(invalid="ignore"):
        return done & (p > mean + k * std) & (p - mean >= min_delta_k)
