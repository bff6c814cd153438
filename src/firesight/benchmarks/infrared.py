"""Speed of the IR pipelines: method ``ir`` (Otsu → dense LK → motion rule → opening → blobs →
tracking) and method ``ir-plus`` (hot spots → blobs → tracking) on synthetic thermal frames, plus
their stages alone.

Frames: a smooth random background (≈ 20 % of pixels above Otsu's threshold, a realistic worst
case seen on 8-bit LWIR terrain) with a flickering hot blob and a drifting hot square, as 8-bit
intensity in ``Frame.ir``.
"""

from __future__ import annotations

import dataclasses
import time

import cv2
import numpy as np

from ..config import Config, with_settings
from ..flow.lucas_kanade import lucas_kanade_dense
from ..ir.spots import spot_score
from ..ir.thermal import gray_to_rgb
from ..methods.registry import make_detector
from ..types import Frame
from . import Row

__all__ = ["run", "thermal_frames", "fire_front_frames"]


def thermal_frames(size: tuple[int, int], n: int, seed: int = 0,
                   spread: bool = False) -> list[Frame]:
    """``n`` synthetic 8-bit thermal frames of ``size = (H, W)``. ``spread``: warm terrain
    patches over the whole frame, so Otsu's hot class covers ≈ 20–30 % of it everywhere (the
    worst case for the hot-pixel LK, as on 8-bit LWIR terrain)."""
    h, w = size
    rng = np.random.default_rng(seed)
    bg = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 6)
    bg = (bg - bg.min()) / (bg.max() - bg.min())
    if spread:
        bg = np.where(bg > 0.55, 150.0, 40.0) + 30 * bg
    else:
        bg = bg * 120 + 20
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


def fire_front_frames(size: tuple[int, int], n: int, seed: int = 0) -> list[Frame]:
    """``n`` synthetic 8-bit UAV stills of a fire front: warm terrain ≈ 40 ± 2, a burning band
    (≈ 3 % of the frame, 90–140 grey levels) ending in a flaming line with hotter cores, so
    ``ir-plus`` grows every core into the band (the default ``[ir.spots] grow = "relative"``)."""
    h, w = size
    rng = np.random.default_rng(seed)
    frames = []
    y0, y1, x0, x1 = int(0.4 * h), int(0.48 * h), int(0.2 * w), int(0.8 * w)
    for k in range(n):
        img = 40 + 2 * rng.standard_normal((h, w)).astype(np.float32)
        img[y0:y1, x0:x1] = 90 + 50 * rng.random((y1 - y0, x1 - x0))
        img[y1 - 4:y1, x0:x1] = 200 + 20 * rng.random((4, x1 - x0))
        for x in range(x0 + 10, x1 - 10, max(20, (x1 - x0) // 8)):
            img[y1 - 5:y1 + 1, x:x + 6] = 255
        ir = np.clip(img, 0, 255).astype(np.uint8)
        frames.append(Frame(gray_to_rgb(ir), k, k / 25.0, f"{k:06d}", "bench", ir=ir))
    return frames


def _median_ms(fn, items) -> tuple[float, float]:
    """Median wall and median process-CPU milliseconds per call (CPU time is less sensitive to
    other processes sharing the core)."""
    wall, cpu = [], []
    for it in items:
        t0, c0 = time.perf_counter(), time.process_time()
        fn(it)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)) * 1e3, float(np.median(cpu)) * 1e3


def _row(case: str, size: str, times: tuple[float, float]) -> Row:
    return Row(case, size, times[0], f"cpu {times[1]:.2f} ms")


def run(sizes: list[tuple[int, int]], frames: int) -> list[Row]:
    rows = []
    for h, w in sizes:
        fr = thermal_frames((h, w), frames + 1)
        size = f"{w}x{h}"
        variants = [{"rule": "literal", "scope": "frame"}, {"rule": "circular", "scope": "frame"},
                    {"rule": "circular", "scope": "blob"}, {"decision": "blob"}]
        for var in variants:
            cfg = Config()
            cfg = dataclasses.replace(cfg, ir=dataclasses.replace(cfg.ir, **var))
            det = make_detector("ir", cfg)
            det.process(fr[0])
            name = ", ".join(f"{k}={v}" for k, v in var.items())
            rows.append(_row(f"ir ({name})", size, _median_ms(det.process, fr[1:])))
        spread = thermal_frames((h, w), frames + 1, spread=True)
        det = make_detector("ir", Config())
        det.process(spread[0])
        hot = float(det.process(spread[1]).stages["hot"].mean())
        wall, cpu = _median_ms(det.process, spread[2:])
        rows.append(Row("ir (thesis), hot spread", size, wall,
                        f"cpu {cpu:.2f} ms, hot class {hot:.0%} of the frame"))
        for name, var in (("ir-plus", {}), ("ir-plus (spots.grow=off)", {"grow": "off"}),
                          ("ir-plus (spots.grow=hot)", {"grow": "hot"}),
                          ("ir-plus (spots.min_flicker=1)", {"min_flicker": 1.0})):
            cfg = with_settings(Config(), {"ir": {"spots": var}})
            det = make_detector("ir-plus", cfg)
            det.process(fr[0])
            rows.append(_row(name, size, _median_ms(det.process, fr[1:])))
        det = make_detector("ir-plus", Config())
        det.process(spread[0])
        rows.append(_row("ir-plus, hot spread", size, _median_ms(det.process, spread[1:])))
        front = fire_front_frames((h, w), frames + 1)
        det = make_detector("ir-plus", Config())
        det.process(front[0])
        rows.append(_row("ir-plus, fire front (relative growth)", size,
                         _median_ms(det.process, front[1:])))
        rows.append(_row("spot score alone (radii 1-16)", size,
                         _median_ms(lambda f: spot_score(f.ir), fr[1:])))
        pairs = list(zip(fr[:-1], fr[1:], strict=True))
        rows.append(_row("lk dense full frame (7 px)", size,
                         _median_ms(lambda p: lucas_kanade_dense(p[0].ir, p[1].ir), pairs)))
        rows.append(_row("lk dense full, 3 levels", size,
                         _median_ms(lambda p: lucas_kanade_dense(p[0].ir, p[1].ir, levels=3),
                                    pairs)))
    return rows
