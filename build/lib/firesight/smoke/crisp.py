"""Crisp smoke-colour rules of the thesis (spec §7, eqs. (57)–(59)).

Smoke is grey: its R, G, B are nearly equal, so the largest pairwise channel difference
``Ts = max(|R−G|, |G−B|, |R−B|)`` (58) stays below ``T_max`` (57); and its HSI intensity lies in
a light-grey band ``[I_L1, I_L2]`` or a dark-grey band ``[I_D1, I_D2]`` (59).

``max(|R−G|, |G−B|, |R−B|)`` equals ``max(R,G,B) − min(R,G,B)`` (the largest pairwise gap of three
numbers is the gap between the extremes), which is how it is computed here.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError
from ..validate import check_rgb

__all__ = ["CrispRule", "smoke_inputs", "rgb_spread", "intensity_levels", "crisp_smoke_mask"]


_THIRDS = ((np.arange(766) + 1) // 3).astype(np.uint8)  # R+G+B → round((R+G+B)/3)


def _planes(image: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    img = check_rgb(image)
    r, g, b = cv2.split(np.ascontiguousarray(img))
    return r, g, b


def _spread(r: np.ndarray, g: np.ndarray, b: np.ndarray) -> np.ndarray:
    return cv2.subtract(cv2.max(cv2.max(r, g), b), cv2.min(cv2.min(r, g), b))


def _intensity(r: np.ndarray, g: np.ndarray, b: np.ndarray) -> np.ndarray:
    total = r.astype(np.uint16)
    total += g
    total += b
    return _THIRDS[total]


def rgb_spread(image: np.ndarray) -> np.ndarray:
    """``Ts`` of (58) on 0–255 as ``uint8``: the maximum absolute difference between channels."""
    return _spread(*_planes(image))


def intensity_levels(image: np.ndarray) -> np.ndarray:
    """HSI intensity ``I = (R+G+B)/3`` (eq. (1)) on 0–255, rounded to the nearest integer level
    (``uint8``; at most 1/3 level from the exact value). Integer levels let the fuzzy system run
    from a 256×256 look-up table (:mod:`firesight.smoke.fuzzy`)."""
    return _intensity(*_planes(image))


def smoke_inputs(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two inputs of the fuzzy smoke system: ``(I, Ts)``, both ``uint8`` H×W on 0–255."""
    planes = _planes(image)
    return _intensity(*planes), _spread(*planes)


@dataclass(frozen=True)
class CrispRule:
    """Thresholds of (57)–(59). ``dark = False`` uses only the light-grey band (the fuzzy system
    of the thesis models light-grey smoke, ``[I_L1, I_L2] = [150, 255]``)."""

    t_max: float = 30.0
    i_l1: float = 150.0
    i_l2: float = 255.0
    i_d1: float = 50.0
    i_d2: float = 110.0
    dark: bool = False

    def __post_init__(self) -> None:
        if self.t_max < 0:
            raise InputError("t_max", f"must be ≥ 0, got {self.t_max}")
        if not self.i_l1 <= self.i_l2:
            raise InputError("i_l1", f"light band needs i_l1 ≤ i_l2, got {self.i_l1} > {self.i_l2}")
        if not self.i_d1 <= self.i_d2:
            raise InputError("i_d1", f"dark band needs i_d1 ≤ i_d2, got {self.i_d1} > {self.i_d2}")


def crisp_smoke_mask(image: np.ndarray, rule: CrispRule | None = None) -> np.ndarray:
    """Bool H×W mask of pixels passing (57) and (59): ``Ts ≤ T_max`` and I in a grey band.

    Intensity here is exact ``(R+G+B)/3`` (not rounded)."""
    rule = rule or CrispRule()
    img = check_rgb(image)
    ts = rgb_spread(img)
    i = img.sum(axis=2, dtype=np.uint16).astype(np.float32) / 3.0
    grey = (i >= rule.i_l1) & (i <= rule.i_l2)
    if rule.dark:
        grey |= (i >= rule.i_d1) & (i <= rule.i_d2)
    return (ts <= rule.t_max) & grey
