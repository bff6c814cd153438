"""Speed of the IR pipeline: method ``ir`` (Otsu → dense LK → motion rule → opening → blobs →
tracking) on synthetic thermal frames, plus its stages alone.

Frames: a smooth random background (≈ 20 % of pixels above Otsu's threshold, a realistic worst
case seen on 8-bit LWIR terrain) with a flickering hot blob and a drifting hot square, as 8-bit
intensity in ``Frame.ir``.
"""

from __future__ import annotations

import dataclasses
import time

import cv2
import numpy as np

from ..config import Config
from ..detect.methods import make_detector
from ..flow.lucas_kanade import lucas_kanade_dense
from ..ir.thermal import gray_to_rgb
from ..types import Frame
from . import Row

__all__ = ["run", "thermal_frames"]


def thermal_frames(size: tuple[int, int], n: int, seed: int = 0) -> list[Frame]:
    """``n`` synthetic 8-bit thermal frames of ``size = (H, W)``."""
    h, w = size
    rng = np.random.default_rng(seed)
    bg = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 6)
    bg = (bg - bg.min()) / (bg.max() - bg.min()) * 120 + 20
    yy, xx = np.mgrid[0:h, 0:w]
    frames = []
    for k in range(n):
        img = bg + rng.normal(0, 2, (h, w)).astype(np.float32)
        r = 0.05 * min(h, w) * (1 + 0.3 * rng.random())
        img[(xx - 0.6 * w) ** 2 + (yy - 0.5 * h) ** 2 < r * r] = 230 + 20 * rng.random()
        x0 = int(0.1 * w + 2 * k) % (w - 40)
        img[int(0.3 * h):int(0.3 * h) + 30, x0:x0 + 30] = 200
        ir = np.clip(img, 0, 255).astype(np.uint8)
        frames.append(Frame(gray_to_rgb(ir), k, k / 25.0, f"{k:06d}", "bench", ir=ir))
    return frames


def _median_ms(fn, items) -> float:
    times = []
    for it in items:
        t0 = time.perf_counter()
        fn(it)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1e3


def run(sizes: list[tuple[int, int]], frames: int) -> list[Row]:
    rows = []
    for h, w in sizes:
        fr = thermal_frames((h, w), frames + 1)
        size = f"{w}x{h}"
        for rule in ("literal", "circular"):
            for scope in ("frame", "blob"):
                cfg = Config()
                cfg = dataclasses.replace(cfg, ir=dataclasses.replace(cfg.ir, rule=rule,
                                                                      scope=scope))
                det = make_detector("ir", cfg)
                det.process(fr[0])
                ms = _median_ms(det.process, fr[1:])
                rows.append(Row(f"ir ({rule}, {scope})", size, ms))
        pairs = list(zip(fr[:-1], fr[1:], strict=True))
        rows.append(Row("lk dense (7 px, 1 level)", size,
                        _median_ms(lambda p: lucas_kanade_dense(p[0].ir, p[1].ir), pairs)))
        rows.append(Row("lk dense (7 px, 3 levels)", size,
                        _median_ms(lambda p: lucas_kanade_dense(p[0].ir, p[1].ir, levels=3),
                                   pairs)))
    return rows
