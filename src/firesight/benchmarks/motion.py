"""Speed of the motion layer: each stage and the whole ``visible`` pipeline, and fast vs reference
OMT (spec §3–§4; issue 3 targets: 640×360 ≥ 30 frames/s, 1280×720 ≥ 10 frames/s on one core;
fast OMT ≥ 20× the reference at 320×180 within 1 % relative flow difference).

Frames: the synthetic flickering-fire clip (:func:`firesight.synth.render_clip`) with a slow pan,
so both flows have work to do.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from ..config import Config
from ..detect.two_layer import VisibleDetector, plus_config
from ..flow.omt import flame_mass, omt_flow, omt_flow_reference
from ..synth import render_clip
from ..types import Frame
from . import Row

__all__ = ["run", "omt_comparison"]

_STAGES = ("colour", "flow_hs", "mass", "flow_omt", "motion", "opening", "blobs", "tracking")


def _frames(size: tuple[int, int], n: int) -> list[Frame]:
    clip = render_clip(n_frames=n, size=size, fire_start=0, pan_px_per_frame=0.7)
    return [Frame(img, k, k / clip.fps, f"{k:06d}", "bench") for k, img in enumerate(clip.frames)]


def _time_detector(det: VisibleDetector, frames: list[Frame]) -> tuple[float, dict[str, float]]:
    det.process(frames[0])
    det.process(frames[1])
    totals, stages = [], {s: [] for s in _STAGES}
    for f in frames[2:]:
        t0 = time.perf_counter()
        r = det.process(f)
        totals.append(time.perf_counter() - t0)
        for s in _STAGES:
            stages[s].append(r.timings.get(s, 0.0))
    return float(np.median(totals)), {s: float(np.median(v)) for s, v in stages.items()}


def omt_comparison(size: tuple[int, int] = (180, 320), n: int = 4) -> tuple[float, float, float]:
    """``(reference s/frame, fast s/frame, max relative flow difference)`` over ``n`` frame pairs.

    The fast solver runs to ``tol = 3e-4`` from a cold start (on this flickering clip a warm
    start from the previous frame's flow costs ~10 % *more* iterations: the fire's flow changes
    at random from frame to frame; the pipeline caps the iterations at ``omt_iter`` instead).
    The difference is ``‖u_fast − u_ref‖ / ‖u_ref‖``; both solve (17) with α = 1e-3, ε = 1e-3.
    """
    clip = render_clip(n_frames=n + 1, size=size, fire_start=0, pan_px_per_frame=0.7)
    masses = [flame_mass(f) for f in clip.frames]
    t_ref, t_fast, diffs = [], [], []
    for k in range(n):
        t0 = time.perf_counter()
        ur, vr = omt_flow_reference(masses[k], masses[k + 1])
        t_ref.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        r = omt_flow(masses[k], masses[k + 1], max_iter=1000, tol=3e-4)
        t_fast.append(time.perf_counter() - t0)
        num = np.sqrt(((r.u - ur) ** 2 + (r.v - vr) ** 2).sum(dtype=np.float64))
        den = np.sqrt((ur.astype(np.float64) ** 2 + vr ** 2).sum())
        diffs.append(float(num / max(den, 1e-12)))
    return float(np.median(t_ref)), float(np.median(t_fast)), float(max(diffs))


def run(sizes: list[tuple[int, int]], frames: int) -> list[Row]:
    rows: list[Row] = []
    cv2.setNumThreads(1)
    for h, w in sizes:
        fr = _frames((h, w), frames + 2)
        tag = f"{w}x{h}"
        total, stages = _time_detector(VisibleDetector(Config()), fr)
        for s in _STAGES:
            rows.append(Row(f"visible/{s}", tag, stages[s] * 1e3))
        rows.append(Row("visible", tag, total * 1e3, "whole pipeline"))
        total_p, _ = _time_detector(VisibleDetector(plus_config(), "visible-plus"), fr)
        rows.append(Row("visible-plus", tag, total_p * 1e3, "whole pipeline"))
    t_ref, t_fast, diff = omt_comparison()
    rows.append(Row("omt reference (spsolve)", "320x180", t_ref * 1e3))
    rows.append(Row("omt fast (PCG, tol 3e-4)", "320x180", t_fast * 1e3,
                    f"{t_ref / t_fast:.0f}x faster, rel. flow diff {100 * diff:.2f} %"))
    return rows
