"""A synthetic scene for the motion-rule tests: a panning camera over a textured floor with a
rigid fire-coloured patch (moves only with the camera) and a flickering one (moves with the
camera *and* flickers). Exact masks of both patches per frame."""

from __future__ import annotations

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
