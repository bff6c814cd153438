"""The motion rule (spec §4, eqs. (20), (24)): fire moves unlike the camera.

- ``f_α`` — the camera's apparent motion direction: the circular mean of the Horn–Schunck flow's
  orientation over the frame (:func:`camera_orientation`; magnitude-weighted — the angle of the
  mean flow vector — or of unit vectors).
- ``f_OMT`` — the orientation of the OMT flow at each pixel.
- ``Δf = |f_α − f_OMT|`` wrapped to [0, π] (:func:`angle_difference`).
- ``P_FM = Δf > f̄`` on the essential pixels of (20) (:func:`motion_rule`): pixels whose OMT flow
  is negligible (``‖u‖ ≤ c·max ‖u‖``) are not fire-moving.

:func:`motion_rule_gated` is this project's variant (``decision = "gated"``, method
``visible-plus``): when the camera is (nearly) still, f_α is the direction of noise, so instead of
the angle test a pixel is fire-moving iff its OMT flow is essential and faster than
``min_speed``; when the camera moves, it is the thesis rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..config.motion import MotionConfig
from ..errors import InputError
from .omt_features import essential_pixels

__all__ = [
    "MotionConfig",
    "MotionRuleResult",
    "pyramid_level",
    "camera_orientation",
    "camera_flow",
    "angle_difference",
    "motion_rule",
    "motion_rule_gated",
    "fit_affine_flow",
    "affine_map",
    "compensate",
    "compensated_view",
    "level_map",
    "compensate_map",
    "map_view",
    "compensate_frame",
    "registration_slack",
]


def pyramid_level(shape: tuple[int, int], max_side: int) -> int:
    """The first pyramid level (halvings) at which ``max(shape)`` is at most ``max_side``."""
    if max_side < 1:
        raise InputError("max_side", f"must be positive, got {max_side}")
    side = max(shape)
    level = 0
    while side > max_side and min(shape) >= 2 ** (level + 4):
        side = (side + 1) // 2
        level += 1
    return level


def camera_flow(u: np.ndarray, v: np.ndarray, estimate: str = "mean") -> tuple[float, float]:
    """The camera's flow vector: the ``"mean"`` (float64) or the per-component ``"median"``."""
    if estimate == "median":
        return float(np.median(u)), float(np.median(v))
    if estimate != "mean":
        raise InputError("estimate", f"must be 'mean' or 'median', got {estimate!r}")
    return float(u.mean(dtype=np.float64)), float(v.mean(dtype=np.float64))


def camera_orientation(u: np.ndarray, v: np.ndarray, weighting: str = "magnitude") -> float:
    """``f_α`` in radians (−π, π]: circular mean of the flow orientation over the frame.

    ``"magnitude"``: each vector weighs its length, i.e. the angle of the mean vector;
    ``"unit"``: the angle of the mean unit vector (zero vectors are left out). A zero flow gives 0.
    """
    if u.shape != v.shape:
        raise InputError("v", f"shape {v.shape} differs from u's {u.shape}")
    if weighting == "magnitude":
        mu, mv = camera_flow(u, v)
    elif weighting == "unit":
        mag = np.hypot(u, v)
        nz = mag > 0
        if not nz.any():
            return 0.0
        mu = float((u[nz] / mag[nz]).sum(dtype=np.float64))
        mv = float((v[nz] / mag[nz]).sum(dtype=np.float64))
    else:
        raise InputError("weighting", f"must be 'magnitude' or 'unit', got {weighting!r}")
    if mu == 0.0 and mv == 0.0:
        return 0.0
    return math.atan2(mv, mu)


def angle_difference(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """``|a − b|`` of two angles (radians), wrapped to [0, π]."""
    d = np.abs(np.asarray(a, np.float32) - np.asarray(b, np.float32)) % np.float32(2 * np.pi)
    return np.minimum(d, np.float32(2 * np.pi) - d)


@dataclass(frozen=True, eq=False)
class MotionRuleResult:
    """``mask`` = P_FM (bool), ``delta_f`` = Δf (float32, radians), ``essential`` = Ω_e (20)."""

    mask: np.ndarray
    delta_f: np.ndarray
    essential: np.ndarray


def motion_rule(
    u: np.ndarray,
    v: np.ndarray,
    f_alpha: float,
    f_bar: float = math.pi / 4,
    c: float = 0.1,
    region: np.ndarray | None = None,
    quantile: float = 1.0,
) -> MotionRuleResult:
    """The thesis's rule (24): ``P_FM = (Δf > f̄) ∧ Ω_e`` with Ω_e the essential pixels (20).

    ``u, v`` is the OMT flow; ``region`` (bool) limits Ω (default: the whole array);
    ``quantile`` < 1 uses a robust max in (20) (see :func:`essential_pixels`).
    """
    if not 0.0 <= f_bar <= math.pi:
        raise InputError("f_bar", f"must be in [0, π], got {f_bar}")
    ess = essential_pixels(u, v, region, c, quantile)
    delta = angle_difference(f_alpha, np.arctan2(v, u))
    return MotionRuleResult(ess & (delta > f_bar), delta, ess)


def motion_rule_gated(
    u: np.ndarray,
    v: np.ndarray,
    camera: tuple[float, float],
    f_bar: float = math.pi / 4,
    c: float = 0.1,
    min_speed: float = 0.05,
    region: np.ndarray | None = None,
    weighting_angle: float | None = None,
    quantile: float = 1.0,
) -> MotionRuleResult:
    """Variant of (24) that stays meaningful for a still camera (``decision = "gated"``).

    ``camera`` is the mean HS flow vector (px/frame). If its length is below ``min_speed`` the
    camera is taken as still and ``P_FM = Ω_e ∧ (‖u_OMT‖ > min_speed)``; otherwise it is the
    thesis rule with ``f_α = weighting_angle`` (default: the angle of ``camera``).
    """
    cu, cv_ = camera
    f_alpha = math.atan2(cv_, cu) if weighting_angle is None else weighting_angle
    if math.hypot(cu, cv_) >= min_speed:
        return motion_rule(u, v, f_alpha, f_bar, c, region, quantile)
    ess = essential_pixels(u, v, region, c, quantile)
    delta = angle_difference(f_alpha, np.arctan2(v, u))
    moving = np.hypot(u, v) > min_speed
    return MotionRuleResult(ess & moving, delta, ess)


def fit_affine_flow(u: np.ndarray, v: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """Least-squares affine camera flow ``(u, v) = A·(x, y) + c`` of a (coarse) flow field.

    ``u, v`` are given on a grid ``scale`` times coarser than the target resolution, in target
    pixels per frame; returns the 2×3 matrix ``[A | c]`` in target pixel coordinates. One
    re-weighting pass drops the vectors with the largest residuals (beyond 2.5× the median),
    so a fire or another moving object does not drag the camera model.
    """
    if u.shape != v.shape:
        raise InputError("v", f"shape {v.shape} differs from u's {u.shape}")
    h, w = u.shape
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    x = (x.ravel() + 0.5) * scale - 0.5
    y = (y.ravel() + 0.5) * scale - 0.5
    design = np.stack([x, y, np.ones_like(x)], 1)
    target = np.stack([u.ravel(), v.ravel()], 1).astype(np.float64)
    keep = np.ones(len(x), bool)
    coef = np.zeros((3, 2))
    for _ in range(2):
        coef, *_ = np.linalg.lstsq(design[keep], target[keep], rcond=None)
        res = np.hypot(*(design @ coef - target).T)
        med = float(np.median(res))
        keep = res <= max(2.5 * med, 1e-6)
        if keep.sum() < 3:
            break
    return coef.T.copy()


def affine_map(affine: np.ndarray) -> np.ndarray:
    """The 3×3 map current → previous pixel of the affine flow ``u(x) = A·x + c``:
    ``x_prev = x − u(x) = (I − A)·x − c``."""
    a = np.asarray(affine, np.float64)
    return np.vstack([np.hstack([np.eye(2) - a[:, :2], -a[:, 2:]]), [0.0, 0.0, 1.0]])


def compensate(previous: np.ndarray, affine: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """``previous`` warped by the affine camera flow so it aligns with the current frame.

    ``affine`` is the 2×3 ``[A | c]`` of :func:`fit_affine_flow` in full-resolution pixels;
    ``previous`` is on a grid ``scale`` times coarser. The current frame sees the scene point
    of ``x − u(x)`` in the previous one, so the result samples ``previous`` there (bilinear,
    edges replicated): :func:`compensate_map` of :func:`affine_map`.
    """
    return compensate_map(previous, affine_map(affine), scale)


def compensated_view(shape: tuple[int, int], affine: np.ndarray, scale: float = 1.0,
                     margin: float = 1.0) -> np.ndarray:
    """Pixels of the current frame whose scene point was inside the previous frame.

    Where the camera's motion brings new ground into view, :func:`compensate` can only
    replicate the previous frame's edge, so any change there is an artefact, not motion: the
    mask is False at those pixels (and within ``margin`` level pixels of them). :func:`map_view`
    of :func:`affine_map`.
    """
    return map_view(shape, affine_map(affine), scale, margin)


def level_map(camera_map: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """A 3×3 map current → previous full-resolution pixel expressed on a grid ``scale`` times
    coarser (level pixel ``i`` covers full-resolution pixels ``[i·s, (i+1)·s)``, its centre at
    ``s·i + (s − 1)/2``)."""
    s = float(scale)
    to_full = np.array([[s, 0.0, 0.5 * (s - 1)], [0.0, s, 0.5 * (s - 1)], [0.0, 0.0, 1.0]])
    return np.linalg.solve(to_full, np.asarray(camera_map, np.float64) @ to_full)


def compensate_map(previous: np.ndarray, camera_map: np.ndarray,
                   scale: float = 1.0) -> np.ndarray:
    """:func:`compensate` for a camera model given as a 3×3 map current → previous
    full-resolution pixel (a homography, ``x_prev ~ M·[x; 1]``; any affine model too, via
    :func:`affine_map`). Bilinear, edges replicated."""
    m = level_map(camera_map, scale)
    h, w = previous.shape[:2]
    return cv2.warpPerspective(previous, m, (w, h),
                               flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_REPLICATE)


def map_view(shape: tuple[int, int], camera_map: np.ndarray, scale: float = 1.0,
             margin: float = 1.0) -> np.ndarray:
    """:func:`compensated_view` for a 3×3 camera map: pixels of the current frame (on the grid
    ``scale`` times coarser) whose scene point was inside the previous frame, ``margin`` level
    pixels from its edge."""
    m = level_map(camera_map, scale)
    h, w = shape
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    d = m[2, 0] * x + m[2, 1] * y + m[2, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        sx = (m[0, 0] * x + m[0, 1] * y + m[0, 2]) / d
        sy = (m[1, 0] * x + m[1, 1] * y + m[1, 2]) / d
    return ((d > 0) & (sx >= margin) & (sx <= w - 1 - margin) & (sy >= margin)
            & (sy <= h - 1 - margin))


def compensate_frame(previous: np.ndarray, camera_map: np.ndarray, level: int,
                     box: tuple[slice, slice] | None = None) -> np.ndarray:
    """The previous *full-resolution* frame warped by a 3×3 camera map (current → previous
    pixel; bilinear, edges replicated), then reduced to pyramid ``level`` by ``level``
    ``cv2.pyrDown`` steps — the same pyramid as the current frame's, so a rigid object matches
    its current appearance on that level exactly.

    ``box`` (two slices on the level grid) restricts the work to that part of the level: only
    the full-resolution pixels it depends on are warped (aligned to the level grid, padded by
    3 level pixels, where it reaches the image edge the edge is the pyramid's own border), and
    the result equals the whole-frame result inside ``box`` (tested). Returns the level image
    (whole level, or the ``box`` part).
    """
    h, w = previous.shape[:2]
    s = 2 ** level
    if box is None:
        y0, x0, y1, x1 = 0, 0, h, w
    else:
        pad = 3 * s
        y0 = max(0, box[0].start * s - pad)
        x0 = max(0, box[1].start * s - pad)
        y1 = min(h, box[0].stop * s + pad)
        x1 = min(w, box[1].stop * s + pad)
    shift = np.array([[1.0, 0.0, x0], [0.0, 1.0, y0], [0.0, 0.0, 1.0]])
    out = cv2.warpPerspective(previous, np.asarray(camera_map, np.float64) @ shift,
                              (x1 - x0, y1 - y0),
                              flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_REPLICATE)
    for _ in range(level):
        out = cv2.pyrDown(out)
    if box is None:
        return out
    ly, lx = y0 // s, x0 // s
    return out[box[0].start - ly:box[0].stop - ly, box[1].start - lx:box[1].stop - lx]


def registration_slack(previous: np.ndarray, current: np.ndarray, px: float) -> np.ndarray:
    """The compensated ``previous`` mass with the change a misregistration explains removed.

    A camera model that is off by ``px`` pixels (on this grid) changes the mass of a rigid
    object by up to ``|∇I|·px`` — along its outline, where the gradient is large. The temporal
    change ``I_t = current − previous`` is soft-thresholded by that amount,
    ``I_t' = sign(I_t)·max(|I_t| − px·|∇I|, 0)`` (``∇`` by central differences of ``current``),
    and ``current − I_t'`` is returned: what is left is change no misregistration of ``px``
    explains (a flame's flicker; its interior has little gradient). ``px`` ≤ 0 returns
    ``previous`` unchanged.
    """
    if px <= 0:
        return previous
    gy, gx = np.gradient(current)
    slack = np.float32(px) * np.hypot(gx, gy)
    change = current - previous
    return (current - np.sign(change) * np.maximum(np.abs(change) - slack, 0)).astype(
        np.float32)
