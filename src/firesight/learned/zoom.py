"""A second, enlarged network pass on the small weak fire pieces inside the verifier's held
region (``[learned] fire_verifier_hold_zoom``; not in the thesis).

On video, once a flame has been verified, :class:`~firesight.methods.learned.FireHold` keeps
the region it was in. A small distant flame inside that region often scores below the
candidate threshold in the next frames: at the network's ½-resolution output a 16-px flame
covers a few cells. :func:`zoom_held` takes each small piece of ``p ≥ seed`` inside the held
region, cuts a window around it, runs the network on that window enlarged
:data:`ZOOM_FACTOR` times, and keeps the per-pixel maximum of the two maps in the window. It
only raises probabilities, and only inside the held region's windows. A still has no held
region (the detector is reset before it), so a still's result cannot change. Measured in
docs/learned.md ("A zoom pass where the hold points").
"""

from __future__ import annotations

import numpy as np

from .runtime import SegmentationModel
from .verifier import candidate_pieces

__all__ = [
    "ZOOM_FACTOR",
    "ZOOM_WINDOWS",
    "ZOOM_CONTEXT",
    "ZOOM_MIN_HALF",
    "zoom_windows",
    "zoom_held",
]

ZOOM_FACTOR = 2.0
"""Enlargement of a window before it runs through the network."""

ZOOM_WINDOWS = 8
"""At most this many windows a frame (the largest pieces first)."""

ZOOM_CONTEXT = 2.0
"""A window reaches this × the piece's longer box side from the box's centre in every
direction (four times the box side across), …"""

ZOOM_MIN_HALF = 32
"""… and at least this many px (a 64-px window: the network's context at ×2 is 128 px)."""


def zoom_windows(
    p: np.ndarray, held: np.ndarray, seed: float, max_area: int
) -> list[tuple[int, int, int, int]]:
    """``(y0, y1, x0, x1)`` windows (clipped to the frame) around the pieces of
    ``p ≥ seed`` inside ``held`` of at most ``max_area`` px, the largest first, at most
    :data:`ZOOM_WINDOWS`."""
    n, _, stats = candidate_pieces((p >= seed) & held)
    if n <= 1:
        return []
    h, w = p.shape
    area = stats[1:, 4]
    rows = [int(j) + 1 for j in np.argsort(-area, kind="stable") if area[j] <= max_area]
    out = []
    for j in rows[:ZOOM_WINDOWS]:
        x, y, bw, bh = (int(v) for v in stats[j, :4])
        half = max(ZOOM_MIN_HALF, int(ZOOM_CONTEXT * max(bw, bh)))
        cy, cx = y + bh // 2, x + bw // 2
        out.append((max(0, cy - half), min(h, cy + half), max(0, cx - half), min(w, cx + half)))
    return out


def zoom_held(
    model: SegmentationModel,
    image: np.ndarray,
    p: np.ndarray,
    held: np.ndarray,
    seed: float,
    max_area: int,
) -> np.ndarray:
    """The fire map ``p`` with, in each :func:`zoom_windows` window, the maximum of ``p`` and
    the network's fire probability on that window enlarged :data:`ZOOM_FACTOR` times (brought
    back to the window's size). ``p`` itself is not modified: a new array is returned when a
    window exists, ``p`` otherwise."""
    wins = zoom_windows(p, held, seed, max_area)
    if not wins:
        return p
    out = p.copy()
    for y0, y1, x0, x1 in wins:
        win = np.ascontiguousarray(image[y0:y1, x0:x1])
        pz = model.probabilities(win, ("fire",), scale=ZOOM_FACTOR).maps["fire"]
        np.maximum(out[y0:y1, x0:x1], pz, out=out[y0:y1, x0:x1])
    return out
