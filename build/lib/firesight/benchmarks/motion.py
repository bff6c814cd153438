"""Speed of the motion layer: each stage and the whole ``visible`` pipeline, and fast vs reference
OMT (spec §3–§4; issue 3 targets: 640×360 ≥ 30 frames/s, 1280×720 ≥ 10 frames/s on one core;
fast OMT ≥ 20× the reference at 320×180 within 1 % relative flow difference).

Frames: the synthetic flickering-fire clip (:func:`firesight.synth.render_clip`) with a slow pan,
so both flows have work to do.
"""

from __future__ import annotations

import time

import numpy as np

from ..config import Config
from ..flow.omt import flame_mass, omt_flow, omt_flow_dual, omt_flow_reference
from ..methods.visible import VisibleDetector, plus_config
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


def omt_comparison(
    size: tuple[int, int] = (180, 320), n: int = 4
) -> dict[str, tuple[float, float, float, float]]:
    """Fast solvers vs the direct reference on ``n`` frame pairs of the synthetic clip.

    Returns ``{name: (reference s/frame, fast s/frame, max relative flow difference, mean
    iterations)}`` for ``"dual"`` (:func:`omt_flow_dual`, tol 1e-3 — the config default) and
    ``"primal"`` (:func:`omt_flow`, tol 3e-4). Cold starts: on this flickering clip a warm start
    from the previous frame's flow saves nothing (the fire's flow changes at random from frame
    to frame). The difference is ``‖u_fast − u_ref‖ / ‖u_ref‖``; all solve (17) with
    α = 1e-3, ε = 1e-3.
    """
    clip = render_clip(n_frames=n + 1, size=size, fire_start=0, pan_px_per_frame=0.7)
    masses = [flame_mass(f) for f in clip.frames]
    solvers = {
        "dual": lambda a, b: omt_flow_dual(a, b, max_iter=1000, tol=1e-3),
        "primal": lambda a, b: omt_flow(a, b, max_iter=1000, tol=3e-4),
    }
    t_ref: list[float] = []
    stats: dict[str, list[tuple[float, float, int]]] = {k: [] for k in solvers}
    for k in range(n):
        t0 = time.perf_counter()
        ur, vr = omt_flow_reference(masses[k], masses[k + 1])
        t_ref.append(time.perf_counter() - t0)
        den = np.sqrt((ur.astype(np.float64) ** 2 + vr**2).sum())
        for name, solve in solvers.items():
            t0 = time.perf_counter()
            r = solve(masses[k], masses[k + 1])
            dt = time.perf_counter() - t0
            num = np.sqrt(((r.u - ur) ** 2 + (r.v - vr) ** 2).sum(dtype=np.float64))
            stats[name].append((dt, float(num / max(den, 1e-12)), r.iterations))
    ref = float(np.median(t_ref))
    return {
        name: (ref, float(np.median([x[0] for x in st])), max(x[1] for x in st),
               float(np.mean([x[2] for x in st])))
        for name, st in stats.items()
    }


def run(sizes: list[tuple[int, int]], frames: int) -> list[Row]:
    rows: list[Row] = []
    for h, w in sizes:
        fr = _frames((h, w), frames + 2)
        tag = f"{w}x{h}"
        total, stages = _time_detector(VisibleDetector(Config()), fr)
        for s in _STAGES:
            rows.append(Row(f"visible/{s}", tag, stages[s] * 1e3))
        rows.append(Row("visible", tag, total * 1e3, "whole pipeline"))
        total_p, _ = _time_detector(VisibleDetector(plus_config(), "visible-plus"), fr)
        rows.append(Row("visible-plus", tag, total_p * 1e3, "whole pipeline"))
    cmp = omt_comparison()
    t_ref = cmp["dual"][0]
    rows.append(Row("omt reference (spsolve)", "320x180", t_ref * 1e3))
    for name, (ref, fast, diff, its) in cmp.items():
        rows.append(Row(f"omt fast {name} PCG", "320x180", fast * 1e3,
                        f"{ref / fast:.0f}x faster, rel. flow diff {100 * diff:.2f} %, "
                        f"{its:.0f} iterations"))
    return rows
