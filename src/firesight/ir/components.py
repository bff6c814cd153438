"""Connected components of a sparse mask with their boxes and areas, computed from the mask's
foreground pixels only (not in the thesis; a speed kernel of ``ir-plus`` / ``ir-learned``).

``cv2.connectedComponentsWithStats`` updates its statistics pixel by pixel over the whole frame
(≈ 5× the labelling itself on a 640×512 frame); a thermal candidate mask has a few thousand
foreground pixels. :func:`components` labels with ``cv2.connectedComponents`` and takes the
boxes and areas from the foreground pixel list (``np.flatnonzero``, row-major — the order
``np.nonzero`` gives, far faster on a 2-D array), with ``np.minimum.at`` / ``np.maximum.at`` /
``np.bincount``. The statistics equal OpenCV's for every label ≥ 1 (label 0, the background,
gets zeros); the pixel list is handed on to the callers, which need it anyway.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..segment.components import box_stats, foreground

__all__ = ["Components", "components", "labelled", "box_stats", "foreground"]


@dataclass(frozen=True, eq=False)
class Components:
    """``n`` labels (0 = background) of ``labels`` (int32 H×W); ``stats`` (n × 5, int64: ``x, y,
    w, h, area`` as ``cv2.CC_STAT_*``; row 0 zeros); the foreground pixels ``idx``, ``ys``,
    ``xs`` (row-major) and their labels ``ids``."""

    n: int
    labels: np.ndarray
    stats: np.ndarray
    idx: np.ndarray
    ys: np.ndarray
    xs: np.ndarray
    ids: np.ndarray


def labelled(mask: np.ndarray, connectivity: int = 8
             ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(n, labels, idx, ys, xs, ids)``: ``cv2.connectedComponents`` of ``mask`` and its
    foreground pixels with their labels (no statistics)."""
    m = mask.view(np.uint8)
    n, lab = cv2.connectedComponents(m, connectivity=connectivity, ltype=cv2.CV_32S)
    idx, ys, xs = foreground(mask)
    return n, lab, idx, ys, xs, lab.ravel()[idx]


def components(mask: np.ndarray, connectivity: int = 8) -> Components:
    """Connected components of the bool (or 0/1 uint8) ``mask`` (module docstring)."""
    n, lab, idx, ys, xs, ids = labelled(mask, connectivity)
    return Components(n, lab, box_stats(ids, ys, xs, n, lab.shape), idx, ys, xs, ids)
