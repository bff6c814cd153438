"""Speed of the smoke methods (spec §7): ``smoke`` (fuzzy table + one on-line EKF step per frame
on ≤ ``smoke.online_samples`` pixels + opening + blobs + tracking), ``smoke-fixed``,
``smoke-otsu``, and the fuzzy stages alone (table look-up, direct evaluation, table rebuild)."""

from __future__ import annotations

import time

import numpy as np

from ..config import Config
from ..types import Frame
from . import Row
from .colour import synthetic_frames, time_method

__all__ = ["run", "smoke_frames"]


def smoke_frames(size: tuple[int, int], n: int) -> list[Frame]:
    """Synthetic frames (the fire clip) with a drifting bluish-white plume blended in (smoke is
    "white-bluish" early on, thesis 5.1), so the on-line EKF has confident pixels every frame."""
    h, w = size
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    out = []
    for f in synthetic_frames(size, n):
        cx, cy = w * (0.3 + 0.01 * f.index), h * 0.35
        r2 = ((xx - cx) / (0.12 * w)) ** 2 + ((yy - cy) / (0.2 * h)) ** 2
        alpha = np.minimum(1.0, 1.5 * np.exp(-r2))[..., None]
        tint = np.array([200.0, 204.0, 208.0], np.float32)
        img = f.image.astype(np.float32) * (1 - alpha) + alpha * tint
        out.append(Frame(img.astype(np.uint8), f.index, f.t, f.name, f.source))
    return out


def _median_ms(fn, reps: int) -> float:
    fn()
    t = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return float(np.median(t)) * 1e3


def _stage_rows(frame: Frame, model, size: str, reps: int) -> list[Row]:
    from ..smoke.crisp import smoke_inputs
    from ..smoke.fuzzy import FuzzySmoke

    fs = FuzzySmoke(model.params, model.rules)
    i, t = smoke_inputs(frame.image)

    def rebuild() -> None:
        fs.set_params(model.params)
        _ = fs.lut

    return [
        Row("smoke inputs (I, Ts)", size, _median_ms(lambda: smoke_inputs(frame.image), reps)),
        Row("fuzzy table look-up", size, _median_ms(lambda: fs(i, t), reps)),
        Row("fuzzy direct (no table)", size, _median_ms(lambda: fs.direct(i, t), 3)),
        Row("fuzzy table rebuild", "256x256", _median_ms(rebuild, reps)),
    ]


def _cpu_ms(method: str, frames: list[Frame], cfg: Config) -> float:
    """Median *CPU* (process) time per frame: robust to other processes sharing the core."""
    from ..methods.registry import make_detector

    det = make_detector(method, cfg)
    det.process(frames[0])
    times = []
    for f in frames[1:]:
        t0 = time.process_time()
        det.process(f)
        times.append(time.process_time() - t0)
    return float(np.median(times)) * 1e3


def run(sizes: list[tuple[int, int]], frames: int) -> list[Row]:
    from ..methods.smoke import SmokeDetector, load_smoke_model

    rows = []
    cfg = Config()
    for h, w in sizes:
        fr = smoke_frames((h, w), frames + 1)
        size = f"{w}x{h}"
        det = SmokeDetector(cfg)
        for f in fr:
            det.process(f)
        note = f"EKF updates {det.tuner.updates}/{len(fr)} frames, ≤{cfg.smoke.online_samples} px"
        rows.append(Row("smoke", size, time_method("smoke", fr, cfg) * 1e3, note))
        rows.append(Row("smoke (CPU time)", size, _cpu_ms("smoke", fr, cfg),
                        "process time: unaffected by other processes on the core"))
        rows.append(Row("smoke-fixed", size, time_method("smoke-fixed", fr, cfg) * 1e3))
        rows.append(Row("smoke-otsu", size, time_method("smoke-otsu", fr, cfg) * 1e3))
        rows += _stage_rows(fr[0], load_smoke_model(cfg), size, max(3, min(frames, 20)))
    return rows
