"""The blob counter (spec §4): connected components of a mask → :class:`~firesight.types.Blob`."""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import InputError
from ..segment.components import box_stats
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
    idx = np.flatnonzero(mask)
    if not len(idx):  # what OpenCV returns for an empty mask, without the labelling pass
        h, w = m.shape
        return (1, np.zeros((h, w), np.int32), np.array([[0, 0, w, h, w * h]], np.int32),
                np.array([[(w - 1) / 2.0, (h - 1) / 2.0]]))
    if len(idx) > m.size // SPARSE:
        return cv2.connectedComponentsWithStats(m, connectivity=connectivity, ltype=cv2.CV_32S)
    return _sparse_stats(m, idx, connectivity)


SPARSE = 16
"""A mask with at most 1/SPARSE of its pixels set takes :func:`_sparse_stats`."""


def _sparse_stats(m: np.ndarray, idx: np.ndarray, connectivity: int,
                  components: tuple[int, np.ndarray] | None = None
                  ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """``cv2.connectedComponentsWithStats`` of a sparse mask, equal to it value for value:
    OpenCV updates its statistics at every pixel of the frame; here they come from the
    foreground pixels ``idx`` (row-major flat indices) — bounding boxes by ``np.minimum.at`` /
    ``np.maximum.at``, areas and coordinate sums by ``np.bincount`` (integer-exact in float64,
    then the same division) — and the background row from the totals. ``components`` = ``(n,
    labels)`` given by the caller (e.g. merged components) instead of labelling ``m``."""
    h, w = m.shape
    n, labels = components or cv2.connectedComponents(m, connectivity=connectivity,
                                                      ltype=cv2.CV_32S)
    ys, xs = np.divmod(idx, w)
    ids = labels.ravel()[idx]
    stats = box_stats(ids, ys, xs, n, (h, w))  # labels ≥ 1; row 0 below
    area = stats[:, 4].copy()
    sx = np.bincount(ids, xs.astype(np.float64), minlength=n)
    sy = np.bincount(ids, ys.astype(np.float64), minlength=n)
    # the background (label 0): the rows / columns not entirely foreground, the rest's sums
    bg_rows = np.flatnonzero(np.bincount(ys, minlength=h) < w)
    bg_cols = np.flatnonzero(np.bincount(xs, minlength=w) < h)
    if bg_rows.size and bg_cols.size:
        stats[0, :4] = (bg_cols[0], bg_rows[0], bg_cols[-1] - bg_cols[0] + 1,
                        bg_rows[-1] - bg_rows[0] + 1)
    else:  # no background at all (only on the merged path: a full mask)
        stats[0, :4] = (0, 0, 1, 1)
    area[0] = stats[0, 4] = m.size - len(idx)
    sx[0] = float(h * (w * (w - 1) // 2) - int(xs.sum()))
    sy[0] = float(w * (h * (h - 1) // 2) - int(ys.sum()))
    af = np.maximum(area, 1).astype(np.float64)  # a full mask leaves the background empty
    cents = np.stack([sx / af, sy / af], axis=1)
    stats = stats.astype(np.int32)
    return n, labels, stats, cents


BOX_SUM_RADIUS = 32
"""From this dilation radius on, :func:`_grow` counts set pixels with running box sums (cost
independent of the radius) instead of dilating; the same pixels either way (tested)."""


def _grow(m: np.ndarray, r: int) -> np.ndarray:
    """``m`` (uint8 0/1) dilated by a (2r+1)² square: ``cv2.dilate``, or for ``r ≥``
    :data:`BOX_SUM_RADIUS` the unnormalised box sum over the same square (zero outside the
    image) > 0 — exact in float32, as a window holds < 2²⁴ pixels. An empty mask stays empty."""
    if not m.any():
        return m
    if r < BOX_SUM_RADIUS:
        return cv2.dilate(m, np.ones((2 * r + 1, 2 * r + 1), np.uint8))
    k = 2 * r + 1
    s = cv2.boxFilter(m, cv2.CV_32F, (k, k), normalize=False, borderType=cv2.BORDER_CONSTANT)
    return (s > 0.5).view(np.uint8)


def _merged_labels(mask: np.ndarray, gap: int, connectivity: int
                   ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """Components of ``mask`` where pieces ``≤ gap`` px apart (Chebyshev) count as one blob.

    The mask is dilated by a square of radius ``r = ⌈(gap − 1) / 2⌉`` (two pixels at distance d
    join iff ``d ≤ 2r + 1``: exact for odd ``gap``, even values act as ``gap + 1``), labelled, and
    each original pixel takes its dilated component's label; area, box and centroid are those of
    the original pixels only.
    """
    r = max(0, -(-(gap - 1) // 2))
    m = mask.view(np.uint8)
    grown = _grow(m, r)
    n, big = cv2.connectedComponents(grown, connectivity=connectivity, ltype=cv2.CV_32S)
    big[~mask] = 0  # each original pixel keeps its grown component's label
    return _sparse_stats(m, np.flatnonzero(mask), connectivity, (n, big))


def label_blobs(
    mask: np.ndarray, min_area: int = 1, connectivity: int = 8, merge_gap: int = 0
) -> tuple[list[Blob], np.ndarray]:
    """:func:`count_blobs` plus the component image its labels refer to (one labelling pass).

    ``merge_gap`` > 0: pieces at most that many pixels apart form one blob (not in the thesis:
    a flame or a plume the mask breaks into fragments is one detection, not several).
    """
    if merge_gap > 0:
        check_mask(mask)
        n, labels, stats, cents = _merged_labels(mask, merge_gap, connectivity)
    else:
        n, labels, stats, cents = blob_labels(mask, connectivity)
    blobs = []
    for k in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[k])
        if area >= min_area and area > 0:
            blobs.append(Blob(k, area, (x, y, w, h), (float(cents[k, 0]), float(cents[k, 1]))))
    blobs.sort(key=lambda b: -b.area)
    return blobs, labels


def count_blobs(mask: np.ndarray, min_area: int = 1, connectivity: int = 8,
                merge_gap: int = 0) -> list[Blob]:
    """Connected components of ``mask`` with area ≥ ``min_area`` pixels, largest first.

    Each blob has its label in the component image, area (pixels), bbox ``(x, y, w, h)`` and
    centroid ``(x, y)`` in pixels.
    """
    return label_blobs(mask, min_area, connectivity, merge_gap)[0]
