"""Flame-colour rules (spec §2): pure functions ``uint8 RGB frame → bool mask``.

The thesis's own rule is :func:`lab_mean_rule` (eqs. (11)–(12)); the others are the baselines it
cites or that the literature uses, shipped for comparison. Each rule is registered in
:data:`RULES` under its CLI name (``--method rule:<name>``).

References
----------
.. [thesis] Yuan, C. (2017). *Vision-based forest fire detection, monitoring and surveillance
   using unmanned aerial vehicles* (PhD thesis), §3.1.1, eqs. (10)–(12).
.. [chen] Chen, T.-H., Wu, P.-H., Chiou, Y.-C. (2004). An early fire-detection method based on
   image processing. *ICIP 2004*, 1707–1710.
.. [celik] Celik, T., Demirel, H. (2009). Fire detection in video sequences using a generic
   color model. *Fire Safety Journal* 44(2), 147–158.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Literal

import cv2
import numpy as np

from ..errors import MethodError
from ..validate import check_rgb
from .spaces import lab_cie_planes, lab_thesis_buffers, lab_thesis_planes, rgb_to_ycbcr

__all__ = [
    "RULES",
    "get_rule",
    "apply_rule",
    "lab_mean_rule",
    "lab_thesis_rule",
    "lab_cie_rule",
    "hsi_rule",
    "rgb_rule",
    "chen_rule",
    "celik_rule",
]

Rule = Callable[..., np.ndarray]


def lab_mean_rule(lab: np.ndarray | tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """The thesis's mean rule (11)–(12) on a Lab-like image (H×W×3, or three H×W planes).

    ``A_Φ = (1/N)·Σ P_Φ(x, y)`` for Φ ∈ {L, a, b} (11), accumulated in float64; a pixel is
    fire-coloured iff ``P_Φ(x, y) > A_Φ`` for all three channels (12). Returns a bool H×W mask.
    No pixel of a constant plane is above its mean: a float64 sum can round that mean a few
    ulps below the value (NumPy ≥ 2.4 does), so a plane whose every pixel compares above its
    computed mean is taken as constant (of a plane that is not, some pixel lies below).
    """
    planes = (lab[..., 0], lab[..., 1], lab[..., 2]) if isinstance(lab, np.ndarray) else lab
    mask = None
    for p in planes:
        above = p > p.mean(dtype=np.float64)
        if above.all():
            above[...] = False
        mask = above if mask is None else np.logical_and(mask, above, out=mask)
    return mask


_LAB_BUFFERS = threading.local()
"""Work arrays of :func:`lab_thesis_rule` per thread and frame size (the planes never leave the
rule, so they are reused from frame to frame instead of allocated: the conversion was the
largest cost of the simulator's loop). Up to 4 sizes are kept per thread."""


def lab_thesis_rule(image: np.ndarray) -> np.ndarray:
    """``lab-thesis``: the mean rule (11)–(12) on the thesis's Lab approximation (3), in float64."""
    img = check_rgb(image)
    key = (img.shape[0], img.shape[1])
    cache = getattr(_LAB_BUFFERS, "by_size", None)
    if cache is None:
        cache = _LAB_BUFFERS.by_size = {}
    buf = cache.get(key)
    if buf is None:
        if len(cache) >= 4:
            cache.clear()
        buf = cache[key] = lab_thesis_buffers(key)
    return lab_mean_rule(lab_thesis_planes(img, out=buf))


def lab_cie_rule(image: np.ndarray) -> np.ndarray:
    """``lab-cie``: the mean rule (11)–(12) on standard CIE L*a*b* (D65, sRGB)."""
    return lab_mean_rule(lab_cie_planes(image))


def hsi_rule(
    image: np.ndarray,
    scene: Literal["auto", "bright", "dark"] = "auto",
    h_max: float = 60.0,
    s_min_bright: float = 30.0,
    s_min_dark: float = 20.0,
    i_min: float = 127.0,
    dark_mean_intensity: float = 100.0,
) -> np.ndarray:
    """``hsi``: the HSI rule (10) of the thesis.

    ``0° ≤ H ≤ h_max`` (60°), ``S ∈ [s_min, 100]`` with S in percent — ``s_min`` = 30 for a bright
    scene, 20 for a dark one — and ``i_min ≤ I ≤ 255`` (I on 0–255, i_min = 127).
    ``scene="auto"`` calls a frame dark when its mean intensity (0–255) is below
    ``dark_mean_intensity`` (100; the thesis does not say how to tell, this is our choice).
    """
    # H ≤ 60° ⇔ (B ≤ G and θ ≤ 60°) or grey (H := 0): θ ≤ 60° ⇔ cos θ ≥ ½, so no arccos is
    # needed (H = 360° − θ > 180° when B > G). Same pixels as thresholding rgb_to_hsi's H.
    if scene not in ("auto", "bright", "dark"):
        raise MethodError(f"hsi rule: scene must be auto, bright or dark, got {scene!r}")
    rgb = check_rgb(image).astype(np.float32)
    r, g, b = cv2.split(rgb)
    total = r + g + b
    i = total * np.float32(1 / 3)
    if scene == "auto":
        scene = "dark" if float(i.mean()) < dark_mean_intensity else "bright"
    s_min = s_min_dark if scene == "dark" else s_min_bright
    mn = np.minimum(np.minimum(r, g), b)
    # S (percent) ≥ s_min ⇔ 100·(1 − 3·min/total) ≥ s_min ⇔ 3·min·100 ≤ (100 − s_min)·total
    sat_ok = (300.0 * mn <= (100.0 - s_min) * total) & (total > 0)
    rg, rb, gb = r - g, r - b, g - b
    num = 0.5 * (rg + rb)
    den = np.sqrt(rg * rg + rb * gb)
    grey = den <= 1e-12 * 255
    # (1 − 1e-6): keep hues exactly on the bound (R = G gives θ = 60° exactly) despite rounding
    hue_ok = grey | ((b <= g) & (num >= np.float32(np.cos(np.radians(h_max)) * (1 - 1e-6)) * den))
    return hue_ok & sat_ok & (i >= i_min) & (i <= 255.0)


def rgb_rule(image: np.ndarray, r_min: int = 140) -> np.ndarray:
    """``rgb``: the RGB order rule ``R > G > B`` with a red floor ``R > r_min`` (0–255).

    ``r_min`` = 140 (≈ 0.55 of full scale, inside the 0.45–0.7 range the thesis cites).
    """
    img = check_rgb(image)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > r_min) & (r > g) & (g > b)


def chen_rule(image: np.ndarray, r_t: float = 125.0, s_t: float = 60.0) -> np.ndarray:
    """``chen``: Chen et al. (2004) RGB + saturation rule.

    (1) ``R > R_T``; (2) ``R ≥ G > B``; (3) ``S ≥ (255 − R)·S_T / R_T``, with S the HSI saturation
    in percent (0–100). The paper gives ``R_T`` ∈ [115, 135] and ``S_T`` ∈ [55, 65]; defaults are
    the mid-points 125 and 60.
    """
    img = check_rgb(image)
    r = img[..., 0].astype(np.float32)
    g = img[..., 1].astype(np.float32)
    b = img[..., 2].astype(np.float32)
    total = r + g + b
    mn = np.minimum(np.minimum(r, g), b)
    with np.errstate(invalid="ignore", divide="ignore"):
        sat = np.where(total > 0, (1.0 - 3.0 * mn / total) * 100.0, 0.0)
    return (r > r_t) & (r >= g) & (g > b) & (sat >= (255.0 - r) * s_t / r_t)


def celik_rule(image: np.ndarray, tau: float = 40.0) -> np.ndarray:
    """``celik``: Celik & Demirel (2009) YCbCr rules (1)–(4).

    (1) ``Y > Cb``; (2) ``Cr > Cb``; (3) ``Y > Y_mean ∧ Cb < Cb_mean ∧ Cr > Cr_mean`` (frame
    means); (4) ``|Cb − Cr| ≥ τ`` with τ = 40 (the paper's operating point). The paper's fifth
    rule, a polynomial region of the Cb–Cr plane fitted to their training set, is not implemented:
    its coefficients are only given graphically-derived in the paper and we could not verify them.
    """
    ycc = rgb_to_ycbcr(image)
    y, cb, cr = ycc[..., 0], ycc[..., 1], ycc[..., 2]
    ym, cbm, crm = (float(v) for v in ycc.reshape(-1, 3).mean(axis=0, dtype=np.float64))
    return (y > cb) & (cr > cb) & (y > ym) & (cb < cbm) & (cr > crm) & (np.abs(cb - cr) >= tau)


RULES: dict[str, Rule] = {
    "lab-thesis": lab_thesis_rule,
    "lab-cie": lab_cie_rule,
    "hsi": hsi_rule,
    "rgb": rgb_rule,
    "chen": chen_rule,
    "celik": celik_rule,
}
"""Colour rules by CLI name."""


def get_rule(name: str) -> Rule:
    """The rule registered as ``name``; :class:`MethodError` listing the known names otherwise."""
    try:
        return RULES[name]
    except KeyError:
        known = ", ".join(sorted(RULES))
        raise MethodError(f"unknown colour rule {name!r}; known rules: {known}") from None


def apply_rule(name: str, image: np.ndarray, **params: object) -> np.ndarray:
    """Run the named rule on a checked uint8 RGB image; returns a bool H×W mask."""
    return get_rule(name)(check_rgb(image), **params)
