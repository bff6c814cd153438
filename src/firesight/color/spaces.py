"""Colour-space conversions of the thesis (spec §1, equations (1)–(3)) and their standard forms.

Every function takes a ``uint8`` H×W×3 RGB image and returns a float array of the same height
and width; the units of each channel are given in the docstring.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..validate import check_rgb

__all__ = [
    "rgb_to_hsi",
    "rgb_to_hsv",
    "rgb_to_lab_thesis",
    "rgb_to_lab_cie",
    "rgb_to_ycbcr",
    "lab_thesis_planes",
    "lab_thesis_buffers",
    "lab_cie_planes",
    "D65_WHITE",
]

D65_WHITE = (0.95047, 1.0, 1.08883)
"""CIE XYZ of the D65 reference white (Y = 1), the sRGB white point."""

_SRGB_TO_XYZ = np.array(
    [
        [0.4124564, 0.3575761, 0.1804375],
        [0.2126729, 0.7151522, 0.0721750],
        [0.0193339, 0.1191920, 0.9503041],
    ]
)


def _srgb_linear_lut() -> np.ndarray:
    c = np.arange(256, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


_LINEAR_LUT = _srgb_linear_lut()
_LINEAR_LUT_F32 = _LINEAR_LUT.astype(np.float32)


def rgb_to_hsi(image: np.ndarray) -> np.ndarray:
    """HSI of eq. (1).

    Returns H×W×3 float32: H in degrees [0, 360), S in [0, 1], I in [0, 1].
    ``I = (R+G+B)/3``; ``S = 1 − 3·min/(R+G+B)`` (0 for black);
    ``θ = arccos(½((R−G)+(R−B)) / sqrt((R−G)² + (R−B)(G−B)))``, ``H = θ`` if ``B ≤ G`` else
    ``360° − θ``; greys (zero denominator) get H = 0.
    """
    rgb = check_rgb(image).astype(np.float32) * np.float32(1 / 255)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    total = r + g + b
    intensity = total / 3
    mn = np.minimum(np.minimum(r, g), b)
    with np.errstate(invalid="ignore", divide="ignore"):
        sat = np.where(total > 0, 1 - 3 * mn / total, 0).astype(np.float32)
        num = 0.5 * ((r - g) + (r - b))
        den = np.sqrt((r - g) ** 2 + (r - b) * (g - b))
        cos = np.where(den > 1e-12, num / den, 1.0)
    theta = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    hue = np.where(b <= g, theta, 360.0 - theta)
    hue = np.where(den > 1e-12, hue, 0.0)
    hue = np.where(hue >= 360.0, hue - 360.0, hue)
    return np.stack([hue, np.clip(sat, 0, 1), intensity], axis=-1).astype(np.float32)


def rgb_to_hsv(image: np.ndarray) -> np.ndarray:
    """Standard HSV of eq. (2): H×W×3 float32, H in degrees [0, 360), S and V in [0, 1].

    ``V = max``, ``S = (max − min)/max`` (0 where max = 0), H by sextants (0 where S = 0).
    Computed by OpenCV's float conversion, which uses exactly these conventions.
    """
    rgb = check_rgb(image).astype(np.float32) * np.float32(1 / 255)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    h = hsv[..., 0]
    h[h >= 360.0] -= 360.0
    return hsv


_THESIS_MIX = np.array(
    [[0.299, 0.587, 0.114], [0.607, 0.174, 0.201], [0.0, 0.066, 1.117]], dtype=np.float64
)
"""Rows: the three linear combinations of R, G, B whose cube roots eq. (3) takes."""


_SCALE_LUT = np.arange(256, dtype=np.float64) * (1.0 / 255.0)
"""``v · (1/255)`` in float64 for every 8-bit value: the products ``astype(float64) *= 1/255``
forms, looked up (``cv2.LUT``) instead of converted and multiplied per pixel."""

_LAB_BLOCK_ROWS = 32
"""Rows per block of :func:`lab_thesis_planes`: the float64 work arrays of 32 rows stay in the
cache (≈ 4.5 ms instead of ≈ 7.4 ms at 752×582 on one core, and ≈ 11 ms for the unblocked
original)."""


def lab_thesis_planes(image: np.ndarray, out: tuple[np.ndarray, ...] | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (3) as three contiguous float64 H×W planes ``(L, a, b)`` (fast path of the rules).

    Computed in blocks of :data:`_LAB_BLOCK_ROWS` rows: R, G, B in [0, 1], the three mixes of
    eq. (3) (``cv2.transform``), their cube roots in place, then the planes from strided views
    (no channel split). Every step is elementwise, so the result is bit-identical to the
    straightforward whole-image form (tests/color/test_spaces.py checks all 2²⁴ colours).
    ``out``: the arrays of :func:`lab_thesis_buffers` to reuse (the returned planes are then
    ``out[2:]``, overwritten by the next call with the same ``out``).
    """
    img = check_rgb(image)
    h, w = img.shape[:2]
    if out is None:
        out = lab_thesis_buffers((h, w))
    rgb, mixed, big_l, a, b = out
    rows = rgb.shape[0]
    for r0 in range(0, h, rows):
        r1 = min(h, r0 + rows)
        rb, mb = rgb[: r1 - r0], mixed[: r1 - r0]
        cv2.LUT(img[r0:r1], _SCALE_LUT, dst=rb)  # v·(1/255) per 8-bit value: astype, *= 1/255
        cv2.transform(rb, _THESIS_MIX, dst=mb)  # Y', X', Z' of eq. (3)
        np.cbrt(mb, out=mb)
        y3, x3, z3 = mb[..., 0], mb[..., 1], mb[..., 2]
        lb, ab, bb = big_l[r0:r1], a[r0:r1], b[r0:r1]
        np.multiply(116.0, y3, out=lb)
        lb -= 16.0
        np.multiply(1.006, x3, out=ab)
        ab -= y3
        ab *= 500.0
        np.multiply(0.846, z3, out=bb)
        np.subtract(y3, bb, out=bb)
        bb *= 200.0
    return big_l, a, b


def lab_thesis_buffers(shape: tuple[int, int]) -> tuple[np.ndarray, ...]:
    """Work arrays of :func:`lab_thesis_planes` for H×W images: two float64 blocks
    (rows × W × 3) and the three float64 H×W planes."""
    h, w = shape
    rows = min(h, _LAB_BLOCK_ROWS)
    return (np.empty((rows, w, 3)), np.empty((rows, w, 3)), np.empty((h, w)), np.empty((h, w)),
            np.empty((h, w)))


def rgb_to_lab_thesis(image: np.ndarray) -> np.ndarray:
    """The thesis's approximate Lab, eq. (3), with R, G, B in [0, 1].

    ``Y' = 0.299R + 0.587G + 0.114B``;
    ``L = 116·Y'^(1/3) − 16``;
    ``a = 500·(1.006·(0.607R + 0.174G + 0.201B)^(1/3) − Y'^(1/3))``;
    ``b = 200·(Y'^(1/3) − 0.846·(0.066G + 1.117B)^(1/3))``.

    Returns float64 H×W×3 (float64 so the mean rule (11)–(12) on it is reproducible by an
    independent implementation to the last pixel). L spans [−16, 100].
    """
    return np.stack(lab_thesis_planes(image), axis=-1)


def lab_cie_planes(image: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CIE L*a*b* as three contiguous float32 H×W planes; see :func:`rgb_to_lab_cie`."""
    img = check_rgb(image)
    lin = _LINEAR_LUT_F32[img]
    m = (_SRGB_TO_XYZ / np.asarray(D65_WHITE)[:, None]).astype(np.float32)
    xyz = cv2.transform(lin, m)
    delta = 6.0 / 29.0
    planes = []
    for p in cv2.split(xyz):
        lin_part = p * np.float32(1.0 / (3 * delta**2)) + np.float32(4.0 / 29.0)
        planes.append(np.where(p > delta**3, np.cbrt(p), lin_part))
    fx, fy, fz = planes
    return 116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)


def rgb_to_lab_cie(image: np.ndarray) -> np.ndarray:
    """Standard CIE 1976 L*a*b* of sRGB (IEC 61966-2-1) under D65, float32 H×W×3.

    sRGB gamma is removed (by a 256-entry table), XYZ = M·RGB_linear, then
    ``L* = 116 f(Y/Yn) − 16``, ``a* = 500 (f(X/Xn) − f(Y/Yn))``, ``b* = 200 (f(Y/Yn) − f(Z/Zn))``
    with ``f(t) = t^(1/3)`` for ``t > (6/29)³`` else ``t/(3(6/29)²) + 4/29``.
    L* in [0, 100]; pure sRGB red gives (53.24, 80.09, 67.20).
    """
    return np.stack(lab_cie_planes(image), axis=-1).astype(np.float32)


def rgb_to_ycbcr(image: np.ndarray) -> np.ndarray:
    """ITU-R BT.601 full-range YCbCr as used by Celik & Demirel (2009): float32, each on 0–255.

    ``Y = 0.299R + 0.587G + 0.114B``, ``Cb = 128 + 0.564(B − Y)``, ``Cr = 128 + 0.713(R − Y)``.
    """
    rgb = check_rgb(image).astype(np.float32)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    y = 0.299 * r + 0.587 * g + 0.114 * b
    out = np.empty_like(rgb)
    out[..., 0] = y
    out[..., 1] = 128.0 + 0.564 * (b - y)
    out[..., 2] = 128.0 + 0.713 * (r - y)
    return out
