"""Speed of method ``learned`` (ONNX Runtime, one intra-op thread) per stage and end to end.

Stages (from :attr:`FrameResult.timings`): ``hold`` (the held region following the camera,
``[learned] fire_verifier_hold_follow``), ``network`` (colour conversion, padding, ONNX
Runtime), ``probability`` (calibration + bilinear resize to the frame), ``threshold``, the
fire candidate ``verifier`` (on in the ``learned`` preset: its opening, pieces, features,
trees), then the shared tail ``opening``, ``blobs``, ``tracking``; ``network/zoom`` is the
held region's ×2 windows (``[learned] fire_verifier_hold_zoom``, on the frames that have a
held region). ``learned-fire-smoke`` runs both tails on one network pass; ``learned-plume`` is
the distant-plume network alone (at ``[learned] plume_input_scale``), ``learned-fire-plume``
both networks (a second pass reports its own ``network/<kind>`` row). ``learned`` also runs
with the two off-by-default scale options where they apply: ``[learned] network_max_side =
640`` (sizes above 640 px: the network on the frame shrunk to a 640-px long side) and
``network_second_side = 384`` (sizes above 384 px: a second run at a 384-px long side, the
maps' minimum). Median over the frames; synthetic fire clip (:mod:`firesight.synth`).
"""

from __future__ import annotations

import time

import numpy as np

from ..config import config_from_dict
from ..methods.registry import make_detector
from . import Row
from .colour import synthetic_frames

__all__ = ["run"]

STAGES = ("hold", "network", "probability", "threshold", "verifier", "opening", "blobs",
          "tracking")
OPTIONS = (("network_max_side", 640, "network on the frame shrunk to 640 px"),
           ("network_second_side", 384, "a second run at 384 px, min of the maps"))
"""The extra ``learned`` cases: ``[learned]`` key, value (timed on frames whose long side is
above it), note."""


def _time(det, fr) -> tuple[list[float], dict[str, list[float]]]:
    """Whole-pipeline seconds per frame after a warm-up frame, and each stage's seconds."""
    det.process(fr[0])
    total, timings = [], []
    for f in fr[1:]:
        t0 = time.perf_counter()
        r = det.process(f)
        total.append(time.perf_counter() - t0)
        timings.append(r.timings)
    return total, {s: [t.get(s, 0.0) for t in timings] for s in {k for t in timings for k in t}}


def run(sizes: list[tuple[int, int]], frames: int) -> list[Row]:
    rows = []
    for h, w in sizes:
        fr = synthetic_frames((h, w), frames + 1)
        for key, value, note in OPTIONS:
            if max(h, w) <= value:
                continue
            det = make_detector("learned", config_from_dict({"learned": {key: value}}))
            total, _ = _time(det, fr)
            rows.append(Row(f"learned, {key} = {value} (whole pipeline)", f"{w}x{h}",
                            float(np.median(total)) * 1e3,
                            f"{note}; fastest frame {min(total) * 1e3:.1f} ms"))
        for method in ("learned", "learned-fire-smoke", "learned-plume", "learned-fire-plume"):
            total, per = _time(make_detector(method), fr)
            rows.append(Row(f"{method} (whole pipeline)", f"{w}x{h}",
                            float(np.median(total)) * 1e3,
                            f"1 ORT thread; fastest frame {min(total) * 1e3:.1f} ms"))
            shown = STAGES if method == "learned" else ()
            # a further network pass reports as network/<kind> (LearnedDetector)
            shown += tuple(sorted(s for s in per if s.startswith("network/")))
            for s in shown:
                t = per.get(s, [0.0])
                note = _note(s)
                rows.append(Row(f"  {method}: {s}", f"{w}x{h}", float(np.median(t)) * 1e3,
                                f"{note}fastest {min(t) * 1e3:.2f} ms"))
    return rows


def _note(stage: str) -> str:
    """What a stage row's time is, before its fastest frame."""
    if stage == "network/zoom":
        return "the held region's ×2 windows, frames with one; "
    return "a second network's pass; " if stage.startswith("network/") else ""
