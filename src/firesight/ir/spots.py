"""Hot spots: compact thermal peaks that stand out from *everything* around them (method
``ir-plus``; not in the thesis — see ``docs/infrared.md``).

The thesis's hot objects (44)–(50) are one global Otsu split of the frame. On 8-bit LWIR frames
of a landscape that split is often terrain vs sky, and a sun-warmed roof is as "hot" as a fire.
A fire seen from a distance is instead a *local* peak: hotter than every pixel on a ring around
it, by far more than any roof, vehicle or rock is hotter than its surroundings.

**Spot score.** For a ring radius r (px), the square annulus ``R_r(x) = {y : r < ‖y − x‖∞ ≤ 2r}``
and

    S_r(x) = max(0, A(x) − max_{y ∈ R_r(x)} A(y))          (grey levels)

is how much hotter x is than the hottest pixel at distance r…2r. An object of radius ≤ r whose
pixels are all hotter than its surroundings has ``S_r > 0`` on its hot core. The spot score is
``S = max_r S_r`` over ``radii`` (default 1, 2, 4, 8, 16 px: spots from 1–2 px up to ≈ 30 px
across). Each annulus maximum is four rectangular dilations (top, bottom, left, right strips;
separable, OpenCV), so the cost is independent of the image content.

**Spot decision** (object level, hysteresis): a *core* pixel has ``S ≥ prominence``; the spot's
extent is the connected component of ``S ≥ extent · prominence`` that contains it (so a fire is
kept or dropped whole, with its fringe). Components without a core pixel are dropped.

Everything is vectorised (dilations, one labelling, NumPy indexing); no per-pixel loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError
from ..validate import check_gray

__all__ = ["annulus_max", "spot_score", "HotSpots", "hot_spots"]


def annulus_max(a: np.ndarray, r: int, r_out: int | None = None) -> np.ndarray:
    """``max a(y)`` over the square annulus ``r < ‖y − x‖∞ ≤ r_out`` (default ``2r``) of every
    pixel x; borders replicate the edge pixels. ``a`` is uint8 (or any type ``cv2.dilate``
    takes)."""
    r_out = 2 * r if r_out is None else r_out
    if r < 0 or r_out <= r:
        raise InputError("annulus", f"needs 0 ≤ r < r_out, got r={r}, r_out={r_out}")
    h, w = a.shape
    t = r_out - r
    p = cv2.copyMakeBorder(a, r_out, r_out, r_out, r_out, cv2.BORDER_REPLICATE)
    # top/bottom strips: full width 2·r_out + 1, rows at offsets −r_out…−r−1 and r+1…r_out
    wide = cv2.dilate(p, np.ones((1, 2 * r_out + 1), np.uint8))
    rows = cv2.dilate(wide, np.ones((t, 1), np.uint8), anchor=(0, 0),
                      borderType=cv2.BORDER_REPLICATE)  # rows[y] = max wide[y … y + t − 1]
    top = rows[0:h, r_out:r_out + w]
    bottom = rows[r_out + r + 1:r_out + r + 1 + h, r_out:r_out + w]
    # left/right strips: height 2r + 1, columns at offsets −r_out…−r−1 and r+1…r_out
    tall = cv2.dilate(p, np.ones((2 * r + 1, 1), np.uint8))
    cols = cv2.dilate(tall, np.ones((1, t), np.uint8), anchor=(0, 0),
                      borderType=cv2.BORDER_REPLICATE)
    left = cols[r_out:r_out + h, 0:w]
    right = cols[r_out:r_out + h, r_out + r + 1:r_out + r + 1 + w]
    return np.maximum(np.maximum(top, bottom), np.maximum(left, right))


def spot_score(a: np.ndarray, radii: Sequence[int] = (1, 2, 4, 8, 16)) -> np.ndarray:
    """The spot score S = max_r S_r (module docstring) of a uint8 image, as uint8."""
    s = np.zeros_like(a)
    for r in radii:
        np.maximum(s, cv2.subtract(a, annulus_max(a, int(r))), out=s)
    return s


@dataclass(frozen=True, eq=False)
class HotSpots:
    """The spot score ``score`` (uint8), core pixels ``core`` (S ≥ prominence) and the kept
    spots ``mask`` (hysteresis extent, bool)."""

    score: np.ndarray
    core: np.ndarray
    mask: np.ndarray


def hot_spots(
    intensity: np.ndarray,
    prominence: float = 30.0,
    extent: float = 0.5,
    radii: Sequence[int] = (1, 2, 4, 8, 16),
) -> HotSpots:
    """Hot spots of a uint8 thermal intensity image (module docstring)."""
    a = check_gray(intensity, "thermal intensity")
    if a.dtype != np.uint8:
        raise InputError("thermal intensity", f"expected uint8, got {a.dtype}")
    if not prominence > 0:
        raise InputError("prominence", f"must be positive, got {prominence}")
    if not 0 < extent <= 1:
        raise InputError("extent", f"must be in (0, 1], got {extent}")
    if not radii or min(radii) < 1:
        raise InputError("radii", f"must be a non-empty list of radii ≥ 1 px, got {list(radii)}")
    s = spot_score(a, radii)
    core = s >= prominence
    low = s >= extent * prominence
    if extent == 1 or not core.any():
        return HotSpots(s, core, core.copy())
    n, labels = cv2.connectedComponents(low.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    keep = np.zeros(n, bool)
    keep[labels[core]] = True
    keep[0] = False
    return HotSpots(s, core, keep[labels])
