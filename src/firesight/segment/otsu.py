"""Otsu's threshold (spec §5, eqs. (44)–(50)), our own implementation.

For a histogram ``p(i)`` over ``L`` levels and a threshold ``t`` (class 0 = levels ``< t``):
``ω0 = Σ_{i<t} p(i)``, ``ω1 = 1 − ω0``, class means ``μ0``, ``μ1`` and the between-class
variance ``σ_b²(t) = ω0·ω1·(μ0 − μ1)²``. The chosen ``T`` maximises σ_b² — equivalently minimises
the intra-class variance (44). The mask of hot pixels is ``α = A > T`` … with the convention here
that ``A ≥ T`` is class 1 (levels at or above the threshold), i.e. ``α = A ≥ T`` on integer levels
is the same set as ``A > T − 1``.

References
----------
Otsu, N. (1979). A threshold selection method from gray-level histograms. *IEEE Trans. SMC* 9(1).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..validate import check_gray

__all__ = ["otsu_threshold", "otsu_threshold_bruteforce", "between_class_variance"]


def _histogram(image: np.ndarray, levels: int) -> np.ndarray:
    img = check_gray(image)
    if levels < 2:
        raise InputError("levels", f"need at least 2 levels, got {levels}")
    if not np.issubdtype(img.dtype, np.integer):
        raise InputError("image", f"Otsu needs integer levels (quantise first), got {img.dtype}")
    lo, hi = int(img.min()), int(img.max())
    if lo < 0 or hi >= levels:
        raise InputError("image", f"values must lie in [0, {levels - 1}], got [{lo}, {hi}]")
    return np.bincount(img.ravel(), minlength=levels).astype(np.float64)


TIE = 1e-12
"""Relative tolerance under which two σ_b² values are a tie (:func:`otsu_threshold`)."""


def between_class_variance(hist: np.ndarray) -> np.ndarray:
    """``σ_b²(t)`` for every threshold ``t = 0 … L`` (class 0 = levels ``< t``); 0 where a class
    is empty."""
    hist = np.asarray(hist, np.float64)
    p = hist / hist.sum()
    levels = np.arange(p.size, dtype=np.float64)
    omega0 = np.concatenate([[0.0], np.cumsum(p)])
    mu_cum = np.concatenate([[0.0], np.cumsum(p * levels)])
    mu_total = mu_cum[-1]
    omega1 = 1.0 - omega0
    with np.errstate(invalid="ignore", divide="ignore"):
        mu0 = mu_cum / omega0
        mu1 = (mu_total - mu_cum) / omega1
        sb = omega0 * omega1 * (mu0 - mu1) ** 2
    sb[(omega0 <= 1e-15) | (omega1 <= 1e-15)] = 0.0
    return np.nan_to_num(sb)


def otsu_threshold(image: np.ndarray, levels: int = 256) -> int:
    """Otsu's threshold ``T`` of an integer image on ``[0, levels)``: class 1 is ``image ≥ T``.

    Vectorised over all thresholds by cumulative sums. Ties (a plateau of equal σ_b²) resolve to
    the first maximum: values within a relative 1e-12 of the largest count as equal, so the
    rounding of the cumulative sums cannot pick the later of two equal thresholds (a histogram
    symmetric about a level has two). A constant image returns its value + 1 (nothing above
    the threshold).
    """
    hist = _histogram(image, levels)
    sb = between_class_variance(hist)
    best = sb.max()
    if best <= 0:
        return int(np.flatnonzero(hist)[-1]) + 1
    return int(np.flatnonzero(sb >= best - TIE * best)[0])


def otsu_threshold_bruteforce(image: np.ndarray, levels: int = 256) -> int:
    """Reference: try every threshold, compute ω, μ of both classes directly, keep the best."""
    img = check_gray(image).ravel().astype(np.int64)
    best_t, best = None, -1.0
    for t in range(levels + 1):
        c0, c1 = img[img < t], img[img >= t]
        if c0.size == 0 or c1.size == 0:
            continue
        w0, w1 = c0.size / img.size, c1.size / img.size
        sb = w0 * w1 * (c0.mean() - c1.mean()) ** 2
        if sb > best + 1e-12 * max(best, 1.0):
            best, best_t = sb, t
    return int(img.max()) + 1 if best_t is None else best_t
