"""Static on-screen overlay pixels of a thermal video (burned-in text, reticle, scales, palette
bar, fixed-pattern sensor defects), found from the sequence itself (not in the thesis).

A drone's thermal video often carries its on-screen display: white text and graphics that are
the hottest, sharpest "objects" of a white-hot frame and stand out from every ring around them.
While the camera moves, the scene under the overlay changes and the overlay does not, so **the
temporal mean of the frames keeps the overlay sharp and blurs the scene**. With the running
means (exponential, over ≈ ``window`` frames)

    M = mean_t A_t,      G = mean_t |A_t − blur(A_t)|      (blur: Gaussian, σ = ``sigma`` px)

(``G`` the mean sharpness of the frames, ``|M − blur(M)|`` the sharpness of the mean), a pixel
is overlay when it has structure in the frames, ``G ≥ min_structure`` grey levels, and that
structure survives the averaging, ``|M − blur(M)| ≥ keep · G``. Scene structure moving by
more than a few pixels over the window does not survive.

On a fixed camera *all* static structure survives the averaging — a fire included. An optional
motion gate (``min_shift > 0``; default 0 = off) shows the mask only while the scene measurably
moves: the median, over the last ``history``
measurements, of the global shift between the high-passed frame and the one ``every`` frames
before it (phase correlation, ``cv2.phaseCorrelate``, on half-resolution images with the current
survivors blanked so the overlay does not pin the shift to zero) must be at least ``min_shift``
px. During the first ``min_frames`` frames the mask is empty. The mask is dilated by ``grow`` px
(glyph interiors, codec blur) and recomputed every ``every`` frames. Cost per frame: one Gaussian
blur, two running means, and every ``every`` frames one FFT correlation (≈ 3 ms per 640×480
frame in all).

**Limits (measured, ``docs/notes/infrared.md``).** The motion gate does not separate a slowly
panning drone from jittering fixed cameras: the airborne FLIR clip moves ≈ 0.5 px per 4 frames, but
the
FLAME-T fixed-camera sequences jitter and jump by as much. With the mask on, 196 of the 1,614
FLAME-T fire boxes lie mostly under it. So ``ir.overlay`` is **off by default for every method**
(``auto`` = off); it is meant for moving-camera video with a burned-in display:
``ir.overlay = "on"`` makes every thermal method (``ir``, ``ir-otsu``, ``ir-plus``,
``ir-learned``) remove the overlay pixels from its candidate mask.
"""

from __future__ import annotations

from collections import deque

import cv2
import numpy as np

from ..errors import InputError

__all__ = ["StaticOverlay", "overlay_enabled", "OVERLAY_AUTO_ON"]

OVERLAY_AUTO_ON: frozenset[str] = frozenset()
"""Methods for which ``ir.overlay = "auto"`` means on (none: see the module's Limits)."""


def overlay_enabled(setting: str, method: str) -> bool:
    """Whether ``ir.overlay = setting`` turns the overlay mask on for ``method``."""
    if setting == "auto":
        return method in OVERLAY_AUTO_ON
    if setting in ("on", "off"):
        return setting == "on"
    raise InputError("ir.overlay", f"must be auto, on or off, got {setting!r}")


class StaticOverlay:
    """Running overlay estimate of one sequence (module docstring)."""

    def __init__(self, window: int = 64, sigma: float = 2.0, min_structure: float = 8.0,
                 keep: float = 0.85, min_shift: float = 0.0, history: int = 15,
                 min_frames: int = 16, grow: int = 2, every: int = 4):
        if window < 2 or sigma <= 0 or min_structure <= 0 or not 0 < keep <= 1 \
                or min_shift < 0 or history < 1 or min_frames < 2 or every < 1:
            raise InputError("overlay", "needs window ≥ 2, sigma > 0, min_structure > 0, keep "
                             "in (0, 1], min_shift ≥ 0, history ≥ 1, min_frames ≥ 2, every ≥ 1")
        self.window, self.sigma, self.min_structure = window, sigma, min_structure
        self.keep, self.min_shift, self.min_frames = keep, min_shift, min_frames
        self.grow, self.every = grow, every
        self._shifts: deque[float] = deque(maxlen=history)
        self.reset()

    def reset(self) -> None:
        self.frames = 0
        self._mean: np.ndarray | None = None
        self._sharp: np.ndarray | None = None
        self._mask: np.ndarray | None = None
        self._survivors: np.ndarray | None = None
        self._ref: np.ndarray | None = None
        self._shifts.clear()

    @property
    def moving(self) -> bool:
        """Whether the scene currently moves (median recent shift ≥ ``min_shift``)."""
        if self.min_shift == 0:
            return True
        return bool(self._shifts) and float(np.median(self._shifts)) >= self.min_shift

    def _blur(self, x: np.ndarray) -> np.ndarray:
        return cv2.GaussianBlur(x, (0, 0), self.sigma)

    def update(self, a: np.ndarray) -> np.ndarray:
        """Add frame ``a`` (uint8 H×W) and return the current overlay mask (bool H×W)."""
        f = a.astype(np.float32)
        hp = f - self._blur(f)
        if self._mean is None or self._mean.shape != a.shape:
            self.reset()
            self._mean = f.copy()
            self._sharp = np.abs(hp)
            self._mask = np.zeros(a.shape, bool)
            self._survivors = np.zeros(a.shape, bool)
            self._ref = self._small(hp)
            self.frames = 1
            return self._mask
        assert self._sharp is not None and self._survivors is not None
        self.frames += 1
        lam = 1.0 / min(self.frames, self.window)
        cv2.accumulateWeighted(f, self._mean, lam)
        cv2.accumulateWeighted(np.abs(hp), self._sharp, lam)
        if self.frames % self.every == 0:
            cur = self._small(hp)
            (dx, dy), _ = cv2.phaseCorrelate(self._ref, cur)
            self._shifts.append(2.0 * float(np.hypot(dx, dy)))
            self._ref = cur
            self._survivors = self._estimate()
            moving = self.frames >= self.min_frames and self.moving
            self._mask = self._grown(self._survivors) if moving else np.zeros(a.shape, bool)
        assert self._mask is not None
        return self._mask

    def _small(self, hp: np.ndarray) -> np.ndarray:
        x = hp if self._survivors is None or not self._survivors.any() else \
            np.where(self._survivors, np.float32(0), hp)
        return cv2.resize(x, (max(8, x.shape[1] // 2), max(8, x.shape[0] // 2)),
                          interpolation=cv2.INTER_AREA)

    def _estimate(self) -> np.ndarray:
        assert self._mean is not None and self._sharp is not None
        structured = self._sharp >= self.min_structure
        return structured & (np.abs(self._mean - self._blur(self._mean))
                             >= self.keep * self._sharp)

    def _grown(self, m: np.ndarray) -> np.ndarray:
        if self.grow > 0 and m.any():
            k = np.ones((2 * self.grow + 1,) * 2, np.uint8)
            return cv2.dilate(m.view(np.uint8), k).astype(bool)
        return m

    @property
    def mask(self) -> np.ndarray | None:
        return self._mask
