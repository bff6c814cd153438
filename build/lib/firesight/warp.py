"""Simulated camera motion on a real clip: a known, smoothly moving homography (pan + zoom +
shake) applied to every frame *and* its mask, so the warped masks stay exact ground truth.

The real labelled clips are mostly from still cameras; warping them is how the motion layer
(spec §4) is exercised on real fire under camera motion. The view is zoomed in by ``base_zoom``
so that the pan and the zoom oscillation stay inside the source frame (the rest is reflected).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .errors import InputError

__all__ = ["WarpedClip", "camera_path", "warp_clip"]


@dataclass(frozen=True)
class WarpedClip:
    """Warped frames (uint8 T×H×W×3), masks (bool T×H×W) and the homographies (T×3×3) used,
    each mapping source pixel coordinates to warped ones."""

    frames: np.ndarray
    masks: np.ndarray
    homographies: np.ndarray


def camera_path(
    n: int,
    size: tuple[int, int],
    seed: int = 0,
    pan_px: float = 1.5,
    zoom_amp: float = 0.04,
    shake_px: float = 0.6,
    rotate_deg: float = 0.5,
    base_zoom: float = 1.25,
    period: float = 60.0,
) -> np.ndarray:
    """``n`` homographies (3×3, float64) of a smooth camera path over a ``size`` = (H, W) frame.

    Pan: a back-and-forth horizontal sweep of peak speed ≈ ``pan_px`` px/frame (plus a slower
    vertical one); zoom: ``base_zoom·(1 + zoom_amp·sin)``; shake: smoothed random jitter of
    ≈ ``shake_px`` px RMS; roll: ``rotate_deg`` amplitude. All amplitudes 0 and ``base_zoom`` 1
    give identities.
    """
    if n < 1:
        raise InputError("n", f"must be ≥ 1, got {n}")
    h, w = size
    rng = np.random.default_rng(seed)
    k = np.arange(n, dtype=np.float64)
    omega = 2 * np.pi / period
    tx = pan_px / omega * np.sin(omega * k)
    ty = 0.4 * pan_px / omega * np.sin(0.5 * omega * k + 1.0)
    jitter = rng.standard_normal((n + 8, 2))
    kernel = np.ones(5) / np.sqrt(5.0)
    shake = np.stack([np.convolve(jitter[:, i], kernel, "same")[4:n + 4] for i in range(2)], 1)
    shake *= shake_px
    zoom = base_zoom * (1 + zoom_amp * np.sin(0.7 * omega * k + 0.3))
    theta = np.deg2rad(rotate_deg) * np.sin(0.9 * omega * k + 2.0)
    cx, cy = (w - 1) / 2, (h - 1) / 2
    out = np.empty((n, 3, 3))
    for i in range(n):
        c, s = np.cos(theta[i]) * zoom[i], np.sin(theta[i]) * zoom[i]
        # Output = centre + Z·R·(source − centre − t): the camera looks at centre + t.
        dx = cx + tx[i] + shake[i, 0]
        dy = cy + ty[i] + shake[i, 1]
        out[i] = np.array([[c, -s, cx - c * dx + s * dy],
                           [s, c, cy - s * dx - c * dy],
                           [0.0, 0.0, 1.0]])
    return out


def warp_clip(
    frames: np.ndarray,
    masks: np.ndarray,
    seed: int = 0,
    **path: float,
) -> WarpedClip:
    """Warp every frame (bilinear) and mask (nearest) by :func:`camera_path` (``**path``)."""
    frames = np.asarray(frames)
    masks = np.asarray(masks)
    if frames.ndim != 4 or frames.shape[3] != 3 or frames.dtype != np.uint8:
        raise InputError("frames", f"expected uint8 T×H×W×3, got {frames.dtype} {frames.shape}")
    if masks.shape != frames.shape[:3]:
        raise InputError("masks", f"expected shape {frames.shape[:3]}, got {masks.shape}")
    n, h, w = masks.shape
    hs = camera_path(n, (h, w), seed, **path)
    out_f = np.empty_like(frames)
    out_m = np.empty(masks.shape, bool)
    for i in range(n):
        out_f[i] = cv2.warpPerspective(frames[i], hs[i], (w, h), flags=cv2.INTER_LINEAR,
                                       borderMode=cv2.BORDER_REFLECT)
        out_m[i] = cv2.warpPerspective(masks[i].astype(np.uint8), hs[i], (w, h),
                                       flags=cv2.INTER_NEAREST,
                                       borderMode=cv2.BORDER_REFLECT) > 0
    return WarpedClip(out_f, out_m, hs)
