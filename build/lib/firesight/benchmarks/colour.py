"""Speed of every colour rule (raw) and of the ``colour`` method."""

from __future__ import annotations

import time

import numpy as np

from ..color.rules import RULES
from ..config import Config
from ..methods.registry import make_detector
from ..synth import render_clip
from ..types import Frame
from . import Row

__all__ = ["run", "time_method", "synthetic_frames"]


def synthetic_frames(size: tuple[int, int], n: int) -> list[Frame]:
    """``n`` synthetic frames of ``size`` = (H, W) with a fire from the first frame."""
    clip = render_clip(n_frames=n, size=size, fire_start=0)
    return [Frame(img, k, k / clip.fps, f"{k:06d}", "bench") for k, img in enumerate(clip.frames)]


def time_method(method: str, frames: list[Frame], config: Config | None = None) -> float:
    """Median seconds per frame of ``method`` over ``frames`` (after one warm-up frame)."""
    det = make_detector(method, config)
    det.process(frames[0])
    times = []
    for f in frames[1:]:
        t0 = time.perf_counter()
        det.process(f)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def run(sizes: list[tuple[int, int]], frames: int) -> list[Row]:
    rows = []
    for h, w in sizes:
        fr = synthetic_frames((h, w), frames + 1)
        for m in [f"rule:{r}" for r in RULES] + ["colour"]:
            rows.append(Row(m, f"{w}x{h}", time_method(m, fr) * 1e3))
    return rows
