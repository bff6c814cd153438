"""Clean-up by mathematical morphology: the opening of eq. (25).

``mask ⊖ C ⊕ C`` — erosion then dilation with the structuring element C — removes specks smaller
than C and keeps the shape of larger regions.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

from ..errors import InputError
from ..validate import check_mask

__all__ = ["structuring_element", "opening", "closing"]

Shape = Literal["ellipse", "rect", "cross"]
_SHAPES = {"ellipse": cv2.MORPH_ELLIPSE, "rect": cv2.MORPH_RECT, "cross": cv2.MORPH_CROSS}


def structuring_element(size: int = 3, shape: Shape = "ellipse") -> np.ndarray:
    """The structuring element C of (25): a ``size``×``size`` uint8 kernel of the given shape."""
    if int(size) != size or size < 1:
        raise InputError("structuring element size", f"must be a positive integer, got {size}")
    if shape not in _SHAPES:
        raise InputError("structuring element shape", f"must be one of {sorted(_SHAPES)}")
    return cv2.getStructuringElement(_SHAPES[shape], (int(size), int(size)))


def opening(mask: np.ndarray, size: int = 3, shape: Shape = "ellipse") -> np.ndarray:
    """Opening (25): erosion then dilation of a bool mask by C; returns a bool mask.

    ``size`` = 1 returns the mask unchanged.
    """
    check_mask(mask)
    if size == 1:
        return mask.copy()
    kernel = structuring_element(size, shape)
    out = cv2.morphologyEx(mask.view(np.uint8), cv2.MORPH_OPEN, kernel)
    return out.astype(bool)


def closing(mask: np.ndarray, size: int = 3, shape: Shape = "ellipse") -> np.ndarray:
    """Closing: dilation then erosion (fills small holes); not in the thesis, offered for tools."""
    check_mask(mask)
    if size == 1:
        return mask.copy()
    kernel = structuring_element(size, shape)
    return cv2.morphologyEx(mask.view(np.uint8), cv2.MORPH_CLOSE, kernel).astype(bool)
