"""Oracle perception (issue 16 item 4): sightings from the scene's truth, no rendering.

For studies of the mission, the estimator and the geolocation's σ over many runs, where
rendering and the detector would cost hours: every fire and distractor whose centre projects
into the image (through the *true* pose) is "detected" at its projected pixel, plus

- a slowly wandering offset of the flame's centre (first-order Gauss–Markov, τ = 1 s, σ =
  ``wander`` × the fire's diameter — the renderer's wandering centre and flicker; a distractor
  does not wander),
- white centroid noise of ``pixel_sigma`` px,

with the blob's pixel area from its ground area (a fire's area flickers with CV ≈ 0.2, a
distractor's is constant, so the mission's flicker test sees the difference the detector's
motion layer would). It is **not** a detector model: no misses, no false blobs on the canopy,
no smoke occlusion. Numbers measured with it say so (``perception: oracle``).
"""

from __future__ import annotations

import math

import numpy as np

from ..types import Detection
from .camera import Camera, Pose
from .scene import Distractor, Fire

__all__ = ["Oracle"]


class Oracle:
    """Per-frame detections of ``fires`` and ``distractors`` seen by ``camera``."""

    def __init__(self, camera: Camera, fires: tuple[Fire, ...],
                 distractors: tuple[Distractor, ...], pixel_sigma: float, seed: int,
                 wander: float = 0.1, frame_period: float = 0.08):
        self.camera = camera
        self.fires = fires
        self.distractors = distractors
        self.pixel_sigma = pixel_sigma
        self.rng = np.random.default_rng(seed + 4242)
        self.wander = wander
        self.phi = math.exp(-frame_period / 1.0)
        self.offsets = np.zeros((len(fires), 2))

    def detections(self, pose: Pose, t: float) -> list[Detection]:
        cam = self.camera
        w, h = cam.size
        out: list[Detection] = []
        rng = self.rng
        n = rng.standard_normal((len(self.fires), 2))
        for k, f in enumerate(self.fires):
            d = f.diameter(t)
            self.offsets[k] = self.phi * self.offsets[k] + self.wander * max(d, 0.0) * math.sqrt(
                1 - self.phi ** 2) * n[k]
            if d <= 0:
                continue
            area = math.pi / 4 * d * d * (1.0 + 0.2 * rng.standard_normal())
            det = self._project(pose, f.x + self.offsets[k][0], f.y + self.offsets[k][1],
                                max(area, 0.05 * d * d), 1 + k, w, h)
            if det is not None:
                out.append(det)
        for j, q in enumerate(self.distractors):
            det = self._project(pose, q.x, q.y, 0.5 * q.size * q.size, 1000 + j, w, h)
            if det is not None:
                out.append(det)
        return out

    def _project(self, pose: Pose, x: float, y: float, area_m2: float, track: int, w: int,
                 h: int) -> Detection | None:
        uv, z = self.camera.project(pose, np.array([[x, y, 0.0]]))
        if not z[0] > 0:
            return None
        u, v = uv[0] + self.pixel_sigma * self.rng.standard_normal(2)
        if not (0 <= u < w and 0 <= v < h):
            return None
        depth = float(z[0])
        p = self.camera.params
        px_area = (depth / p.fx) * (depth / p.fy)
        a_px = max(1, int(round(area_m2 / px_area)))
        r = max(1, int(math.sqrt(a_px) / 2))
        bx, by = int(u) - r, int(v) - r
        return Detection("fire", track, (bx, by, 2 * r, 2 * r), a_px, None, (float(u), float(v)))
