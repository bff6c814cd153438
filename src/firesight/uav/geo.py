"""Geolocation of a detection (the thesis's future work, spec §9): pixel + pose + camera → ground.

The ray through the detection's pixel is intersected with the ground: the plane ``z = ground_z``
or, when a :class:`HeightMap` is given, the terrain (fixed-point iteration on the ray). The 1-σ
uncertainty propagates pixel, position and attitude noise through the numerical Jacobian of that
map (first order); :func:`fuse` averages estimates over the confirmation views by inverse
covariance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .camera import Camera, Pose

__all__ = ["HeightMap", "GeoEstimate", "ground_point", "geolocate", "fuse", "with_extent"]


@dataclass(frozen=True, eq=False)
class HeightMap:
    """Terrain height [m] on a regular grid: ``heights[row, col]`` at ``(x_min + col·cell,
    y_min + row·cell)``; bilinear in between, clamped at the edges."""

    heights: np.ndarray
    x_min: float
    y_min: float
    cell: float

    def __call__(self, x: float, y: float) -> float:
        h = self.heights
        c = min(max((x - self.x_min) / self.cell, 0.0), h.shape[1] - 1.0)
        r = min(max((y - self.y_min) / self.cell, 0.0), h.shape[0] - 1.0)
        c0, r0 = min(int(c), h.shape[1] - 2), min(int(r), h.shape[0] - 2)
        fc, fr = c - c0, r - r0
        top = h[r0, c0] * (1 - fc) + h[r0, c0 + 1] * fc
        bot = h[r0 + 1, c0] * (1 - fc) + h[r0 + 1, c0 + 1] * fc
        return float(top * (1 - fr) + bot * fr)


@dataclass(frozen=True)
class GeoEstimate:
    """A ground position ``(x, y)`` [m] with its 2×2 covariance; ``sigma`` = √(trace/2).

    ``cov_corr`` is the part of ``cov`` that is correlated from frame to frame (pose error from a
    GNSS/AHRS that wanders slowly, the object's extent): averaging frames does not shrink it."""

    x: float
    y: float
    cov: tuple[tuple[float, float], tuple[float, float]]
    n: int = 1
    cov_corr: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))

    @property
    def sigma(self) -> float:
        return math.sqrt(max(0.0, 0.5 * (self.cov[0][0] + self.cov[1][1])))

    def to_json(self) -> dict:
        return {"x": self.x, "y": self.y, "sigma": self.sigma, "n": self.n}


def ground_point(camera: Camera, pose: Pose, u: float, v: float, ground_z: float = 0.0,
                 heightmap: HeightMap | None = None, iterations: int = 20) -> tuple[float, float]:
    """Where the ray through pixel ``(u, v)`` meets the ground; raises if it points upwards."""
    return _ground_point(camera, camera.center(pose), camera.rotation(pose), u, v, ground_z,
                         heightmap, iterations)


def _ground_point(camera: Camera, c: np.ndarray, rot: np.ndarray, u: float, v: float,
                  ground_z: float, heightmap: HeightMap | None,
                  iterations: int) -> tuple[float, float]:
    """:func:`ground_point` from the optical centre ``c`` and ``R_ec`` = ``rot`` of the pose
    (the ray as :meth:`Camera.ray` forms it), so pixels of one pose share them."""
    K = camera.K
    d = rot @ np.array([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], 1.0])
    d = d / np.linalg.norm(d)
    if d[2] >= -1e-9:
        raise InputError("geolocation", f"pixel ({u:.1f}, {v:.1f}) looks above the horizon")
    zg = ground_z if heightmap is None else heightmap(c[0], c[1])
    p = c + d * (zg - c[2]) / d[2]
    if heightmap is not None:
        for _ in range(iterations):
            zg_new = heightmap(p[0], p[1])
            p = c + d * (zg_new - c[2]) / d[2]
            if abs(zg_new - zg) < 1e-6:
                break
            zg = zg_new
    return float(p[0]), float(p[1])


def geolocate(camera: Camera, pose: Pose, u: float, v: float, *, pixel_sigma: float = 1.0,
              position_sigma: float = 0.0, attitude_sigma: float = 0.0, ground_z: float = 0.0,
              heightmap: HeightMap | None = None, pose_sigmas: tuple[float, ...] | None = None,
              pose_correlated: bool = False) -> GeoEstimate:
    """:func:`ground_point` with a first-order covariance from pixel, position and attitude σ.

    ``pixel_sigma`` [px] is the centroid's uncertainty, ``position_sigma`` [m] and
    ``attitude_sigma`` [rad] the pose's (independent, isotropic); ``pose_sigmas`` (6 values:
    x, y, z [m], roll, pitch, yaw [rad]) overrides them per axis, e.g. from the estimator's
    covariance. ``pose_correlated``: the pose part goes into ``cov_corr`` too (a pose error that
    does not average over a hover).
    """
    x0 = np.array([u, v, pose.x, pose.y, pose.z, pose.roll, pose.pitch, pose.yaw], float)
    ps = list(pose_sigmas) if pose_sigmas is not None else \
        [position_sigma] * 3 + [attitude_sigma] * 3
    sig = np.array([pixel_sigma] * 2 + ps, float)

    base = Pose(*x0[2:])
    c0, r0 = camera.center(base), camera.rotation(base)

    def f(q: np.ndarray, same_pose: bool = False) -> np.ndarray:
        if same_pose:  # a pixel step: the pose's centre and rotation are x0's
            return np.array(_ground_point(camera, c0, r0, q[0], q[1], ground_z, heightmap, 20))
        return np.array(ground_point(camera, Pose(*q[2:]), q[0], q[1], ground_z, heightmap))

    p0 = f(x0, True)
    cov = np.zeros((2, 2))
    corr = np.zeros((2, 2))
    steps = [0.5, 0.5, 1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5]
    for i, s in enumerate(sig):
        if s <= 0:
            continue
        q = x0.copy()
        q[i] += steps[i]
        col = (f(q, i < 2) - p0) / steps[i]
        cov += np.outer(col, col) * s * s
        if pose_correlated and i >= 2:
            corr += np.outer(col, col) * s * s
    return GeoEstimate(float(p0[0]), float(p0[1]), _t2(cov), 1, _t2(corr))


def _t2(c: np.ndarray) -> tuple[tuple[float, float], tuple[float, float]]:
    return ((float(c[0, 0]), float(c[0, 1])), (float(c[1, 0]), float(c[1, 1])))


def with_extent(g: GeoEstimate, sigma: float) -> GeoEstimate:
    """``g`` with an isotropic correlated term ``sigma`` [m] added (the object's extent: where in
    the blob the fire's position is does not average out over frames)."""
    s2 = sigma * sigma
    c, k = g.cov, g.cov_corr
    return GeoEstimate(g.x, g.y, ((c[0][0] + s2, c[0][1]), (c[1][0], c[1][1] + s2)), g.n,
                       ((k[0][0] + s2, k[0][1]), (k[1][0], k[1][1] + s2)))


def fuse(estimates: Sequence[GeoEstimate], floor: float = 1e-6) -> GeoEstimate:
    """Inverse-covariance weighted mean of the estimates (the confirmation views).

    The independent parts (``cov − cov_corr``) are fused by information; the correlated parts
    are common to all views (a slowly wandering pose error), so their mean is added back
    undiminished. ``floor`` [m²] regularises covariances that are exactly zero.
    """
    if not estimates:
        raise InputError("geolocation", "no estimates to fuse")
    info = np.zeros((2, 2))
    vec = np.zeros(2)
    corr = np.zeros((2, 2))
    for e in estimates:
        k = np.array(e.cov_corr)
        c = np.array(e.cov) - k + np.eye(2) * floor
        w = np.linalg.inv(c)
        info += w
        vec += w @ np.array([e.x, e.y])
        corr += k / len(estimates)
    cov = np.linalg.inv(info)
    m = cov @ vec
    return GeoEstimate(float(m[0]), float(m[1]), _t2(cov + corr), sum(e.n for e in estimates),
                       _t2(corr))
