"""Synthetic ground scenes for the simulator: forest or lab floor, distractors, fire, smoke, IR.

The ground is a flat raster (RGB, and a grey-level IR raster) in earth coordinates; the camera
sees it through a homography (:meth:`Camera.render`). Fires and smoke are animated small patches
rendered per frame and warped into the image region they cover:

- **fire** (spec §9, "fire simulator on the floor"): a flame blob whose radius flickers (two
  incommensurate sines + per-frame jitter), whose outline moves irregularly (angular harmonics
  with drifting phases) and whose centre wanders; white-yellow core → orange → red rim.
- **smoke**: puffs emitted from the fire every 0.5 s that drift with the wind, grow and fade.
- **distractors**: fire-coloured but static objects — red roofs, autumn trees and bright orange
  tarpaulins.
- **IR** (optional): warm distractors and roads, cool canopy, the fire saturating (255).

All randomness comes from ``seed``: the same scene and times render the same frames.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import ConfigError
from .camera import Camera, Pose, raster_affine
from .spread import DEFAULT_RESIDENCE, Spread, arrival_scale

__all__ = ["Field", "Fire", "Distractor", "Scene", "DISTRACTOR_KINDS", "GROUNDS", "SMOKE_MODES"]

DISTRACTOR_KINDS = ("roof", "autumn_tree", "tarp")
SMOKE_MODES = ("exact", "fast")
_SMOKE_RGB = (185.0, 185.0, 190.0)
_CORE_RGB = np.array([255, 245, 190], np.float32)
_MID_RGB = np.array([255, 185, 40], np.float32)
_RIM_RGB = np.array([235, 90, 20], np.float32)
GROUNDS = ("forest", "lab")


@dataclass(frozen=True)
class Field:
    """The rectangular search field ``[x, x + width] × [y, y + height]`` [m]."""

    x: float = 0.0
    y: float = 0.0
    width: float = 4.0
    height: float = 4.0

    def contains(self, px: float, py: float) -> bool:
        return self.x <= px <= self.x + self.width and self.y <= py <= self.y + self.height


@dataclass(frozen=True)
class Fire:
    """A fire ignited at ``(x, y)`` [m] at ``start`` [s]; ``size`` = diameter [m] at the start.

    Not spreading (``ros = 0`` and no ``fuel``): a flickering disc whose diameter grows by
    ``growth`` [m/s]. Spreading (:mod:`firesight.uav.spread`): an elliptical front with head
    rate of spread ``ros`` [m/s] (or from the FBP System for the FBP ``fuel`` type with ``ffmc``,
    ``bui``, ``slope`` [%], ``aspect`` [deg]), ``back_ros`` [m/s] (−1: 0.2·ros), length-to-
    breadth ratio ``lb`` (−1: from the wind, FBP eq. 79/80), ``spread_direction`` [deg CCW from
    east] (−1: the wind's, or FBP's), flaming ``residence`` [s]; ``spread`` is the resolved
    :class:`~firesight.uav.spread.Spread` (set by the scenario loader, not a file key).
    ``smoke`` adds a drifting plume."""

    x: float
    y: float
    start: float = 0.0
    size: float = 0.3
    growth: float = 0.0
    smoke: bool = False
    ros: float = 0.0
    back_ros: float = -1.0
    lb: float = -1.0
    spread_direction: float = -1.0
    residence: float = DEFAULT_RESIDENCE
    fuel: str = ""
    ffmc: float = 90.0
    bui: float = 60.0
    slope: float = 0.0
    aspect: float = 0.0
    spread: Spread | None = None

    def diameter(self, t: float) -> float:
        """Diameter [m] at time ``t`` (0 before it starts); a spreading fire's is the
        equal-area diameter of its burned + burning ellipse."""
        if t < self.start:
            return 0.0
        if self.spread is not None:
            return 2.0 * math.sqrt(self.spread.area(t - self.start) / math.pi)
        return self.size + self.growth * (t - self.start)

    def center(self, t: float) -> tuple[float, float]:
        """Centre of the fire [m] at ``t`` (a spreading fire's ellipse moves downwind)."""
        if self.spread is None or t < self.start:
            return (self.x, self.y)
        c, _, _ = self.spread.ellipse(t - self.start)
        ux, uy = self.spread.axis
        return (self.x + c * ux, self.y + c * uy)


@dataclass(frozen=True)
class Distractor:
    """A static fire-coloured object: ``kind`` in :data:`DISTRACTOR_KINDS`, ``size`` [m]
    (roof length or crown diameter), ``angle`` [deg]."""

    kind: str
    x: float
    y: float
    size: float = 8.0
    angle: float = 0.0


_Seen = Callable[[float, float, float, int], bool]
"""``seen(cx, cy, half, n)``: does the view show the n×n patch of the ground square of half-size
``half`` around ``(cx, cy)``?"""


def _warp_into_view(camera: Camera, pose: Pose, shape: tuple[int, ...], patch: np.ndarray,
                    cx: float, cy: float, half: float, border: float | tuple[float, ...]
                    ) -> tuple[np.ndarray, tuple[int, int, int, int], np.ndarray] | None:
    """A ground patch (n×n, square of half-size ``half`` around ``(cx, cy)``) warped into the
    part of the view it covers, with that box ``(x0, y0, x1, y1)`` and the patch → box
    homography (for warping a companion patch the same way); ``None`` when out of view."""
    box = _view_box(camera, pose, shape, cx, cy, half, patch.shape[0])
    if box is None:
        return None
    hmat, (x0, y0, x1, y1) = box
    m = np.array([[1.0, 0, -x0], [0, 1.0, -y0], [0, 0, 1.0]]) @ hmat
    warped = cv2.warpPerspective(patch, m, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_CONSTANT, borderValue=border)
    return warped, (x0, y0, x1, y1), m


def _view_box(camera: Camera, pose: Pose, shape: tuple[int, ...], cx: float, cy: float,
              half: float, n: int) -> tuple[np.ndarray, tuple[int, int, int, int]] | None:
    """Where an n×n patch of the ground square of half-size ``half`` around ``(cx, cy)`` lands
    in an image of ``shape``: the patch → image homography and the clipped pixel box ``(x0,
    y0, x1, y1)``; None when no part of it is in front of the camera and inside the image."""
    aff = raster_affine(cx - half, cy + half, n / (2 * half))
    hmat = camera.ground_homography(pose) @ aff
    corners = np.array([[0, 0, 1], [n, 0, 1], [n, n, 1], [0, n, 1]], float).T
    pc = hmat @ corners
    if np.any(pc[2] <= 0):
        return None
    uv = pc[:2] / pc[2]
    hgt, wid = shape[:2]
    x0, y0 = max(0, int(np.floor(uv[0].min()))), max(0, int(np.floor(uv[1].min())))
    x1, y1 = min(wid, int(np.ceil(uv[0].max())) + 1), min(hgt, int(np.ceil(uv[1].max())) + 1)
    if x1 <= x0 or y1 <= y0:
        return None
    return hmat, (x0, y0, x1, y1)


def _smooth_noise(rng: np.random.Generator, h: int, w: int, cells: float) -> np.ndarray:
    """Smooth noise in [0, 1] with about ``cells`` pixels per feature."""
    n = rng.standard_normal((max(2, int(h / cells)), max(2, int(w / cells)))).astype(np.float32)
    n = cv2.resize(n, (w, h), interpolation=cv2.INTER_CUBIC)
    n -= n.min()
    return n / max(float(n.max()), 1e-6)


class Scene:
    """A renderable world: ground rasters + animated fires and smoke.

    Parameters
    ----------
    field:
        The search field; the rasters extend ``margin`` [m] beyond it on every side.
    ground:
        ``"forest"`` (canopy, clearings, paths) or ``"lab"`` (grey floor mats, as in the thesis's
        indoor experiment).
    px_per_m:
        Raster resolution; default chooses ≤ 2500 px per side.
    wind:
        ``(wx, wy)`` [m/s], drives the smoke.
    noise:
        Standard deviation of the per-frame sensor noise [grey levels] (0 disables).
    smoke:
        How the smoke plume is drawn (:data:`SMOKE_MODES`): ``"exact"`` (the default: a float64
        RGBA patch warped and alpha-blended in float64, truncated to 8 bits) or ``"fast"`` (a
        speed option: the plume's opacity alone in float32, warped on one channel and blended
        over the plume's constant colour by ``cv2.blendLinear``, rounded; pixels differ by at
        most about one grey level — docs/uav.md, "Speed, fourth pass").
    """

    def __init__(self, field: Field, fires: tuple[Fire, ...] = (),
                 distractors: tuple[Distractor, ...] = (), ground: str = "forest",
                 wind: tuple[float, float] = (0.0, 0.0), seed: int = 0,
                 px_per_m: float | None = None, margin: float | None = None,
                 noise: float = 2.0, smoke: str = "exact"):
        if smoke not in SMOKE_MODES:
            raise ConfigError("sim.smoke", f"must be one of {SMOKE_MODES}, got {smoke!r}")
        self.smoke = smoke
        self._flat: tuple[tuple, np.ndarray] | None = None  # smoke = "fast": the colour image
        self.field = field
        self.fires = tuple(fires)
        self.distractors = tuple(distractors)
        self.ground = ground
        self.wind = wind
        self.seed = seed
        self.noise = noise
        if margin is None:
            margin = max(2.0, 0.5 * max(field.width, field.height))
        self.margin = margin
        ext = max(field.width, field.height) + 2 * margin
        self.px_per_m = float(px_per_m or min(400.0, 2500.0 / ext))
        self.x_min = field.x - margin
        self.y_max = field.y + field.height + margin
        self.affine = raster_affine(self.x_min, self.y_max, self.px_per_m)
        w = int(round((field.width + 2 * margin) * self.px_per_m))
        h = int(round((field.height + 2 * margin) * self.px_per_m))
        rng = np.random.default_rng(seed)
        if ground == "lab":
            self.rgb, self.ir = self._lab(rng, h, w)
        else:
            self.rgb, self.ir = self._forest(rng, h, w)
        self._draw_distractors()
        self._grey = self._grey_raster()
        self.cull = True
        """Skip the fire and smoke patches the view does not show (their random draws are
        made all the same: the frames do not change; tests/uav/test_sim.py)."""
        self._rng_fire = [np.random.default_rng(seed * 1000 + 17 + k) for k in range(len(fires))]
        self._fire_phase = [r.uniform(0, 2 * math.pi, 12) for r in self._rng_fire]
        self._frame_rng = np.random.default_rng(seed + 99)
        self._noise_bank: list[tuple[np.ndarray, np.ndarray]] = []
        self._noise_k = 0

    # ----------------------------------------------------------------- raster construction
    def _px(self, x: float, y: float) -> tuple[int, int]:
        return (int(round((x - self.x_min) * self.px_per_m)),
                int(round((self.y_max - y) * self.px_per_m)))

    def _lab(self, rng: np.random.Generator, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
        """Grey floor mats (1 m tiles, grey-level only) with dark seams and white field tape."""
        s = self.px_per_m
        grey = 0.45 + 0.06 * _smooth_noise(rng, h, w, 0.3 * s) + 0.03 * _smooth_noise(rng, h, w,
                                                                                        0.02 * s)
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        wx = (xx / s + self.x_min) % 1.0
        wy = (self.y_max - yy / s) % 1.0
        tile = (np.floor(xx / s + self.x_min) + np.floor(self.y_max - yy / s)) % 2
        grey = grey + 0.04 * tile
        seam = (np.minimum(wx, 1 - wx) < 0.004) | (np.minimum(wy, 1 - wy) < 0.004)
        grey[seam] = 0.25
        img = np.repeat((np.clip(grey, 0, 1) * 255).astype(np.uint8)[..., None], 3, axis=2)
        f = self.field
        p0, p1 = self._px(f.x, f.y), self._px(f.x + f.width, f.y + f.height)
        cv2.rectangle(img, p0, p1, (60, 60, 60), max(1, int(0.03 * s)))
        ir = np.full((h, w), 80, np.uint8)
        return img, ir

    def _forest(self, rng: np.random.Generator, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
        """Canopy of tree crowns over dark undergrowth, grassy clearings and dirt paths."""
        s = self.px_per_m
        coarse = _smooth_noise(rng, h, w, 15 * s)
        mid = _smooth_noise(rng, h, w, 1.0 * s)
        img = np.empty((h, w, 3), np.float32)
        img[..., 0] = 0.10 + 0.05 * mid
        img[..., 1] = 0.24 + 0.12 * mid
        img[..., 2] = 0.10 + 0.04 * mid
        img = (img * 255).astype(np.uint8)
        ir = (60 + 15 * mid).astype(np.uint8)
        area = (w / s) * (h / s)
        # clearings: ellipses of grass
        for _ in range(max(1, int(area / 900))):
            c = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
            ax = (int(rng.uniform(4, 12) * s), int(rng.uniform(3, 9) * s))
            col = tuple(int(v) for v in rng.uniform([72, 95, 65], [82, 102, 75]))
            ang = float(rng.uniform(0, 180))
            cv2.ellipse(img, c, ax, ang, 0, 360, col, -1, cv2.LINE_AA)
            cv2.ellipse(ir, c, ax, ang, 0, 360, 95, -1, cv2.LINE_AA)
        # tree crowns, avoiding clearings where the coarse noise is low
        n_trees = int(area / 6.0)
        cx = rng.uniform(0, w, n_trees)
        cy = rng.uniform(0, h, n_trees)
        keep = coarse[cy.astype(int).clip(0, h - 1), cx.astype(int).clip(0, w - 1)] > 0.3
        for x, y in zip(cx[keep], cy[keep], strict=True):
            r = int(rng.uniform(0.8, 1.8) * s)
            g = rng.uniform(0.7, 1.2)
            col = (int(28 * g), int(78 * g), int(30 * g))
            cv2.circle(img, (int(x), int(y)), r, col, -1, cv2.LINE_AA)
            hl = (int(38 * g), int(100 * g), int(38 * g))
            cv2.circle(img, (int(x - 0.25 * r), int(y - 0.25 * r)), max(1, r // 2), hl, -1,
                       cv2.LINE_AA)
        # dirt paths: gently curving polylines
        for _ in range(max(1, int(math.sqrt(area) / 40))):
            pts = []
            x, y = rng.uniform(0, w), 0.0
            ang = rng.uniform(math.pi / 3, 2 * math.pi / 3)
            while 0 <= x < w and 0 <= y < h:
                pts.append((int(x), int(y)))
                ang += rng.normal(0, 0.15)
                x += math.cos(ang) * 3 * s
                y += math.sin(ang) * 3 * s
            if len(pts) > 1:
                p = np.array(pts, np.int32)
                cv2.polylines(img, [p], False, (104, 97, 87), max(1, int(2.0 * s)), cv2.LINE_AA)
                cv2.polylines(ir, [p], False, 110, max(1, int(2.0 * s)), cv2.LINE_AA)
        return img, ir

    def _draw_distractors(self) -> None:
        s = self.px_per_m
        rng = np.random.default_rng(self.seed + 7)
        for d in self.distractors:
            c = self._px(d.x, d.y)
            if d.kind == "roof":
                size = (d.size * s, 0.6 * d.size * s)
                box = cv2.boxPoints((c, size, -d.angle)).astype(np.int32)
                cv2.fillConvexPoly(self.rgb, box, (165, 55, 40), cv2.LINE_AA)
                half = cv2.boxPoints((c, (size[0], size[1] / 2), -d.angle))
                cv2.fillConvexPoly(self.rgb, half[:4].astype(np.int32), (185, 70, 50),
                                   cv2.LINE_AA)
                cv2.fillConvexPoly(self.ir, box, 150, cv2.LINE_AA)
            elif d.kind == "autumn_tree":
                r = max(1, int(d.size * s / 2))
                col = [(205, 110, 30), (185, 60, 30), (215, 165, 45)][int(rng.integers(3))]
                cv2.circle(self.rgb, c, r, col, -1, cv2.LINE_AA)
                hl = tuple(min(255, int(v * 1.15)) for v in col)
                cv2.circle(self.rgb, (int(c[0] - r / 4), int(c[1] - r / 4)), max(1, r // 2), hl,
                           -1, cv2.LINE_AA)
                cv2.circle(self.ir, c, r, 75, -1, cv2.LINE_AA)
            elif d.kind == "tarp":
                box = cv2.boxPoints((c, (d.size * s, 0.7 * d.size * s), -d.angle))
                cv2.fillConvexPoly(self.rgb, box.astype(np.int32), (255, 175, 40), cv2.LINE_AA)
                cv2.fillConvexPoly(self.ir, box.astype(np.int32), 120, cv2.LINE_AA)

    def _grey_raster(self) -> np.ndarray | None:
        """The ground raster's single channel when R = G = B everywhere (the lab floor), else
        None. The view of a grey raster is warped on this one channel and replicated — the
        same pixels as warping the three equal channels (bilinear interpolation is per
        channel), a third of the memory traffic. The rasters are built once (``__init__``):
        draw on :attr:`rgb` afterwards and the view will not show it."""
        rgb = self.rgb
        g = rgb[..., 0]
        if np.array_equal(g, rgb[..., 1]) and np.array_equal(g, rgb[..., 2]):
            return np.ascontiguousarray(g)
        return None

    # ----------------------------------------------------------------- animation
    def _fire_patch(self, k: int, t: float, n: int = 128, seen: _Seen | None = None
                    ) -> tuple[np.ndarray, float, float, float] | None:
        """RGBA patch (n×n, float32) of fire ``k`` at ``t``, with its centre and half-size;
        None when ``seen(cx, cy, half, n)`` says the view does not show it (the patch's random
        draws are made all the same, so the frames after it do not change)."""
        f = self.fires[k]
        d = f.diameter(t)
        ph = self._fire_phase[k]
        rng = self._rng_fire[k]
        r = 0.5 * d * (1.0 + 0.12 * math.sin(2 * math.pi * 1.7 * t + ph[0])
                       + 0.08 * math.sin(2 * math.pi * 4.3 * t + ph[1])
                       + 0.05 * rng.standard_normal())
        wander = 0.08 * d
        cx = f.x + wander * math.sin(0.9 * t + ph[2]) + 0.02 * d * rng.standard_normal()
        cy = f.y + wander * math.sin(1.3 * t + ph[3]) + 0.02 * d * rng.standard_normal()
        half = 1.6 * 0.5 * d
        if seen is not None and not seen(cx, cy, half, n):
            return None
        rho0, harm = self._disc_grid(n)
        rho = rho0 * np.float32(half / max(r, 1e-6))
        edge = np.ones_like(rho0)
        for (m, amp), (sin_m, cos_m) in zip(((2, 0.10), (3, 0.08), (5, 0.06), (7, 0.04)), harm,
                                            strict=True):
            # sin(mθ + φ) = sin(mθ)·cos φ + cos(mθ)·sin φ, the angular terms cached per n
            phi = ph[4 + m % 8] + (1.5 + 0.7 * m) * t
            edge += sin_m * np.float32(amp * math.cos(phi)) + cos_m * np.float32(
                amp * math.sin(phi))
        q = rho / edge
        # in-place operations in the order of rgb = (core·C + (1 − core)·mid)·(1 − rim) +
        # rim·R and alpha·255 (the same values as the expression), merged into RGBA
        alpha = np.clip((1.0 - q) * 5.0, 0.0, 1.0)
        core = np.clip(1.0 - q / 0.55, 0.0, 1.0)[..., None]
        rim = np.clip((q - 0.55) / 0.45, 0.0, 1.0)[..., None]
        rgb = core * _CORE_RGB
        rgb += (1 - core) * _MID_RGB
        rgb *= 1 - rim
        rgb += rim * _RIM_RGB
        alpha *= 255.0
        return cv2.merge((rgb, alpha)), cx, cy, half

    def _disc_grid(self, n: int) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
        """The disc patch's unit grid for ``n``: radius and ``(sin mθ, cos mθ)`` for m = 2, 3,
        5, 7 (float32), computed once per patch size."""
        cache = self.__dict__.setdefault("_disc_grids", {})
        if n not in cache:
            g = (np.arange(n, dtype=np.float32) + 0.5) / n * 2 - 1
            gx, gy = np.meshgrid(g, -g)
            ang = np.arctan2(gy, gx)
            cache[n] = (np.hypot(gx, gy), [(np.sin(m * ang), np.cos(m * ang))
                                           for m in (2, 3, 5, 7)])
        return cache[n]

    def _spread_patch(self, k: int, t: float, n: int = 128, seen: _Seen | None = None
                      ) -> tuple[np.ndarray, np.ndarray, float, float, float] | None:
        """RGBA patch (n×n float32) of spreading fire ``k`` at ``t`` — char where the front
        passed more than ``residence`` s ago, flames in the band it crossed since — its IR
        alpha (flames only), the patch centre and half-size [m].

        The front is the arrival scale (S1) of :mod:`firesight.uav.spread` compared with the
        fire's scale ``s(t)``; its outline is perturbed by four angular harmonics with drifting
        phases (≤ 0.12 m RMS) and the flames carry a travelling flicker texture, so the front
        moves from frame to frame as a flame front does (the motion layer needs it) while its
        mean position follows the model exactly."""
        f = self.fires[k]
        sp = f.spread
        assert sp is not None
        ph = self._fire_phase[k]
        rng = self._rng_fire[k]
        st = sp.scale(t - f.start)
        c, a, b = sp.ellipse(t - f.start)
        ux, uy = sp.axis
        cx, cy = f.x + c * ux, f.y + c * uy
        half = 1.12 * a + 0.3
        if seen is not None and not seen(cx, cy, half, n):
            rng.standard_normal()  # the two draws below (s_now, flare), for the next frames
            rng.standard_normal()
            return None
        g = (np.arange(n, dtype=np.float32) + 0.5) / n * 2 - 1
        gx, gy = g[None, :] * half, -g[:, None] * half  # ground offsets from (cx, cy), y up
        # along / across the spread axis, from the ignition point
        u = (gx * ux + gy * uy) + np.float32(c)
        v = gy * ux - gx * uy
        arr = arrival_scale(u, v, sp.head, sp.back, sp.lb).astype(np.float32)
        # outline harmonics of the elliptic angle around the centre (e^{imθ} by powers)
        z = (u - np.float32(c)) + 1j * (v * np.float32(sp.lb))
        z = z / np.maximum(np.abs(z), 1e-6)
        amp = min(0.03, 0.12 / max(a, 1e-6))  # RMS outline displacement ≤ 0.12 m
        z2 = z * z
        z3 = z2 * z
        z5 = z3 * z2
        powers = ((2, 1.0, z2), (3, 0.8, z3), (5, 0.6, z5), (7, 0.4, z5 * z2))
        edge = np.ones((n, n), np.float32)
        for m, w, zm in powers:  # sin(mθ + φ) = Im(e^{imθ}·e^{iφ})
            phi = ph[4 + m % 8] + (1.5 + 0.7 * m) * t
            edge += np.float32(amp * w) * (zm * complex(math.cos(phi), math.sin(phi))).imag
        s_now = st * (1.0 + 0.01 * rng.standard_normal())
        # the flames behind the front flare up and die down: the band's depth flickers (two
        # incommensurate sines + jitter, as the disc fire's radius), the front does not
        flare = (1.0 + 0.22 * math.sin(2 * math.pi * 1.7 * t + ph[0])
                 + 0.14 * math.sin(2 * math.pi * 4.3 * t + ph[1])
                 + 0.08 * rng.standard_normal())
        band = min(sp.residence, st) * max(0.3, flare)
        zeta = (s_now - arr / edge) / band  # 0 at the front, 1 where the flames die
        front = np.clip(zeta * 12.0, 0.0, 1.0)  # soft outer edge
        alive = (zeta <= 1.0) | (st <= sp.residence)
        # flicker: a travelling separable texture along the spread axis
        k1, k2 = 2 * math.pi / 0.9, 2 * math.pi / 0.6
        tx = np.sin(k1 * (g * half) + ph[0] + 7.0 * t).astype(np.float32)
        ty = np.sin(k2 * (g * half) - ph[1] - 5.3 * t).astype(np.float32)
        flick = 0.78 + 0.22 * (tx[None, :] * ty[:, None])
        fade = np.clip((1.0 - zeta) * 4.0, 0.0, 1.0) if st > sp.residence else 1.0
        flame_a = front * fade * flick * alive
        core = np.clip(1.0 - np.abs(zeta - 0.3) / 0.3, 0.0, 1.0)[..., None]
        rim = np.clip(1.0 - zeta / 0.12, 0.0, 1.0)[..., None]
        rgb = (core * np.array([255, 245, 190], np.float32)
               + (1 - core) * np.array([255, 170, 35], np.float32)) * (1 - rim) \
            + rim * np.array([235, 90, 20], np.float32)
        char = ((zeta > 1.0) & (st > sp.residence))[..., None]
        char_rgb = np.array([48, 42, 38], np.float32)
        rgb = np.where(char, char_rgb, rgb)
        alpha = np.where(char[..., 0], 1.0, flame_a)
        patch = np.concatenate([rgb, (alpha * 255.0)[..., None]], axis=-1).astype(np.float32)
        hot = (front * fade * alive).astype(np.float32)  # hot gases: no flicker
        return patch, hot, cx, cy, half

    def _plume(self, k: int, t: float, n: int, seen: _Seen | None
               ) -> tuple[np.ndarray, ...] | None:
        """Fire ``k``'s puffs at ``t`` — emitted every 0.5 s, drifting, growing, fading —:
        ``(px, py, rad, op, cx, cy, half)``, or None (no smoke, before the fire, or when
        ``seen`` says the view misses the plume's square)."""
        f = self.fires[k]
        if not f.smoke or t < f.start:
            return None
        d = max(f.diameter(t), 0.05)
        wx, wy = self.wind
        life = 8.0
        ages = np.arange(0.0, min(life, t - f.start) + 1e-9, 0.5)
        if ages.size == 0:
            return None
        births = t - ages
        jit = np.sin(births[:, None] * np.array([[1.7, 2.3]]) + k)
        fx, fy = f.center(t)
        px = fx + wx * ages + 0.3 * d * jit[:, 0] * ages / life
        py = fy + wy * ages + 0.3 * d * jit[:, 1] * ages / life
        rad = 0.5 * d * (1.0 + 0.5 * ages)
        op = 0.35 * np.exp(-ages / 3.0)
        cx, cy = float(px.mean()), float(py.mean())
        half = float(np.max(np.hypot(px - cx, py - cy) + 2 * rad))
        if seen is not None and not seen(cx, cy, half, n):
            return None
        return px, py, rad, op, cx, cy, half

    def _smoke_patch(self, k: int, t: float, n: int = 96, seen: _Seen | None = None
                     ) -> tuple[np.ndarray, float, float, float] | None:
        """Grey RGBA patch (n×n float64) of fire ``k``'s plume (:meth:`_plume`): opacity
        ``1 − exp(−Σ o·exp(−d²/2r²))`` over the puffs; None as :meth:`_plume`."""
        plume = self._plume(k, t, n, seen)
        if plume is None:
            return None
        px, py, rad, op, cx, cy, half = plume
        g = (np.arange(n, dtype=np.float32) + 0.5) / n * 2 - 1
        gx, gy = g * half + cx, -g * half + cy  # the grid's columns / rows (float32)
        # a = Σ o·exp(−((X − x)² + (Y − y)²) / (2r²)) over the puffs, in float64: the squared
        # offsets per column and per row (the values a meshgrid would repeat), the rest in
        # place — the same operations in the same order as the whole-grid expression
        a = np.zeros((n, n))
        e = np.empty((n, n))
        for x, y, r, o in zip(px, py, rad, op, strict=True):
            np.add((gx - x) ** 2, ((gy - y) ** 2)[:, None], out=e)
            e /= -(2 * r * r)  # (−s)/d = s/(−d) exactly (rounding is sign-symmetric)
            np.exp(e, out=e)
            e *= o
            a += e
        a = 1.0 - np.exp(-a)
        grey = np.full((n, n), _SMOKE_RGB[0])
        # the float64 RGBA (185, 185, 190, 255·a), merged from planes
        return (cv2.merge((grey, grey, np.full((n, n), _SMOKE_RGB[2]), a * 255.0)),
                cx, cy, half)

    def _smoke_alpha(self, k: int, t: float, n: int = 96, seen: _Seen | None = None
                     ) -> tuple[np.ndarray, float, float, float] | None:
        """``smoke = "fast"``: the plume's opacity alone (n×n float32 in [0, 1]), the formula of
        :meth:`_smoke_patch` in float32; None as :meth:`_plume`."""
        plume = self._plume(k, t, n, seen)
        if plume is None:
            return None
        px, py, rad, op, cx, cy, half = plume
        g = (np.arange(n, dtype=np.float32) + 0.5) / n * 2 - 1
        gx, gy = g * half + cx, -g * half + cy
        a = np.zeros((n, n), np.float32)
        e = np.empty((n, n), np.float32)
        for x, y, r, o in zip(px.tolist(), py.tolist(), rad.tolist(), op.tolist(),
                              strict=True):
            np.add((gx - np.float32(x)) ** 2, ((gy - np.float32(y)) ** 2)[:, None], out=e)
            e *= np.float32(-1.0 / (2 * r * r))
            np.exp(e, out=e)
            e *= np.float32(o)
            a += e
        np.negative(a, out=a)
        np.exp(a, out=a)
        np.subtract(np.float32(1.0), a, out=a)
        return a, cx, cy, half

    def _blend_flat(self, camera: Camera, pose: Pose, img: np.ndarray, alpha: np.ndarray,
                    rgb: tuple[float, float, float], cx: float, cy: float, half: float) -> None:
        """``smoke = "fast"``: warp an opacity patch (n×n float32 in [0, 1]; ground square of
        half-size ``half`` around ``(cx, cy)``) into the view and blend the constant colour
        ``rgb`` under it: ``cv2.blendLinear(view, rgb, 1 − a, a)`` (one pass over the 8-bit
        view, rounded)."""
        got = _warp_into_view(camera, pose, img.shape, alpha, cx, cy, half, 0)
        if got is None:
            return
        a, (x0, y0, x1, y1), _ = got
        key = (img.shape, rgb)
        flat = self._flat
        if flat is None or flat[0] != key:
            fl = np.empty(img.shape, np.uint8)
            fl[...] = rgb
            flat = self._flat = (key, fl)
        dst = img[y0:y1, x0:x1]
        dst[...] = cv2.blendLinear(dst, flat[1][: y1 - y0, : x1 - x0], 1.0 - a, a)

    def _blend(self, camera: Camera, pose: Pose, img: np.ndarray, ir: np.ndarray | None,
               patch: np.ndarray, cx: float, cy: float, half: float,
               hot: bool | np.ndarray) -> None:
        """Warp an RGBA ``patch`` (ground square of half-size ``half`` around ``(cx, cy)``)
        into the view and alpha-blend it; ``hot``: the IR view saturates under the patch's
        alpha (True) or under a separate n×n alpha in [0, 1] (an array: flames, not char)."""
        got = _warp_into_view(camera, pose, img.shape, patch, cx, cy, half, (0, 0, 0, 0))
        if got is None:
            return
        warped, (x0, y0, x1, y1), m = got
        a = warped[..., 3] * (1.0 / 255.0)
        # roi·(1 − a) + rgb·a per channel, in bands of rows that stay in the cache, with a
        # replicated to three channels (cv2.merge) rather than broadcast (NumPy runs 3-element
        # inner loops over a broadcast last axis): the same values; the smoke plume's blend
        # over most of the frame took ≈ 12 ms. float32, or float64 for a float64 patch (the
        # smoke's): the broadcast's result type.
        dt = np.result_type(np.float32, warped.dtype)
        step = max(1, 8192 // max(1, x1 - x0))
        for r0 in range(0, y1 - y0, step):
            r1 = min(y1 - y0, r0 + step)
            ab = a[r0:r1]
            a3 = cv2.merge((ab, ab, ab))
            dst = img[y0 + r0:y0 + r1, x0:x1]
            roi = dst.astype(dt)
            roi *= 1 - a3
            a3 *= warped[r0:r1, :, :3]
            roi += a3
            np.copyto(dst, roi, casting="unsafe")  # = roi.astype(np.uint8)
        if ir is not None and isinstance(hot, np.ndarray):
            a = cv2.warpPerspective(hot, m, (x1 - x0, y1 - y0),
                                    flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                                    borderValue=0)
            hot = True
        if ir is not None and hot:
            r = ir[y0:y1, x0:x1].astype(np.float32)
            ir[y0:y1, x0:x1] = (r * (1 - a) + 255.0 * a).astype(np.uint8)

    def active_fires(self, t: float) -> list[int]:
        """Indices of the fires burning at ``t``."""
        return [k for k, f in enumerate(self.fires) if f.diameter(t) > 0]

    def render(self, camera: Camera, pose: Pose, t: float,
               ir: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """The onboard RGB view (uint8 H×W×3) at ``pose`` and time ``t``, and the IR view
        (uint8 H×W) when ``ir``."""
        if self._grey is not None:
            img = cv2.cvtColor(camera.render(self._grey, self.affine, pose, border=0),
                               cv2.COLOR_GRAY2RGB)
        else:
            img = camera.render(self.rgb, self.affine, pose, border=(0, 0, 0))
        irimg = camera.render(self.ir, self.affine, pose, border=0) if ir else None
        seen: _Seen | None = None
        if self.cull:
            def seen(cx: float, cy: float, half: float, n: int) -> bool:
                return _view_box(camera, pose, img.shape, cx, cy, half, n) is not None
        for k in self.active_fires(t):
            f = self.fires[k]
            depth = max(0.1, camera.center(pose)[2])
            if f.spread is not None:
                # patch resolution ≈ its size in the image, within [32, 256] px
                _, a, _ = f.spread.ellipse(t - f.start)
                n = int(np.clip(2.3 * a * camera.K[0, 0] / depth, 32, 256))
                sp_patch = self._spread_patch(k, t, n, seen)
                if sp_patch is not None:
                    patch, hot, cx, cy, half = sp_patch
                    self._blend(camera, pose, img, irimg, patch, cx, cy, half, hot=hot)
                continue
            # patch resolution ≈ its size in the image (1.6 × diameter), within [24, 160] px
            n = int(np.clip(1.6 * f.diameter(t) * camera.K[0, 0] / depth, 24, 160))
            fp = self._fire_patch(k, t, n, seen)
            if fp is not None:
                self._blend(camera, pose, img, irimg, *fp, hot=True)
        for k in self.active_fires(t):
            if self.smoke == "fast":
                sa = self._smoke_alpha(k, t, seen=seen)
                if sa is not None:
                    self._blend_flat(camera, pose, img, sa[0], _SMOKE_RGB, *sa[1:])
                continue
            sp = self._smoke_patch(k, t, seen=seen)
            if sp is not None:
                self._blend(camera, pose, img, None, *sp, hot=False)
        if self.noise > 0:
            self._add_noise(img)
        return img, irimg

    def _add_noise(self, img: np.ndarray) -> None:
        """Add the cycled sensor noise in place: the bank pair shifted by a random column
        offset, added as two column slices (the same pixels as ``np.roll`` then
        ``cv2.add``/``cv2.subtract``, without the two frame-sized copies)."""
        pos, neg, sh = self._sensor_noise(img.shape)
        w = img.shape[1]
        for dst, src in ((img[:, sh:], slice(0, w - sh)), (img[:, :sh], slice(w - sh, w))):
            if dst.shape[1]:
                cv2.add(dst, pos[:, src], dst=dst)
                cv2.subtract(dst, neg[:, src], dst=dst)

    def _sensor_noise(self, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, int]:
        """Gaussian luminance noise (σ = ``noise``, the same on R, G and B) as saturating +/−
        uint8 pairs, drawn once into a bank of 6 and cycled with a random column shift (drawing
        the normals for every frame would cost more than the rendering): ``(pos, neg, shift)``."""
        if not self._noise_bank or self._noise_bank[0][0].shape != shape:
            self._noise_bank = []
            for _ in range(6):
                nz = np.rint(self._frame_rng.normal(0.0, self.noise, shape[:2]))
                nz = np.repeat(nz[..., None], shape[2], axis=2)
                self._noise_bank.append((np.clip(nz, 0, 255).astype(np.uint8),
                                         np.clip(-nz, 0, 255).astype(np.uint8)))
        self._noise_k += 1
        pos, neg = self._noise_bank[self._noise_k % len(self._noise_bank)]
        sh = int(self._frame_rng.integers(0, shape[1]))
        return pos, neg, sh
