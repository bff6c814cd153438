"""The visible → thermal homography of a fixed camera head from image content (no target).

For co-mounted RGB and thermal cameras (one gimbal, as on the FLAME 3 drones) H is fixed
(spec §6, (55)–(56)); it can be found from ordinary scene pairs, because edges of the terrain
(field borders, roads, tree lines, the horizon) and of the fire appear in both bands.

Per pair (:func:`edge_image`): both images become *edge-strength* images — the gradient
magnitude (Sobel) of a contrast-normalised grey image, smoothed by a Gaussian (σ = ``sigma``
px) and standardised. The thermal image is the temperature map clipped to its own 1st–95th
percentiles (so terrain contrast is visible and the fire saturates rather than dominating).
Then (:func:`ecc_homography`) the enhanced-correlation-coefficient alignment of Evangelidis &
Psarakis (IEEE TPAMI 30 (2008) 1858–1865; ``cv2.findTransformECC``) maximises the correlation of
the two edge images over the homography, coarse to fine (an image pyramid, affine at the
coarsest level, homography above), from several initial zooms (the visible camera of such heads
has the wider field of view).

For several pairs (:func:`fit_content_homography`) each pair's fit is a candidate for the one H
of the head; the candidate with the highest mean correlation over *all* pairs is kept (a pair
whose edges mislead its own fit is outvoted by the others) and reported with its per-pair
correlations.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError

__all__ = ["edge_image", "ecc_homography", "edge_correlation", "ContentFit",
           "fit_content_homography", "thermal_display"]


def thermal_display(temperature: np.ndarray, lo_pct: float = 1.0, hi_pct: float = 95.0
                    ) -> np.ndarray:
    """A uint8 view of a temperature (or counts) map clipped to its own percentiles."""
    t = np.asarray(temperature, np.float32)
    if t.ndim != 2:
        raise InputError("thermal image", f"expected a 2-D temperature map, got {t.shape}")
    lo, hi = np.percentile(t[np.isfinite(t)], [lo_pct, hi_pct])
    if not hi > lo:
        hi = lo + 1.0
    return np.clip((t - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.uint8)


def edge_image(grey: np.ndarray, sigma: float = 2.0) -> np.ndarray:
    """Standardised, smoothed gradient magnitude (float32) of a uint8 grey image."""
    g = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(grey)
    f = g.astype(np.float32)
    gx = cv2.Sobel(f, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(f, cv2.CV_32F, 0, 1, ksize=3)
    m = cv2.GaussianBlur(cv2.magnitude(gx, gy), (0, 0), sigma)
    return ((m - m.mean()) / (m.std() + 1e-6)).astype(np.float32)


def _scale_h(h: np.ndarray, s: float) -> np.ndarray:
    """H of the images scaled by ``s`` (both planes)."""
    d = np.diag([s, s, 1.0])
    return d @ h @ np.linalg.inv(d)


def edge_correlation(h: np.ndarray, vis_edges: np.ndarray, th_edges: np.ndarray) -> float:
    """Correlation coefficient of the thermal edge image with the visible edge image warped
    into the thermal plane by ``h`` (visible → thermal), over the overlap."""
    hh, ww = th_edges.shape
    warped = cv2.warpPerspective(vis_edges, h, (ww, hh), flags=cv2.INTER_LINEAR,
                                 borderValue=np.nan)
    ok = np.isfinite(warped)
    if ok.sum() < 0.2 * ok.size:
        return -1.0
    a, b = warped[ok], th_edges[ok]
    a = a - a.mean()
    b = b - b.mean()
    return float((a * b).sum() / (np.sqrt((a * a).sum() * (b * b).sum()) + 1e-9))


def ecc_homography(vis_edges: np.ndarray, th_edges: np.ndarray, init: np.ndarray,
                   levels: int = 3, iterations: int = 200) -> tuple[np.ndarray, float]:
    """ECC alignment (module docstring) from ``init`` (visible → thermal); returns ``(H,
    correlation)``. Raises :class:`InputError` when ECC diverges at every level."""
    # ECC warps map template (thermal) coordinates to input (visible) ones: W = H⁻¹
    w = np.linalg.inv(init)
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, iterations, 1e-6)
    done = False
    for lev in range(levels - 1, -1, -1):
        s = 0.5 ** lev
        t = cv2.resize(th_edges, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
        v = cv2.resize(vis_edges, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
        ws = _scale_h(w, s).astype(np.float32)
        mode = cv2.MOTION_AFFINE if lev == levels - 1 and levels > 1 else cv2.MOTION_HOMOGRAPHY
        try:
            if mode == cv2.MOTION_AFFINE:
                wa = ws[:2].copy()
                _, wa = cv2.findTransformECC(t, v, wa, mode, crit, None, 5)
                ws = np.vstack([wa, [0, 0, 1]]).astype(np.float32)
            else:
                _, ws = cv2.findTransformECC(t, v, ws, mode, crit, None, 5)
            w = _scale_h(ws.astype(np.float64), 1.0 / s)
            done = True
        except cv2.error:
            continue
    if not done:
        raise InputError("content registration", "ECC did not converge from this start")
    h = np.linalg.inv(w)
    h /= h[2, 2]
    return h, edge_correlation(h, vis_edges, th_edges)


@dataclass(frozen=True)
class ContentFit:
    """The chosen H, its mean correlation over all pairs, the per-pair correlations, and the
    index of the pair it was fitted on."""

    H: np.ndarray
    correlation: float
    per_pair: tuple[float, ...]
    source: int


def _zoom(s: float, vis_shape: tuple[int, int], th_shape: tuple[int, int]) -> np.ndarray:
    """H that maps the visible image's centre to the thermal centre, zooming by ``s``."""
    (vh, vw), (th, tw) = vis_shape, th_shape
    base = np.diag([tw / vw, th / vh, 1.0])
    c = np.array([[1, 0, tw / 2], [0, 1, th / 2], [0, 0, 1.0]])
    z = np.diag([s, s, 1.0])
    return c @ z @ np.linalg.inv(c) @ base


def fit_content_homography(visible: Sequence[np.ndarray], thermal: Sequence[np.ndarray],
                           zooms: Sequence[float] = (1.0, 1.15, 1.3), sigma: float = 2.0
                           ) -> ContentFit:
    """One visible → thermal H for all pairs (module docstring). ``visible``: uint8 grey
    images; ``thermal``: uint8 grey images (e.g. :func:`thermal_display` of the °C maps)."""
    if not visible or len(visible) != len(thermal):
        raise InputError("content registration", "needs the same number (≥ 1) of visible and "
                         "thermal images")
    ve = [edge_image(v, sigma) for v in visible]
    te = [edge_image(t, sigma) for t in thermal]
    cands: list[tuple[np.ndarray, int]] = []
    for i, (v, t) in enumerate(zip(ve, te, strict=True)):
        best: tuple[float, np.ndarray] | None = None
        for z in zooms:
            try:
                h, c = ecc_homography(v, t, _zoom(z, v.shape, t.shape))
            except InputError:
                continue
            if best is None or c > best[0]:
                best = (c, h)
        if best is not None:
            cands.append((best[1], i))
    if not cands:
        raise InputError("content registration", "ECC failed on every pair")
    scored = []
    for h, i in cands:
        per = tuple(edge_correlation(h, v, t) for v, t in zip(ve, te, strict=True))
        scored.append((float(np.mean(per)), h, per, i))
    c, h, per, i = max(scored, key=lambda s: s[0])
    return ContentFit(h, c, per, i)
