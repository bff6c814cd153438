"""Hot objects by Otsu's threshold (spec §5, eqs. (44)–(50)).

The threshold ``T`` is :func:`firesight.segment.otsu.otsu_threshold` of the 8-bit intensity A
(quantised to ``levels`` grey levels when fewer than 256). The hot mask is ``α = A ≥ T`` (49)
(the Otsu module's convention: class 1 = levels at or above T, i.e. ``A > T − 1``) and the hot
image is ``β = A·α`` (50). When the frame is radiometric (°C), an optional absolute floor keeps
only pixels at or above ``min_temperature_c`` in α — Otsu always splits the histogram in two, even
when nothing in the frame is hot; the floor stops a cool scene from producing "hot" objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..segment.otsu import otsu_threshold
from ..validate import check_gray

__all__ = ["HotObjects", "hot_objects"]


@dataclass(frozen=True, eq=False)
class HotObjects:
    """Otsu threshold ``threshold`` (on the ``levels``-level scale), α mask ``alpha`` (bool) and
    hot image ``beta`` (uint8, A where α else 0)."""

    threshold: int
    levels: int
    alpha: np.ndarray
    beta: np.ndarray


def hot_objects(
    intensity: np.ndarray,
    levels: int = 256,
    temperature_c: np.ndarray | None = None,
    min_temperature_c: float = -math.inf,
    passes: int = 1,
) -> HotObjects:
    """α and β of (49)–(50) for a uint8 thermal intensity image (module docstring).

    ``passes`` > 1 re-applies Otsu to the levels of the hot class (not in the thesis; for small
    hot targets); it stops early when the hot class has a single level.
    """
    a = check_gray(intensity, "thermal intensity")
    if a.dtype != np.uint8:
        raise InputError("thermal intensity", f"expected uint8, got {a.dtype}")
    if not 2 <= levels <= 256:
        raise InputError("levels", f"must be in [2, 256], got {levels}")
    q = a if levels == 256 else (a.astype(np.uint16) * levels >> 8).astype(np.uint8)
    t = otsu_threshold(q, levels)
    alpha = q >= t
    for _ in range(passes - 1):
        upper = q[alpha]
        if upper.size < 2 or upper.min() == upper.max():
            break
        t = otsu_threshold(upper.reshape(1, -1), levels)
        alpha = q >= t
    if temperature_c is not None and min_temperature_c > -math.inf:
        if temperature_c.shape != a.shape:
            raise InputError("temperature_c", f"shape {temperature_c.shape} differs from the "
                             f"intensity's {a.shape}")
        alpha &= temperature_c >= min_temperature_c
    beta = a * alpha
    return HotObjects(t, levels, alpha, beta)
