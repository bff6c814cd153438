"""The blob counter (spec §4): connected components of a mask → :class:`~firesight.types.Blob`."""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import InputError
from ..types import Blob
from ..validate import check_mask

__all__ = ["count_blobs", "label_blobs", "blob_labels"]


def blob_labels(
    mask: np.ndarray, connectivity: int = 8
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """OpenCV connected components with stats: ``(n, labels, stats, centroids)`` (label 0 = bg)."""
    check_mask(mask)
    if connectivity not in (4, 8):
        raise InputError("connectivity", f"must be 4 or 8, got {connectivity}")
    m = mask.view(np.uint8)
    if not m.any():  # what OpenCV returns for an empty mask, without the labelling pass
        h, w = m.shape
        return (1, np.zeros((h, w), np.int32), np.array([[0, 0, w, h, w * h]], np.int32),
                np.array([[(w - 1) / 2.0, (h - 1) / 2.0]]))
    return cv2.connectedComponentsWithStats(m, connectivity=connectivity, ltype=cv2.CV_32S)


def label_blobs(
    mask: np.ndarray, min_area: int = 1, connectivity: int = 8
) -> tuple[list[Blob], np.ndarray]:
    """:func:`count_blobs` plus the component image its labels refer to (one labelling pass)."""
    n, labels, stats, cents = blob_labels(mask, connectivity)
    blobs = []
    for k in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[k])
        if area >= min_area:
            blobs.append(Blob(k, area, (x, y, w, h), (float(cents[k, 0]), float(cents[k, 1]))))
    blobs.sort(key=lambda b: -b.area)
    return blobs, labels


def count_blobs(mask: np.ndarray, min_area: int = 1, connectivity: int = 8) -> list[Blob]:
    """Connected components of ``mask`` with area ≥ ``min_area`` pixels, largest first.

    Each blob has its label in the component image, area (pixels), bbox ``(x, y, w, h)`` and
    centroid ``(x, y)`` in pixels.
    """
    return label_blobs(mask, min_area, connectivity)[0]
