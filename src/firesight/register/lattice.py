"""Chessboard corners from the lattice of one square colour (visible and heated-board thermal).

A heated chessboard does not look like a chessboard in a small LWIR image: the warm squares
show as blurred blobs, the others merge with the paper, so corner detectors
(``cv2.findChessboardCorners``/``…SB``) miss it; in a dark fisheye visible view a reflective
board's light squares mirror the scene, while its dark squares stay dark. Both bands still show
*one colour's squares as blobs*. Those square centres form a lattice whose nearest-neighbour
steps are the board's diagonals; fitting it gives each blob its board square, and the board's
inner corners follow. Method (our own construction from standard parts):

1. **Blob centres** (:func:`blob_peaks`): difference of Gaussians ``G_σ − G_3σ`` of the grey
   image (sign +1 for bright blobs, −1 for dark ones), local maxima over a 5×5 window above
   the median + 2·MAD of the response (the scale-space blob detector in its DoG form, Lowe,
   IJCV 60 (2004) 91–110, §3), sub-pixel by a parabola through the response and its
   neighbours. Several σ are tried (the square size is unknown; the visible image is first
   reduced to ≤ 640 px wide); of the σ whose lattice passes the contrast check (step 3) the one
   with the largest summed response wins. Its blob centres are then moved to the centroid of
   their square by a few mean-shift steps (:func:`_mean_shift_centres`; the DoG peak of a large
   flat square is poorly placed, the centroid is not).
2. **Lattice growth** (:func:`fit_square_lattice`): from each of the 60 strongest blobs as a
   seed, basis steps ``e1`` = the nearest neighbour, ``e2`` = the nearest neighbour at 55°–125°
   from ``e1``; breadth-first, the neighbour of lattice node (i, j) at (i ± 1, j) / (i, j ± 1)
   is predicted by the last step taken along that axis (so the basis follows perspective and
   lens distortion) and accepted if a blob lies within 0.3·‖step‖ of it.
3. **Board placement**: the blob colour's squares of a chessboard satisfy ``(c + r) mod 2 =
   const`` and their nearest neighbours are diagonal, so ``(c, r) = g·(i + j, i − j) + o`` for
   one of the eight symmetries g of the square grid and an offset o. Over all g and o (box sums
   of the lattice's occupancy, :func:`_board_window`) the placement holding the most blobs
   (then the most response) inside the cols×rows board, keeping the image's handedness (board
   seen from the front) and with a blob square in the corner square (0, 0), is kept — if it is
   unique; lattice nodes outside the board (a dark background around a white margin, say) are
   dropped. The other orientation is the same board turned 180° (the colours swap: a convention,
   resolved between the two cameras by :func:`fit_homography_board`). A placement must explain
   at least a quarter of the board's squares (half of one colour) and pass
   :func:`square_contrast`: blob squares and the other squares, sampled through the homography,
   differ by ≥ ``min_contrast`` (1.2) pooled standard deviations — a lattice of corners or
   texture that happens to span the board scores ≈ 0.
4. **Corners**: a board → image homography is fitted to the blob centres by least squares
   *locally* (blobs within ``local_radius`` = 2.6 squares of each inner corner, so a distorted
   lens is followed) and maps each inner corner (integer board point). In the visible band the
   estimate is refined with ``cv2.cornerSubPix`` (the saddle point of the image, window a
   quarter square), kept only when it moves less than a quarter square; then
   :func:`_neighbour_check` replaces a refined corner that disagrees by more than 0.12 square
   with the homography of its refined neighbours (a corner pulled onto the wrong saddle by a
   low-contrast square) by that prediction. In the thermal band the other squares show no edge,
   so there is no saddle to refine.

:func:`fit_homography_board` finds the board in both images and fits H (visible → thermal) by
DLT to the 54 (for 9×6) corner pairs. The two bands may label the board 180° apart (step 3);
both labellings are fitted and the one whose H turns the image by less (co-mounted cameras of
one head are upright with respect to each other) is kept — not the one with the smaller error,
which cannot tell them apart (both are exact homographies of a planar grid). The rule is
:func:`~firesight.register.homography.fit_board_labelling`, shared with the OpenCV mode.

A board that is not found raises :class:`~firesight.errors.InputError` naming the image.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage as ndi
from scipy.spatial import cKDTree

from ..errors import InputError
from .homography import (
    HomographyFit,
    _dlt,
    apply_homography,
    board_rotation_deg,
    fit_board_labelling,
)

__all__ = [
    "BoardCorners",
    "blob_peaks",
    "fit_square_lattice",
    "find_board_lattice",
    "fit_homography_board",
    "board_rotation_deg",
    "square_contrast",
]

# the eight symmetries of the square grid, as 2×2 integer matrices
_D4 = [np.array(m) for m in (
    [[1, 0], [0, 1]], [[-1, 0], [0, -1]], [[-1, 0], [0, 1]], [[1, 0], [0, -1]],
    [[0, 1], [1, 0]], [[0, -1], [-1, 0]], [[0, -1], [1, 0]], [[0, 1], [-1, 0]])]
_DIAG = np.array([[1, 1], [1, -1]])  # lattice (i, j) → board square steps (c, r)


@dataclass(frozen=True, eq=False)
class BoardCorners:
    """A chessboard found in one image.

    ``corners``: the (cols−1)·(rows−1) inner corners, row by row (r = 1…rows−1, then c =
    1…cols−1 within a row), image px. ``blobs``/``squares``: the blob centres used and their
    board squares (c, r). ``refined``: per corner, whether ``cornerSubPix`` was applied.
    ``sigma``: the DoG scale (px of the detection image) that found it."""

    corners: np.ndarray
    blobs: np.ndarray
    squares: np.ndarray
    refined: np.ndarray
    sigma: float
    squares_shape: tuple[int, int]

    @property
    def found(self) -> int:
        """Number of blob squares found (of ``cols·rows/2``)."""
        return len(self.blobs)


def _grey_float(image: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        a = cv2.cvtColor(a[..., :3].astype(np.float32), cv2.COLOR_BGR2GRAY)
    if a.ndim != 2 or min(a.shape) < 16:
        raise InputError(name, f"expected a grey or colour image, got shape {a.shape}")
    a = a.astype(np.float32)
    if not np.isfinite(a).all():
        raise InputError(name, "contains NaN or infinite values")
    return a


def blob_peaks(grey: np.ndarray, sigma: float, sign: int = 1, k: float = 2.0
               ) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel DoG blob centres (N×2, x y) and their responses, strongest first (step 1)."""
    g = np.asarray(grey, np.float32)
    dog = sign * (ndi.gaussian_filter(g, sigma) - ndi.gaussian_filter(g, 3.0 * sigma))
    med = float(np.median(dog))
    mad = float(np.median(np.abs(dog - med))) * 1.4826 + 1e-6
    peak = (dog == ndi.maximum_filter(dog, size=5)) & (dog > med + k * mad)
    peak[[0, -1], :] = False
    peak[:, [0, -1]] = False
    ys, xs = np.nonzero(peak)
    c = dog[ys, xs]
    dx = np.zeros(len(xs))
    dy = np.zeros(len(xs))
    for d, lo, hi in ((dx, dog[ys, xs - 1], dog[ys, xs + 1]),
                      (dy, dog[ys - 1, xs], dog[ys + 1, xs])):
        den = lo - 2 * c + hi
        ok = den < -1e-9
        d[ok] = np.clip(0.5 * (lo[ok] - hi[ok]) / den[ok], -0.5, 0.5)
    order = np.argsort(-c, kind="stable")
    pts = np.stack([xs + dx, ys + dy], 1)[order]
    return pts, c[order]


def _basis(pts: np.ndarray, tree: cKDTree, s: int) -> tuple[np.ndarray, np.ndarray] | None:
    k = min(len(pts), 9)
    dist, idx = tree.query(pts[s], k=k)
    vecs = [(d, pts[i] - pts[s]) for d, i in zip(dist[1:], idx[1:], strict=True) if d > 1e-6]
    if len(vecs) < 2:
        return None
    d1, e1 = vecs[0]
    for d2, v in vecs[1:]:
        cos = abs(float(v @ e1)) / (d1 * d2)
        if cos < np.cos(np.radians(55)) and 0.6 < d2 / d1 < 1.67:
            return e1, v
    return None


def _grow(pts: np.ndarray, tree: cKDTree, s: int, e1: np.ndarray, e2: np.ndarray,
          tol: float) -> dict[tuple[int, int], int]:
    coords = {(0, 0): s}
    used = {s}
    steps = {(0, 0): (e1, e2)}
    queue = deque([(0, 0)])
    while queue:
        ij = queue.popleft()
        b1, b2 = steps[ij]
        x = pts[coords[ij]]
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nij = (ij[0] + di, ij[1] + dj)
            if nij in coords:
                continue
            step = di * b1 + dj * b2
            d, kk = tree.query(x + step)
            if d < tol * np.linalg.norm(step) and kk not in used:
                coords[nij] = int(kk)
                used.add(int(kk))
                v = pts[kk] - x
                steps[nij] = (v * di if di else b1, v * dj if dj else b2)
                queue.append(nij)
    return coords


def _orientation_sign(img_pts: np.ndarray, board_pts: np.ndarray) -> float:
    """Sign of the board → image Jacobian determinant (least-squares affine fit)."""
    a = np.column_stack([board_pts, np.ones(len(board_pts))])
    m, *_ = np.linalg.lstsq(a, img_pts, rcond=None)
    return float(np.sign(np.linalg.det(m[:2, :2].T)))


def _box_sums(a: np.ndarray, cols: int, rows: int) -> np.ndarray:
    """Sums of ``a`` over every cols×rows window that overlaps it: ``out[u, v]`` = the window
    whose first cell is ``(u − cols + 1, v − rows + 1)``."""
    p = np.pad(a, ((cols, cols), (rows, rows)))
    s = p.cumsum(0).cumsum(1)
    s = np.pad(s, ((1, 0), (1, 0)))
    n0, n1 = a.shape[0] + cols - 1, a.shape[1] + rows - 1
    u = np.arange(n0)[:, None] + 1
    v = np.arange(n1)[None, :] + 1
    return s[u + cols, v + rows] - s[u, v + rows] - s[u + cols, v] + s[u, v]


def _board_window(lat: np.ndarray, img: np.ndarray, resp: np.ndarray,
                  squares: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Step 3 on one grown lattice: the labelling (symmetry g, offset) that puts the most blobs
    (then the most response) inside the board; ``(mask of blobs inside, their squares, score)``
    or None when the best placement is not unique (a lattice that does not pin the board)."""
    cols, rows = squares
    cands = []
    for g in _D4:
        cr = lat @ (g @ _DIAG).T
        lo = cr.min(0)
        q = cr - lo
        shape = tuple(q.max(0) + 1)
        cnt = np.zeros(shape)
        wsum = np.zeros(shape)
        np.add.at(cnt, (q[:, 0], q[:, 1]), 1.0)
        np.add.at(wsum, (q[:, 0], q[:, 1]), resp)
        bc, bw = _box_sums(cnt, cols, rows), _box_sums(wsum, cols, rows)
        # window start (u − cols + 1, v − rows + 1) in q; the convention: blob squares have
        # c + r even, i.e. the start has the parity of the blobs' q
        uu, vv = np.meshgrid(np.arange(bc.shape[0]), np.arange(bc.shape[1]), indexing="ij")
        par = ((uu - cols + 1) + (vv - rows + 1) - (q[0, 0] + q[0, 1])) % 2 == 0
        bc = np.where(par, bc, -1)
        top = bc.max()
        for u, v in zip(*np.nonzero(bc == top), strict=True):
            cands.append((int(top), float(bw[u, v]), q - (u - cols + 1, v - rows + 1)))
    if not cands:
        return None
    n0 = max(c[0] for c in cands)
    w0 = max(c[1] for c in cands if c[0] == n0)
    keep = []
    for n, w, q in cands:
        if n == n0 and w >= w0 - 1e-9 * max(1.0, abs(w0)):
            inside = (q[:, 0] >= 0) & (q[:, 0] < cols) & (q[:, 1] >= 0) & (q[:, 1] < rows)
            if _orientation_sign(img[inside], q[inside] + 0.5) > 0:
                keep.append((inside, q))
    # several placements of the same blobs = a symmetry of the board itself (a board whose
    # squares add up to an even number looks the same turned 180°): any of them will do
    if not keep or any((k[0] != keep[0][0]).any() for k in keep[1:]):
        return None
    inside, q = keep[0]
    return inside, q[inside].astype(int), w0


def fit_square_lattice(pts: np.ndarray, squares: tuple[int, int] = (10, 7), tol: float = 0.3,
                       max_seeds: int = 60, responses: np.ndarray | None = None,
                       accept: Callable[[np.ndarray, np.ndarray], bool] | None = None,
                       ) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Steps 2–3: ``(blob centres M×2, board squares M×2 int, summed response)`` of the board
    placement that explains the most blobs, over the lattices grown from the ``max_seeds``
    strongest blobs and passing ``accept(blobs, squares)`` (if given); None when none explains
    at least half of a ``squares = (cols, rows)`` chessboard's blob squares. Nodes a lattice
    grew beyond the board (dark background around a white margin, say) are left out."""
    pts = np.asarray(pts, np.float64).reshape(-1, 2)
    resp = np.ones(len(pts)) if responses is None else np.asarray(responses, np.float64)
    cols, rows = squares
    need = max(6, (cols * rows) // 4)
    if len(pts) < need:
        return None
    tree = cKDTree(pts)
    best: tuple[np.ndarray, np.ndarray, float] | None = None
    tried: set[frozenset[int]] = set()
    for s in range(min(len(pts), max_seeds)):
        b = _basis(pts, tree, s)
        if b is None:
            continue
        coords = _grow(pts, tree, s, *b, tol)
        if len(coords) < need:
            continue
        key = frozenset(coords.values())
        if key in tried:
            continue
        tried.add(key)
        lat = np.array(list(coords.keys()))
        idx = np.array(list(coords.values()))
        if best is not None and resp[idx].sum() <= best[2]:
            continue  # cannot beat the best placement
        win = _board_window(lat, pts[idx], resp[idx], squares)
        if win is None:
            continue
        inside, sq, score = win
        if len(sq) >= need and (best is None or (len(sq), score) > (len(best[1]), best[2])):
            if accept is None or accept(pts[idx][inside], sq):
                best = (pts[idx][inside], sq, score)
    return best


def square_contrast(grey: np.ndarray, blobs: np.ndarray, squares: np.ndarray,
                    board: tuple[int, int], sign: int) -> float:
    """Check of a lattice fit (step 3): the separation ``(mean_b − mean_o)/pooled σ`` of the
    image (sign-flipped for dark blobs, smoothed by a tenth of a square) sampled at the centres
    of the blob squares (b) and of the other squares (o) of the board, both placed by the
    homography through the blob centres. A true board scores well above 1; a lattice of
    something else (corners, texture) that happens to span the board scores ≈ 0."""
    cc, rr = np.meshgrid(np.arange(board[0]), np.arange(board[1]))
    allsq = np.stack([cc.ravel(), rr.ravel()], 1)
    h = _dlt(squares + 0.5, blobs, check_rank=False)
    if h is None:
        return 0.0
    side = _side_px(blobs)
    g = cv2.GaussianBlur(sign * grey.astype(np.float32), (0, 0), max(0.5, 0.1 * side))
    xy = apply_homography(h, allsq + 0.5)
    inside = np.isfinite(xy).all(1)
    inside &= (xy[:, 0] >= 0) & (xy[:, 0] <= g.shape[1] - 1)
    inside &= (xy[:, 1] >= 0) & (xy[:, 1] <= g.shape[0] - 1)
    vals = ndi.map_coordinates(g, [xy[inside, 1], xy[inside, 0]], order=1)
    par = (allsq[inside].sum(1) % 2) == (squares[0].sum() % 2)
    a, b = vals[par], vals[~par]
    if len(a) < 2 or len(b) < 2:
        return 0.0
    pooled = np.sqrt(0.5 * (a.var() + b.var())) + 1e-6
    return float((a.mean() - b.mean()) / pooled)


def _local_corners(blobs: np.ndarray, squares: np.ndarray, grid: np.ndarray,
                   radius: float) -> np.ndarray:
    """Each board point of ``grid`` through a homography fitted to the blobs within ``radius``
    squares of it (all blobs if fewer than 8 are that close)."""
    centres = squares + 0.5
    out = np.empty((len(grid), 2))
    h_all = _dlt(centres, blobs, check_rank=False)
    if h_all is None:
        raise InputError("board blobs", "degenerate: no homography through the blob centres")
    for n, q in enumerate(grid):
        near = np.linalg.norm(centres - q, axis=1) <= radius
        h = _dlt(centres[near], blobs[near], check_rank=False) if near.sum() >= 8 else None
        out[n] = apply_homography(h if h is not None else h_all, q[None])[0]
    return out


def find_board_lattice(image: np.ndarray, pattern: tuple[int, int] = (9, 6), *,
                       band: str = "thermal", name: str = "image",
                       sigmas: tuple[float, ...] | None = None,
                       local_radius: float = 2.6, min_contrast: float = 1.2) -> BoardCorners:
    """Inner corners of a chessboard of ``pattern = (cols, rows)`` inner corners (module
    docstring). ``band="thermal"``: warm squares as bright blobs, no corner refinement (the
    other squares show no edge); ``band="visible"``: dark squares as dark blobs, on the image
    downscaled to ≤ 640 px wide, corners refined by ``cornerSubPix`` at full resolution.
    Raises InputError naming ``name`` when no σ gives a full board lattice."""
    if band not in ("thermal", "visible"):
        raise InputError("band", f"expected 'thermal' or 'visible', got {band!r}")
    if len(pattern) != 2 or min(pattern) < 2:
        raise InputError("pattern", f"expected (cols, rows) inner corners ≥ 2, got {pattern}")
    if pattern[0] == pattern[1]:
        raise InputError("pattern", f"{pattern[0]}×{pattern[1]}: a square board has no "
                         "orientation; use a board with cols ≠ rows")
    grey = _grey_float(image, name)
    squares = (pattern[0] + 1, pattern[1] + 1)
    scale = 1.0
    work = grey
    if band == "visible" and grey.shape[1] > 640:
        scale = 640.0 / grey.shape[1]
        work = cv2.resize(grey, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    sign = 1 if band == "thermal" else -1
    if sigmas is None:
        sigmas = (0.8, 1.0, 1.3, 1.7, 2.2, 2.9, 3.7, 4.8, 6.3, 8.2)
    best = None
    for sg in sigmas:
        pts, resp = blob_peaks(work, sg, sign)
        fit = fit_square_lattice(
            pts, squares, responses=resp,
            accept=lambda b, q: square_contrast(work, b, q, squares, sign) >= min_contrast)
        if fit is not None and (best is None or fit[2] > best[3]):
            best = (sg, *fit)
    if best is None:
        raise InputError(name, f"chessboard of {pattern[0]}×{pattern[1]} inner corners not "
                         f"found (no {'warm' if band == 'thermal' else 'dark'}-square lattice "
                         f"of {squares[0]}×{squares[1]} squares)")
    sg, blobs, sq, _ = best
    if band == "visible":
        blobs = _mean_shift_centres(work, blobs, sign, iterations=5, radius=0.75)
    else:  # blurred warm blobs, peaked: a tighter window (diagonal neighbours spill into 0.75)
        blobs = _mean_shift_centres(work, blobs, sign, iterations=3, radius=0.55)
    blobs = (blobs + 0.5) / scale - 0.5
    cc, rr = np.meshgrid(np.arange(1, squares[0]), np.arange(1, squares[1]))
    grid = np.stack([cc.ravel(), rr.ravel()], 1).astype(np.float64)
    corners = _local_corners(blobs, sq, grid, local_radius)
    refined = np.zeros(len(corners), bool)
    if band == "visible":
        corners, refined = _refine_saddles(grey, corners, blobs, sq)
        corners, refined = _neighbour_check(corners, refined, grid, _side_px(blobs))
    return BoardCorners(corners, blobs, sq, refined, float(sg), squares)


def _side_px(blobs: np.ndarray) -> float:
    """Square side (px): the median nearest-neighbour blob distance / √2 (the neighbours are
    diagonal)."""
    d, _ = cKDTree(blobs).query(blobs, k=2)
    return float(np.median(d[:, 1])) / np.sqrt(2.0)


def _mean_shift_centres(grey: np.ndarray, blobs: np.ndarray, sign: int,
                        iterations: int = 5, radius: float = 0.75) -> np.ndarray:
    """Each blob centre moved to the centroid of its square, a few times over (mean shift):
    weights ``clip((I − T)/(hi − T), 0, 1)`` of the blob-bright image (the negated image for dark
    blobs) in a disc of radius 0.75 square — the whole square when the estimate is within 0.04
    square of its centre, so the centroid jumps to the centre — with ``lo``/``hi`` the 5th/95th
    percentiles of the surrounding 2-square patch and ``T = (lo + hi)/2`` (only the blob colour
    counts, whatever the shading). The DoG peak of a large flat square is poorly placed (its
    response is flat inside); the centroid of the square is not."""
    side = _side_px(blobs)
    g = sign * grey.astype(np.float64)  # the blobs → large values
    r = max(2.0, radius * side)
    k = int(np.ceil(side))
    oy, ox = np.mgrid[-k:k + 1, -k:k + 1]
    rr = ox * ox + oy * oy
    disc = (rr <= r * r)[None]
    padded = np.pad(g, k + 1, mode="edge")
    out = blobs.astype(np.float64).copy()
    for _ in range(iterations):
        xi = np.clip(np.rint(out[:, 0]).astype(int), 0, grey.shape[1] - 1)
        yi = np.clip(np.rint(out[:, 1]).astype(int), 0, grey.shape[0] - 1)
        patch = padded[yi[:, None, None] + oy[None] + k + 1, xi[:, None, None] + ox[None] + k + 1]
        lo, hi = np.percentile(patch.reshape(len(out), -1), [5, 95], axis=1)
        t = 0.5 * (lo + hi)
        w = np.clip((patch - t[:, None, None]) / (hi - t + 1e-9)[:, None, None], 0, 1) * disc
        tot = w.sum((1, 2))
        # a window cut by the image border would pull the centre inwards: keep the estimate
        ok = (tot > 1e-9) & (xi >= r) & (yi >= r)
        ok &= (xi <= grey.shape[1] - 1 - r) & (yi <= grey.shape[0] - 1 - r)
        new = out.copy()
        new[ok, 0] = xi[ok] + (w * ox[None]).sum((1, 2))[ok] / tot[ok]
        new[ok, 1] = yi[ok] + (w * oy[None]).sum((1, 2))[ok] / tot[ok]
        done = np.abs(new - out).max() < 0.01
        out = new
        if done:
            break
    return out


def _refine_saddles(grey: np.ndarray, corners: np.ndarray, blobs: np.ndarray,
                    squares: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    side = _side_px(blobs)
    win = max(2, int(round(0.25 * side)))
    g8 = cv2.normalize(grey, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 40, 0.01)
    c = corners.astype(np.float32).reshape(-1, 1, 2).copy()
    r = cv2.cornerSubPix(g8, c, (win, win), (-1, -1), crit).reshape(-1, 2).astype(np.float64)
    ok = np.linalg.norm(r - corners, axis=1) < 0.25 * side
    return np.where(ok[:, None], r, corners), ok


def _neighbour_check(corners: np.ndarray, refined: np.ndarray, grid: np.ndarray, side: float,
                     radius: float = 2.3, limit: float = 0.12) -> tuple[np.ndarray, np.ndarray]:
    """A refined corner that ``cornerSubPix`` pulled onto a neighbouring saddle (low-contrast
    squares) disagrees with its refined neighbours. Each corner is predicted by a homography
    fitted to the refined corners within ``radius`` squares of it (itself left out); the one
    farthest from its prediction, if more than ``limit`` squares, is marked not refined and the
    check repeats; at the end every corner not refined takes its prediction."""
    ok = refined.copy()

    def predict(n: int) -> np.ndarray | None:
        near = (np.linalg.norm(grid - grid[n], axis=1) <= radius) & ok
        near[n] = False
        if near.sum() < 6:
            return None
        h = _dlt(grid[near], corners[near], check_rank=False)
        return None if h is None else apply_homography(h, grid[n][None])[0]

    while ok.any():
        dev = np.zeros(len(grid))
        for n in np.nonzero(ok)[0]:
            p = predict(n)
            if p is not None:
                dev[n] = np.linalg.norm(p - corners[n])
        worst = int(np.argmax(dev))
        if dev[worst] <= limit * side:
            break
        ok[worst] = False
    out = corners.copy()
    for n in np.nonzero(~ok)[0]:
        p = predict(n)
        if p is not None:
            out[n] = p
    return out, ok


def fit_homography_board(visible: np.ndarray, thermal: np.ndarray,
                         pattern: tuple[int, int] = (9, 6),
                         names: tuple[str, str] = ("visible pattern image",
                                                   "thermal pattern image"),
                         mount_rotation_deg: float = 0.0,
                         ) -> tuple[HomographyFit, BoardCorners, BoardCorners]:
    """H (visible → thermal) from the board found by :func:`find_board_lattice` in both images
    (``names`` name them in errors); of the two labellings of the thermal board (as is, turned
    180°) the one whose H turns the image by the angle nearest ``mount_rotation_deg`` (0 =
    cameras upright to each other) is kept (:func:`~firesight.register.homography.
    fit_board_labelling`, shared with the OpenCV mode). Returns the fit (``dst`` = the thermal
    corners in the kept labelling) and both detections."""
    bv = find_board_lattice(visible, pattern, band="visible", name=names[0])
    bt = find_board_lattice(thermal, pattern, band="thermal", name=names[1])
    fit = fit_board_labelling(bv.corners, bt.corners, "board-lattice", mount_rotation_deg)
    return fit, bv, bt
