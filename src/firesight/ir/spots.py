"""Hot spots: compact thermal peaks that stand out from *everything* around them (method
``ir-plus``; not in the thesis — see ``docs/notes/infrared.md``).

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

**Spot growth** (:func:`grow_spots`, ``ir.spots.grow = "relative"``, the default of ``ir-plus``):
a large fire front is a hot *ridge*, not a spot — only its hottest cores pass the ring test. Each
spot (peak ``P``) is grown into the connected region ``{A ≥ L}`` around it, with its own level

    L = B + max(f · (P − B), k · D)

where ``B`` is the local background (median of A over ≈ 2·scale px, :func:`local_background`)
and ``D`` that background's own spread (median absolute deviation): the grown region must be
hotter than the ground around it by a fraction ``f`` of the spot's own contrast *and* by more than
the ground's texture. The region is taken only when (a) it covers at most ``max_fraction`` of the
frame (a bigger one is terrain or sky) and (b) the spot is its summit: no other spot in the region
has a higher peak (``summit = "spots"``; ``"image"``: no pixel at all is hotter). Otherwise the
spot keeps its own extent. On a UAV still of a front over cool forest (D ≈ 0) this takes the
whole burning region; on an 8-bit ground camera whose terrain is bright and textured the level
sits above the terrain's texture and a small distant fire stays its own size.

Everything is vectorised (dilations, one labelling per distinct level, NumPy indexing); no
per-pixel loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from ..errors import InputError
from ..validate import check_gray

__all__ = ["annulus_max", "spot_score", "HotSpots", "hot_spots", "local_background", "grow_spots"]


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


def local_background(a: np.ndarray, scale: int = 64, block: int = 8
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Local background level ``B`` and spread ``D`` of a uint8 image, one value per
    ``block × block`` block (shape ``ceil(H / block) × ceil(W / block)``, uint8): ``B`` is the
    median of the block means over a window of ``2·(scale // block) + 1`` blocks (≈ 2·scale px)
    and ``D`` the median, over the same window, of the blocks' mean absolute deviation
    ``|A − B|`` (a robust texture/noise level; ≈ 0.8 σ for Gaussian noise). A fire covering less
    than half of the window moves neither."""
    h, w = a.shape
    bh, bw = -(-h // block), -(-w // block)
    k = 2 * max(1, scale // block) + 1
    small = cv2.resize(a, (bw, bh), interpolation=cv2.INTER_AREA)
    med = cv2.medianBlur(small, k)
    full = cv2.resize(med, (bw * block, bh * block), interpolation=cv2.INTER_NEAREST)[:h, :w]
    dev = cv2.resize(cv2.absdiff(a, full), (bw, bh), interpolation=cv2.INTER_AREA)
    return med, cv2.medianBlur(dev, k)


def grow_spots(
    a: np.ndarray,
    spots: np.ndarray,
    fraction: float = 0.14,
    spread: float = 2.0,
    scale: int = 64,
    max_fraction: float = 0.05,
    step: int = 4,
    block: int = 8,
    summit: str = "spots",
    background: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Each spot of ``spots`` grown into the connected region hotter than its own level
    ``L = B + max(fraction · (P − B), spread · D)`` (module docstring: ``P`` the spot's peak,
    ``B`` and ``D`` the local background and its spread :func:`local_background` under it, the
    lowest ``B`` and highest ``D`` over the spot's pixels), when that region covers at most
    ``max_fraction`` of the frame and the spot is its summit (``summit``: ``"spots"`` — no other
    spot in it has a higher peak; ``"image"`` — no pixel in it is hotter than the spot's peak;
    ``"off"``); otherwise the spot keeps its own extent. Levels are rounded up to multiples of
    ``step`` grey levels (one labelling per distinct level). ``background``: the
    ``local_background(a, scale, block)`` the caller already has (not computed twice)."""
    out = spots.copy()
    n, lab = cv2.connectedComponents(spots.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    if n <= 1:
        return out
    ys, xs = np.nonzero(spots)
    ids = lab[ys, xs]
    vals = a[ys, xs].astype(np.int32)
    peak = np.zeros(n, np.int32)
    np.maximum.at(peak, ids, vals)
    bgs, dev = local_background(a, scale, block) if background is None else background
    by, bx = ys // block, xs // block
    bg = np.full(n, 255, np.int32)
    np.minimum.at(bg, ids, bgs[by, bx].astype(np.int32))
    d = np.zeros(n, np.int32)
    np.maximum.at(d, ids, dev[by, bx].astype(np.int32))
    level = bg + np.maximum(fraction * (peak - bg), spread * d)
    level = np.maximum(np.ceil(level / step) * step, bg + 1).astype(np.int32)
    level[0] = 256
    limit = max_fraction * a.size
    spot_level = level[ids]
    for lv in np.unique(level[1:]):
        if lv > 255:
            continue
        n2, lab2, stats, _ = cv2.connectedComponentsWithStats(
            (a >= lv).view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
        sel = spot_level == lv
        comp = lab2[ys[sel], xs[sel]]
        keep = np.zeros(n2, bool)
        keep[comp] = True
        keep &= stats[:, cv2.CC_STAT_AREA] <= limit
        keep[0] = False
        cand = np.nonzero(keep)[0]
        if summit != "off" and cand.size:
            own = np.zeros(n2, np.int32)
            np.maximum.at(own, comp, vals[sel])
            if summit == "image":  # the region's hottest pixel is the seeding spot's peak
                top = np.asarray(ndimage.maximum(a, lab2, cand), np.int32)
            else:  # "spots": no other spot in the region has a higher peak
                top_all = np.zeros(n2, np.int32)
                np.maximum.at(top_all, lab2[ys, xs], vals)
                top = top_all[cand]
            keep[cand[top > own[cand]]] = False
        out |= keep[lab2]
    return out
