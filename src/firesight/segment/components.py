"""Per-label boxes and areas from a mask's foreground pixel list (not in the thesis; shared by
the blob counter and the thermal spot finder).

Taking statistics from the foreground pixels (``np.minimum.at`` / ``np.maximum.at`` /
``np.bincount``) instead of ``cv2.connectedComponentsWithStats``, which visits every pixel of
the frame, is several times faster on a sparse mask; the values equal OpenCV's for every label
≥ 1.
"""

from __future__ import annotations

import numpy as np

__all__ = ["foreground", "box_stats"]


def foreground(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(idx, ys, xs)``: flat indices and coordinates of the nonzero pixels of a 2-D mask, in
    row-major order (as ``np.nonzero``)."""
    idx = np.flatnonzero(mask if mask.dtype == np.bool_ else mask != 0)  # bool: ≈ 7× faster
    ys, xs = np.divmod(idx, mask.shape[1])
    return idx, ys, xs


def box_stats(ids: np.ndarray, ys: np.ndarray, xs: np.ndarray, n: int,
              shape: tuple[int, int]) -> np.ndarray:
    """``x, y, w, h, area`` (n × 5, int64) of the labels 1…n−1 of the pixels ``(ys, xs)`` with
    labels ``ids`` (row 0 and labels without pixels: zeros)."""
    stats = np.zeros((n, 5), np.int64)
    if n <= 1 or not len(ids):
        return stats
    h, w = shape
    x0 = np.full(n, w, np.int64)
    np.minimum.at(x0, ids, xs)
    x1 = np.full(n, -1, np.int64)
    np.maximum.at(x1, ids, xs)
    y0 = np.full(n, h, np.int64)
    np.minimum.at(y0, ids, ys)
    y1 = np.full(n, -1, np.int64)
    np.maximum.at(y1, ids, ys)
    area = np.bincount(ids, minlength=n)
    has = area > 0
    has[0] = False
    stats[has, 0] = x0[has]
    stats[has, 1] = y0[has]
    stats[has, 2] = x1[has] - x0[has] + 1
    stats[has, 3] = y1[has] - y0[has] + 1
    stats[has, 4] = area[has]
    return stats
