"""Pinhole camera under the vehicle looking down (Table 3.2), and ground rendering by homography.

Frames: earth ENU (x east, y north, z up); body (x forward, y left, z up), ``R_eb = Rz(ψ)·Ry(θ)·
Rx(φ)`` — the rotation whose third column is the thrust direction of (26); camera (x right in
the image, y down in the image, z along the optical axis). With ``tilt_deg = 0`` the optical axis
is the body's −z and the top of the image points to the vehicle's front.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .params import CameraParams

__all__ = ["Pose", "Camera", "rotation_ebody", "raster_affine"]


@dataclass(frozen=True)
class Pose:
    """Vehicle pose: position [m] and Euler angles roll φ, pitch θ, yaw ψ [rad]."""

    x: float
    y: float
    z: float
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0

    @classmethod
    def from_state(cls, s: tuple[float, ...]) -> Pose:
        """The pose part of the 16-state vector of :mod:`firesight.uav.dynamics`."""
        return cls(float(s[0]), float(s[1]), float(s[2]), float(s[3]), float(s[4]), float(s[5]))

    def to_json(self) -> dict[str, float]:
        return {"x": self.x, "y": self.y, "z": self.z, "roll": self.roll, "pitch": self.pitch,
                "yaw": self.yaw}


def rotation_ebody(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``R_eb = Rz(ψ)·Ry(θ)·Rx(φ)``: body vectors → earth vectors."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ])


def raster_affine(x_min: float, y_max: float, px_per_m: float) -> np.ndarray:
    """3×3 map from ground-raster pixel ``(col, row, 1)`` to world ``(X, Y, 1)``.

    Row 0 is the north edge ``y_max``; columns grow east from ``x_min``.
    """
    s = 1.0 / px_per_m
    return np.array([[s, 0.0, x_min], [0.0, -s, y_max], [0.0, 0.0, 1.0]])


class Camera:
    """The pinhole model of :class:`CameraParams`: intrinsics ``K`` and the mounting rotation."""

    def __init__(self, params: CameraParams | None = None):
        self.params = params or CameraParams()
        p = self.params
        self.K = np.array([[p.fx, 0.0, (p.width - 1) / 2.0],
                           [0.0, p.fy, (p.height - 1) / 2.0],
                           [0.0, 0.0, 1.0]])
        a = math.radians(p.tilt_deg)
        r_bc0 = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        rx = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)],
                       [0.0, math.sin(a), math.cos(a)]])
        self.R_bc = r_bc0 @ rx
        self._gimbal: tuple[np.ndarray, tuple[float, float, float]] | None = None

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        return self.params.width, self.params.height

    def rotation(self, pose: Pose) -> np.ndarray:
        """``R_ec``: camera vectors → earth vectors (with a gimbal, only the yaw counts)."""
        if self.params.gimbal:
            if self._gimbal is not None:
                r_cmd, (r0, p0, y0) = self._gimbal
                return rotation_ebody(pose.roll - r0, pose.pitch - p0, pose.yaw - y0) @ r_cmd
            return rotation_ebody(0.0, 0.0, pose.yaw) @ self.R_bc
        return rotation_ebody(pose.roll, pose.pitch, pose.yaw) @ self.R_bc

    def point(self, est: Pose, aim: tuple[float, float, float] | None) -> None:
        """Command the gimbal from the *estimated* pose ``est``: optical axis at the earth point
        ``aim`` (None: straight down), image top towards the heading. The command is an
        earth-frame rotation held by the stabiliser, which sees the attitude through the same
        AHRS: for any pose, :meth:`rotation` is the command rotated by the pose's attitude minus
        ``est``'s (the true pose → the stabiliser's error; the estimate → the command)."""
        if not self.params.gimbal:
            return
        r = (self._look_at(est, aim) if aim is not None
             else rotation_ebody(0.0, 0.0, est.yaw) @ self.R_bc)
        self._gimbal = (r, (est.roll, est.pitch, est.yaw))

    def _look_at(self, pose: Pose, aim: tuple[float, float, float]) -> np.ndarray:
        c = np.array([pose.x, pose.y, pose.z])
        z = np.asarray(aim, float) - c
        n = np.linalg.norm(z)
        if n < 1e-6 or z[2] > -1e-3 * n:  # not below the vehicle: straight down
            return rotation_ebody(0.0, 0.0, pose.yaw) @ self.R_bc
        z = z / n
        fwd = np.array([math.cos(pose.yaw), math.sin(pose.yaw), 0.0])
        up = fwd - z * float(fwd @ z)  # image top (−y_cam) towards the heading
        if np.linalg.norm(up) < 1e-6:
            up = np.array([-math.sin(pose.yaw), math.cos(pose.yaw), 0.0]) - z * 0.0
        y = -up / np.linalg.norm(up)
        x = np.cross(y, z)
        return np.column_stack([x, y, z])

    def center(self, pose: Pose) -> np.ndarray:
        """Optical centre in the earth frame (``mount_offset`` below the vehicle centre)."""
        r = rotation_ebody(pose.roll, pose.pitch, pose.yaw)
        return np.array([pose.x, pose.y, pose.z]) + r @ np.array([0.0, 0.0,
                                                                   -self.params.mount_offset])

    def project(self, pose: Pose, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Earth points (N×3) → pixels (N×2, x right, y down) and depths (N,)."""
        pts = np.atleast_2d(np.asarray(points, float))
        pc = (pts - self.center(pose)) @ self.rotation(pose)  # rows: R_ceᵀ applied
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (pc[:, :2] / z[:, None]) * [self.K[0, 0], self.K[1, 1]] + self.K[:2, 2]
        return uv, z

    def ray(self, pose: Pose, u: float, v: float) -> np.ndarray:
        """Unit earth-frame direction of the ray through pixel ``(u, v)``."""
        d = np.array([(u - self.K[0, 2]) / self.K[0, 0], (v - self.K[1, 2]) / self.K[1, 1], 1.0])
        d = self.rotation(pose) @ d
        return d / np.linalg.norm(d)

    def ground_homography(self, pose: Pose, ground_z: float = 0.0) -> np.ndarray:
        """3×3 ``H`` with ``pixel ~ H·(X, Y, 1)`` for earth points on the plane ``z = ground_z``."""
        r_ce = self.rotation(pose).T
        t = -r_ce @ self.center(pose)
        m = np.column_stack([r_ce[:, 0], r_ce[:, 1], r_ce[:, 2] * ground_z + t])
        return self.K @ m

    def footprint(self, pose: Pose, ground_z: float = 0.0) -> np.ndarray:
        """The four image corners on the ground (4×2 earth ``X, Y``), clockwise from top-left."""
        w, h = self.size
        h_inv = np.linalg.inv(self.ground_homography(pose, ground_z))
        c = np.array([[0, 0, 1], [w - 1, 0, 1], [w - 1, h - 1, 1], [0, h - 1, 1]], float).T
        g = h_inv @ c
        return (g[:2] / g[2]).T

    def render(self, raster: np.ndarray, affine: np.ndarray, pose: Pose,
               ground_z: float = 0.0, border: int | tuple = 0) -> np.ndarray:
        """The camera's view of a flat ground ``raster`` whose pixels map to earth by ``affine``.

        ``cv2.warpPerspective`` with the homography ``H_image←raster = H·affine`` (bilinear).
        """
        m = self.ground_homography(pose, ground_z) @ affine
        w, h = self.size
        return cv2.warpPerspective(raster, m, (w, h), flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_CONSTANT, borderValue=border)
