"""Input checks shared by every public function that takes an image or a mask."""

from __future__ import annotations

import numpy as np

from .errors import InputError

__all__ = ["check_rgb", "check_gray", "check_mask", "to_float01"]


def check_rgb(image: object, name: str = "image") -> np.ndarray:
    """Return ``image`` if it is a non-empty ``uint8`` H×W×3 RGB array, else raise InputError."""
    if not isinstance(image, np.ndarray):
        raise InputError(name, f"expected a numpy array, got {type(image).__name__}")
    if image.ndim != 3 or image.shape[2] != 3:
        raise InputError(name, f"expected shape (H, W, 3) RGB, got {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise InputError(name, f"empty image of shape {image.shape}")
    if image.dtype != np.uint8:
        raise InputError(name, f"expected dtype uint8 (0-255 RGB), got {image.dtype}")
    return image


def check_gray(image: object, name: str = "image") -> np.ndarray:
    """Return ``image`` if it is a non-empty, finite 2-D numeric array, else raise InputError."""
    if not isinstance(image, np.ndarray):
        raise InputError(name, f"expected a numpy array, got {type(image).__name__}")
    if image.ndim != 2:
        raise InputError(name, f"expected a 2-D (H, W) array, got shape {image.shape}")
    if image.size == 0:
        raise InputError(name, f"empty image of shape {image.shape}")
    if not (np.issubdtype(image.dtype, np.integer) or np.issubdtype(image.dtype, np.floating)):
        raise InputError(name, f"expected a numeric dtype, got {image.dtype}")
    if np.issubdtype(image.dtype, np.floating) and not np.isfinite(image).all():
        raise InputError(name, "contains NaN or infinite values")
    return image


def check_mask(mask: object, name: str = "mask") -> np.ndarray:
    """Return ``mask`` if it is a non-empty 2-D ``bool`` array, else raise InputError."""
    if not isinstance(mask, np.ndarray):
        raise InputError(name, f"expected a numpy array, got {type(mask).__name__}")
    if mask.ndim != 2 or mask.size == 0:
        raise InputError(name, f"expected a non-empty 2-D mask, got shape {mask.shape}")
    if mask.dtype != np.bool_:
        raise InputError(name, f"expected dtype bool, got {mask.dtype}")
    return mask


def to_float01(image: np.ndarray, dtype: type = np.float32) -> np.ndarray:
    """uint8 RGB (checked) → float array in [0, 1] of the given dtype."""
    return check_rgb(image).astype(dtype) * dtype(1.0 / 255.0)
