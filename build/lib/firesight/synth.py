"""A small synthetic clip for the demo and tests: a flickering fire over a textured forest floor.

Not evaluation data — real data lives outside the repository (see ``../shared/data``). The clip
has exact ground-truth masks, a static fire-coloured distractor (a red-brown roof) and an optional
slow camera pan, so every stage can be exercised without downloads.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["SyntheticClip", "forest_floor", "render_clip"]


@dataclass(frozen=True)
class SyntheticClip:
    """Frames (uint8 RGB, T×H×W×3) and ground-truth fire masks (bool, T×H×W)."""

    frames: np.ndarray
    masks: np.ndarray
    fps: float


def _smooth_noise(rng: np.random.Generator, h: int, w: int, scale: float) -> np.ndarray:
    n = rng.standard_normal((max(2, int(h / scale)), max(2, int(w / scale)))).astype(np.float32)
    n = cv2.resize(n, (w, h), interpolation=cv2.INTER_CUBIC)
    n -= n.min()
    return n / max(float(n.max()), 1e-6)


def forest_floor(h: int, w: int, seed: int = 0) -> np.ndarray:
    """A textured green/brown canopy-and-clearing image, uint8 RGB H×W×3."""
    rng = np.random.default_rng(seed)
    coarse = _smooth_noise(rng, h, w, 40)
    mid = _smooth_noise(rng, h, w, 8)
    fine = _smooth_noise(rng, h, w, 2)
    canopy = np.stack([0.12 + 0.10 * mid, 0.30 + 0.25 * mid, 0.10 + 0.08 * fine], -1)
    soil = np.stack([0.38 + 0.1 * fine, 0.30 + 0.08 * fine, 0.20 + 0.05 * mid], -1)
    t = np.clip((coarse - 0.62) * 6, 0, 1)[..., None]
    img = canopy * (1 - t) + soil * t
    img *= (0.8 + 0.4 * fine)[..., None]
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def render_clip(
    n_frames: int = 60,
    size: tuple[int, int] = (256, 400),
    fps: float = 25.0,
    seed: int = 0,
    fire_center: tuple[float, float] = (0.55, 0.6),
    fire_radius: float = 0.09,
    fire_start: int = 5,
    distractor: bool = True,
    pan_px_per_frame: float = 0.0,
) -> SyntheticClip:
    """Render a clip of ``n_frames`` frames of ``size`` = (H, W).

    The fire (from frame ``fire_start``) is a flame-coloured region whose outline and brightness
    flicker each frame; the distractor is a static red-brown rectangle. With
    ``pan_px_per_frame`` > 0 the whole scene translates (a camera pan).
    """
    h, w = size
    rng = np.random.default_rng(seed)
    pad = int(abs(pan_px_per_frame) * n_frames) + 2
    base = forest_floor(h, w + pad, seed).astype(np.float32) / 255
    if distractor:
        x0, y0 = int(0.12 * w), int(0.15 * h)
        base[y0:y0 + int(0.12 * h), x0:x0 + int(0.15 * w)] = (0.55, 0.16, 0.10)
    yy, xx = np.mgrid[0:h, 0:w + pad].astype(np.float32)
    frames = np.empty((n_frames, h, w, 3), np.uint8)
    masks = np.zeros((n_frames, h, w), bool)
    cx, cy = fire_center[1] * w, fire_center[0] * h
    r0 = fire_radius * min(h, w) * 2
    for k in range(n_frames):
        img = base.copy()
        full_mask = np.zeros((h, w + pad), bool)
        if k >= fire_start:
            ang = np.arctan2(yy - cy, xx - cx)
            wobble = sum(0.18 * np.sin(m * ang + rng.uniform(0, 2 * np.pi)) / m for m in (2, 3, 5))
            rr = np.hypot((xx - cx) / 0.8, (yy - cy) * 1.0 + 0.3 * np.clip(cy - yy, 0, None))
            radius = r0 * (1 + wobble) * rng.uniform(0.85, 1.15)
            core = rr < radius
            heat = np.clip(1 - rr / np.maximum(radius, 1), 0, 1)
            flick = rng.uniform(0.85, 1.0)
            flame = np.stack([np.full_like(heat, 1.0) * flick,
                              (0.35 + 0.6 * heat) * flick,
                              0.05 + 0.55 * heat ** 3], -1)
            img[core] = flame[core]
            full_mask = core
        shift = int(round(pan_px_per_frame * k))
        frames[k] = (np.clip(img[:, shift:shift + w], 0, 1) * 255).astype(np.uint8)
        masks[k] = full_mask[:, shift:shift + w]
    return SyntheticClip(frames, masks, fps)
