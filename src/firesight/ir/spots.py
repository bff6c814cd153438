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

Everything is vectorised (dilations, NumPy indexing; the growth is one flood fill per grown
region, inside a window around its spot, :func:`region_at_level`); no per-pixel loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError
from ..validate import check_gray
from .components import components

__all__ = ["annulus_max", "spot_score", "HotSpots", "hot_spots", "local_background", "grow_spots",
           "region_at_level"]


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
    margin: int = 16,
) -> np.ndarray:
    """Each spot of ``spots`` grown into the connected region hotter than its own level
    ``L = B + max(fraction · (P − B), spread · D)`` (module docstring: ``P`` the spot's peak,
    ``B`` and ``D`` the local background and its spread :func:`local_background` under it, the
    lowest ``B`` and highest ``D`` over the spot's pixels), when that region covers at most
    ``max_fraction`` of the frame and the spot is its summit (``summit``: ``"spots"`` — no other
    spot in it has a higher peak; ``"image"`` — no pixel in it is hotter than the spot's peak;
    ``"off"``); otherwise the spot keeps its own extent. Levels are rounded up to multiples of
    ``step`` grey levels. ``background``: the ``local_background(a, scale, block)`` the caller
    already has (not computed twice).

    The region of a spot is found by a flood fill of ``{A ≥ L}`` from the spot's pixels
    (:func:`region_at_level`) inside a window around the spot (``margin`` px on each side of
    its box, doubled until the region is complete or already too large), not by labelling the
    whole frame: the cost follows the regions' size, not the frame's. Spots at the same level
    whose pixels fall into one region share it. ``margin`` changes only the speed, never the
    result."""
    out = spots.copy()
    comp = components(spots)
    n, lab, sstats, ys, xs, ids = comp.n, comp.labels, comp.stats, comp.ys, comp.xs, comp.ids
    if n <= 1:
        return out
    vals = a.ravel()[comp.idx].astype(np.int32)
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
    for lv in np.unique(level[1:]):
        if lv > 255:
            continue
        lv = int(lv)
        covered = np.zeros(a.shape, bool)  # pixels of the regions already found at this level
        for i in np.nonzero(level == lv)[0]:
            x, y, w, h = (int(v) for v in sstats[i, :4])
            box = np.s_[y:y + h, x:x + w]
            seeds = (lab[box] == i) & (a[box] >= lv)
            while True:  # one region per pass: a spot may touch several regions of {A ≥ L}
                free = seeds & ~covered[box]
                if not free.any():
                    break
                k = int(np.argmax(free))
                region, (y0, x0), area = region_at_level(a, y + k // w, x + k % w, lv, limit,
                                                         (x, y, w, h), margin)
                rh, rw = region.shape
                win = np.s_[y0:y0 + rh, x0:x0 + rw]
                covered[win] |= region
                if area > limit:
                    continue
                if summit != "off":
                    ra, rl = a[win][region], lab[win][region]  # the region's pixels
                    own = int(ra[level[rl] == lv].max())  # the seeding spots' hottest pixel
                    # "image": no pixel of the region is hotter; "spots": no spot pixel is
                    top = int(ra.max()) if summit == "image" else int(ra[rl > 0].max())
                    if top > own:
                        continue
                out[win] |= region
    return out


def region_at_level(
    a: np.ndarray,
    sy: int,
    sx: int,
    level: int,
    limit: float,
    box: tuple[int, int, int, int],
    margin: int = 16,
) -> tuple[np.ndarray, tuple[int, int], int]:
    """The 8-connected region of ``{a ≥ level}`` that contains pixel ``(sy, sx)`` (which must
    be in it), by flood fill (``cv2.floodFill``, fixed range) inside the window ``box = (x, y,
    w, h)`` grown by ``margin`` px on each side. While the region reaches an edge of the window
    that is not an edge of the image, the margin doubles and the fill is redone — unless the
    region already has more than ``limit`` pixels (it can only be larger). Returns the region
    (bool, cropped to its bounding box), that box's top-left ``(y0, x0)`` and the region's
    area (exact when ≤ ``limit``; otherwise a lower bound > ``limit``)."""
    hh, ww = a.shape
    x, y, w, h = box
    m = max(1, int(margin))
    flags = 8 | cv2.FLOODFILL_MASK_ONLY | cv2.FLOODFILL_FIXED_RANGE | (1 << 8)
    lo = int(a[sy, sx]) - int(level)
    if lo < 0:
        raise InputError("region seed", f"pixel ({sy}, {sx}) = {a[sy, sx]} is below the "
                         f"level {level}")
    while True:
        y0, y1 = max(y - m, 0), min(y + h + m, hh)
        x0, x1 = max(x - m, 0), min(x + w + m, ww)
        mask = np.zeros((y1 - y0 + 2, x1 - x0 + 2), np.uint8)
        area, _, _, (rx, ry, rw, rh) = cv2.floodFill(a[y0:y1, x0:x1], mask, (sx - x0, sy - y0),
                                                     0, lo, 255, flags)
        open_edge = ((rx == 0 and x0 > 0) or (ry == 0 and y0 > 0)
                     or (rx + rw == x1 - x0 and x1 < ww) or (ry + rh == y1 - y0 and y1 < hh))
        if not open_edge or area > limit:
            region = mask[1 + ry:1 + ry + rh, 1 + rx:1 + rx + rw].view(bool)
            return region, (y0 + ry, x0 + rx), int(area)
        m *= 2
