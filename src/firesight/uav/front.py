"""The fire front seen from the air and its rate of spread (issue 16 item 5).

Each frame of a confirmation hover or of the observation hold gives a *front observation*: the
detected fire mask of the blobs near the fire, projected to the ground through the (estimated)
camera pose — as the ground convex hull of the mask's pixel corners (a homography maps the hull
of the pixels to the hull of their ground points). From a series of them:

- **support** ``h(θ, t) = max_p p·u_θ`` — how far the front reaches in the direction ``u_θ``;
  for the FBP ellipse of :mod:`firesight.uav.spread` (homothetic about the ignition point) it
  grows linearly, at ``u_θ·c + √(a² cos²(θ − θ_w) + b² sin²(θ − θ_w))`` per second, which is
  largest — the head rate of spread ``R_H`` — in the spread direction ``θ_w``;
- **head rate of spread**: the least-squares slope of ``h(θ, t)`` against ``t`` — one slope,
  one intercept per *segment* (the hulls of one hover are registered to its first frame, so the
  navigation error is one constant per segment) — with one refit dropping residuals beyond
  3 × 1.4826·MAD, for ``θ`` every 5° (the direction with the largest slope, refined by a
  parabola through its neighbours) or along a given ``axis``;
- **equal-area radius rate**: the slope of ``√(A/π)`` with ``A`` the hull's area (the burned +
  burning area inside the outer front), truth ``(R_H + R_B)/(2√LB)``.

σ of a slope: the least-squares standard error with the frames treated as independent (frames
of one hover share its pose error, so this is a lower bound; stated in the summary).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["FrontObservation", "SpreadEstimate", "estimate_spread", "ground_hull", "fit_slope"]


@dataclass(frozen=True, eq=False)
class FrontObservation:
    """One frame's front: time [s], the ground hull (N×2 earth ``x, y`` [m]) and its
    *segment* — frames of one segment (one hover, registered to its first frame) share a ground
    frame; between segments the navigation error may differ by an unknown offset."""

    t: float
    hull: np.ndarray
    segment: int = 0

    @property
    def area(self) -> float:
        return float(cv2.contourArea(self.hull.astype(np.float32)))


@dataclass(frozen=True)
class SpreadEstimate:
    """Rate of spread from front observations: head rate ``ros`` [m/s] with σ, its direction
    [deg CCW from east] (given or estimated), the equal-area radius rate [m/s] with σ, and the
    data used (frames, time span [s], outliers dropped)."""

    ros: float
    ros_sigma: float
    direction: float
    direction_given: bool
    radius_rate: float
    radius_rate_sigma: float
    frames: int
    span: float
    dropped: int

    def to_json(self) -> dict[str, float | int | bool]:
        return {"ros_m_s": round(self.ros, 5), "ros_sigma_m_s": round(self.ros_sigma, 5),
                "direction_deg": round(self.direction % 360.0, 2),
                "direction_given": self.direction_given,
                "radius_rate_m_s": round(self.radius_rate, 5),
                "radius_rate_sigma_m_s": round(self.radius_rate_sigma, 5),
                "frames": self.frames, "span_s": round(self.span, 2), "dropped": self.dropped}


def ground_hull(mask: np.ndarray, bbox: tuple[int, int, int, int],
                h_inv: np.ndarray) -> np.ndarray | None:
    """Ground convex hull (N×2) of the mask pixels inside ``bbox`` through ``h_inv`` (image →
    ground homography); None for fewer than 3 pixels or points behind the camera."""
    x, y, w, h = bbox
    ys, xs = np.nonzero(mask[y:y + h, x:x + w])
    if xs.size < 3:
        return None
    pts = np.column_stack([xs + x, ys + y]).astype(np.float32)
    hull = cv2.convexHull(pts)[:, 0, :]
    # the corners of the hull's pixels, then their hull (pixel (u, v) covers [u, u+1]×[v, v+1])
    corners = (hull[:, None, :] + np.array([[0, 0], [1, 0], [0, 1], [1, 1]], np.float32)
               ).reshape(-1, 2)
    hull = cv2.convexHull(corners)[:, 0, :].astype(float)
    g = h_inv @ np.vstack([hull.T, np.ones(len(hull))])
    if np.any(g[2] <= 0):
        return None
    return (g[:2] / g[2]).T


def fit_slope(t: np.ndarray, y: np.ndarray, reject: bool = True,
              groups: np.ndarray | None = None) -> tuple[float, float, np.ndarray]:
    """Least-squares slope of ``y(t)`` and its standard error — one slope, one intercept per
    group (``groups``: an id per sample; None = one group) — with ``reject`` one refit after
    dropping residuals beyond 3 robust σ (1.4826·MAD). Returns ``(slope, σ, kept mask)``."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    g = np.zeros(len(t), int) if groups is None else np.unique(groups, return_inverse=True)[1]

    def lsq(keep: np.ndarray) -> tuple[float, float, np.ndarray]:
        n_g = int(g.max()) + 1 if len(g) else 0
        cnt = np.bincount(g[keep], minlength=n_g).astype(float)
        ok = cnt > 0
        tm = np.zeros(n_g)
        ym = np.zeros(n_g)
        tm[ok] = np.bincount(g[keep], t[keep], n_g)[ok] / cnt[ok]
        ym[ok] = np.bincount(g[keep], y[keep], n_g)[ok] / cnt[ok]
        dt, dy = t - tm[g], y - ym[g]
        sxx = float(np.sum(dt[keep] ** 2))
        dof = int(keep.sum()) - int(ok.sum()) - 1
        if dof < 1 or sxx <= 0:
            return float("nan"), float("nan"), np.zeros(len(t))
        slope = float(np.sum(dt[keep] * dy[keep]) / sxx)
        res = dy - slope * dt
        return slope, math.sqrt(float(np.sum(res[keep] ** 2)) / dof / sxx), res

    keep = np.ones(len(t), bool)
    slope, sigma, res = lsq(keep)
    if reject and np.isfinite(slope):
        mad = 1.4826 * float(np.median(np.abs(res)))
        new = np.abs(res) <= 3.0 * max(mad, 1e-9)
        if new.sum() >= 3 and not new.all():
            keep = new
            slope, sigma, _ = lsq(keep)
    return slope, sigma, keep


def estimate_spread(obs: Sequence[FrontObservation], axis_deg: float | None = None,
                    min_frames: int = 10, min_span: float = 20.0,
                    step_deg: float = 5.0) -> SpreadEstimate | None:
    """The head rate of spread, its direction and the equal-area radius rate from ``obs``
    (see the module docstring); None with fewer than ``min_frames`` frames or a time span
    under ``min_span`` s."""
    if len(obs) < min_frames:
        return None
    t = np.array([o.t for o in obs], float)
    if float(t.max() - t.min()) < min_span:
        return None
    if axis_deg is None:
        thetas = np.radians(np.arange(0.0, 360.0, step_deg))
    else:
        thetas = np.array([math.radians(axis_deg)])
    u = np.column_stack([np.cos(thetas), np.sin(thetas)])  # K×2
    seg = np.array([o.segment for o in obs])
    support = np.array([np.max(o.hull @ u.T, axis=0) for o in obs])  # N×K
    fits = [fit_slope(t, support[:, k], groups=seg) for k in range(len(thetas))]
    slopes = np.array([f[0] for f in fits])
    if not np.isfinite(slopes).any():
        return None
    k = int(np.nanargmax(slopes))
    ros, sig, keep = fits[k]
    direction = math.degrees(thetas[k])
    if axis_deg is None and len(thetas) >= 3:
        y0, y1, y2 = slopes[(k - 1) % len(thetas)], slopes[k], slopes[(k + 1) % len(thetas)]
        den = y0 - 2 * y1 + y2
        if np.isfinite(den) and den < 0:
            off = float(np.clip(0.5 * (y0 - y2) / den, -0.5, 0.5))
            direction += off * step_deg
    radius = np.sqrt(np.array([o.area for o in obs]) / math.pi)
    rr, rr_sig, _ = fit_slope(t, radius, groups=seg)
    return SpreadEstimate(ros, sig, direction % 360.0, axis_deg is not None, rr, rr_sig,
                          len(obs), float(t.max() - t.min()), int((~keep).sum()))
