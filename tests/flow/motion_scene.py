"""A synthetic scene for the motion-rule tests: a panning camera over a textured floor with a
rigid fire-coloured patch (moves only with the camera) and a flickering one (moves with the
camera *and* flickers). Exact masks of both patches per frame."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from firesight.synth import forest_floor

ORANGE = np.array([1.0, 0.55, 0.08], np.float32)


@dataclass(frozen=True)
class Scene:
    frames: list[np.ndarray]
    rigid: list[np.ndarray]
    flicker: list[np.ndarray]
    pan: tuple[float, float]


def _gauss(h, w, cx, cy, s):
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    return np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * s * s))


def render_scene(n=8, size=(128, 200), pan=(1.5, 0.5), seed=0, flicker=True) -> Scene:
    h, w = size
    rng = np.random.default_rng(seed)
    pad = 40
    H, W = h + 2 * pad, w + 2 * pad
    floor = forest_floor(H, W, seed).astype(np.float32) / 255
    # Rigid patch: a textured orange disk painted on the world.
    rigid_a = np.clip(1.3 * _gauss(H, W, pad + 0.28 * w, pad + 0.5 * h, 9) - 0.3, 0, 1)
    rigid_a *= 0.75 + 0.25 * _gauss(H, W, pad + 0.26 * w, pad + 0.46 * h, 4)
    world = floor * (1 - rigid_a[..., None]) + ORANGE * rigid_a[..., None]
    frames, rigid, flick = [], [], []
    fx, fy = pad + 0.7 * w, pad + 0.5 * h
    for k in range(n):
        img = world.copy()
        fa = np.zeros((H, W), np.float32)
        if flicker:
            for _ in range(5):     # tongues of flame appearing and vanishing
                fa += rng.uniform(0.3, 1.0) * _gauss(
                    H, W, fx + rng.uniform(-7, 7), fy + rng.uniform(-7, 7), rng.uniform(3, 6))
        else:
            fa += _gauss(H, W, fx, fy, 9)
        fa = np.clip(fa, 0, 1)
        img = img * (1 - fa[..., None]) + ORANGE * fa[..., None]
        dx, dy = pan[0] * k, pan[1] * k
        m = np.float32([[1, 0, pad + dx], [0, 1, pad + dy]])
        warp = lambda a, m=m, f=cv2.INTER_LINEAR: cv2.warpAffine(  # noqa: E731
            a, m, (w, h), flags=f | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT)
        frames.append((np.clip(warp(img), 0, 1) * 255).astype(np.uint8))
        rigid.append(warp(rigid_a) > 0.3)
        flick.append(warp(fa) > 0.3)
    return Scene(frames, rigid, flick, pan)


ROOF = (np.array([165, 55, 40], np.float32) / 255, np.array([185, 70, 50], np.float32) / 255)


def render_uav_scene(n=14, size=(240, 320), seed=0, fps=12.5, altitude=12.0,
                     speed=(4.0, 0.0), roll=0.2, pitch=0.15, flicker=True) -> Scene:
    """A body-fixed nadir camera on a quadrotor that pitches and rolls, over flat ground.

    The camera (:class:`firesight.uav.camera.Camera`, pinhole, fx = 0.75·width, the top of the
    image towards the vehicle's front) flies at ``altitude`` m with ground ``speed`` (m/s, east
    = forward) while rolling and pitching sinusoidally (amplitudes ``roll``, ``pitch`` rad at
    1.6 and 1.1 Hz) — like the simulator's vehicle at a turn: up to ≈ 40 px/frame of image
    motion with strong perspective. The ground is a forest floor (20 px/m) with a static
    two-tone red roof (1.8 m × 3 m) just ahead of the first view, so it enters through the top
    border (and the swinging view cuts it), and a flickering orange patch (flame tongues
    appearing and vanishing) painted on the ground. ``rigid`` / ``flicker`` are the exact image
    masks of the roof / the flame.
    """
    from firesight.uav.camera import Camera, Pose, raster_affine
    from firesight.uav.params import CameraParams

    h, w = size
    cam = Camera(CameraParams(width=w, height=h))
    ppm = 20.0
    side = 40.0
    n_px = int(side * ppm)
    rng = np.random.default_rng(seed)
    floor = forest_floor(n_px, n_px, seed).astype(np.float32) / 255
    aff = raster_affine(-side / 2, side / 2, ppm)   # raster (col, row) → world (X, Y)
    yy, xx = np.mgrid[0:n_px, 0:n_px].astype(np.float32)
    wx, wy = xx / ppm - side / 2, side / 2 - yy / ppm

    roof_x = 0.5 * h / cam.K[1, 1] * altitude + 1.0     # just beyond the top of the first view
    roof = (np.abs(wx - roof_x) <= 0.9) & (np.abs(wy - 1.5) <= 1.5)
    ridge = roof & (wx > roof_x)
    world = floor.copy()
    world[roof] = ROOF[0]
    world[ridge] = ROOF[1]
    world = cv2.GaussianBlur(world, (0, 0), 0.7)     # anti-aliased edges, as a renderer draws
    fx, fy = 2.5, -1.0
    frames, rigid, flick = [], [], []
    for k in range(n):
        t = k / fps
        pose = Pose(speed[0] * t, speed[1] * t, altitude,
                    roll * math.sin(2 * math.pi * 1.6 * t),
                    pitch * math.sin(2 * math.pi * 1.1 * t + 1.0), 0.0)
        img = world.copy()
        fa = np.zeros((n_px, n_px), np.float32)
        if flicker:
            for _ in range(5):
                cx, cy = fx + rng.uniform(-0.35, 0.35), fy + rng.uniform(-0.35, 0.35)
                s = rng.uniform(0.15, 0.3)
                fa += rng.uniform(0.3, 1.0) * np.exp(-((wx - cx) ** 2 + (wy - cy) ** 2)
                                                     / (2 * s * s))
        fa = np.clip(fa, 0, 1)
        img = img * (1 - fa[..., None]) + ORANGE * fa[..., None]
        hmat = cam.ground_homography(pose) @ aff

        def warp(a, hmat=hmat, f=cv2.INTER_LINEAR):
            return cv2.warpPerspective(a, hmat, (w, h), flags=f, borderMode=cv2.BORDER_REFLECT)

        frame = np.clip(warp(img), 0, 1) * 255
        frame += rng.normal(0.0, 1.5, (h, w, 1)).astype(np.float32)   # sensor noise
        frames.append(np.clip(frame + 0.5, 0, 255).astype(np.uint8))
        rigid.append(warp(roof.astype(np.float32)) > 0.5)
        flick.append(warp(fa) > 0.3)
    return Scene(frames, rigid, flick, (float(speed[0]), float(speed[1])))
