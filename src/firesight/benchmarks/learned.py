"""Speed of method ``learned`` (ONNX Runtime, one intra-op thread) per stage and end to end.

Stages (from :attr:`FrameResult.timings`): ``network`` (colour conversion, padding, ONNX
Runtime), ``probability`` (calibration + bilinear resize to the frame), ``threshold``, then the
shared tail ``opening``, ``blobs``, ``tracking``. ``learned-fire-smoke`` runs both tails on one
network pass; ``learned-plume`` is the distant-plume network alone (at ``[learned]
plume_input_scale``), ``learned-fire-plume`` both networks (its second pass is the
``network/smoke`` row). Median over the frames; synthetic fire clip (:mod:`firesight.synth`).
"""

from __future__ import annotations

import time

import numpy as np

from ..methods.registry import make_detector
from . import Row
from .colour import synthetic_frames

__all__ = ["run"]

STAGES = ("network", "probability", "threshold", "opening", "blobs", "tracking")


def run(sizes: list[tuple[int, int]], frames: int) -> list[Row]:
    rows = []
    for h, w in sizes:
        fr = synthetic_frames((h, w), frames + 1)
        for method in ("learned", "learned-fire-smoke", "learned-plume", "learned-fire-plume"):
            det = make_detector(method)
            det.process(fr[0])
            total = []
            per: dict[str, list[float]] = {s: [] for s in STAGES + ("network/smoke",)}
            for f in fr[1:]:
                t0 = time.perf_counter()
                r = det.process(f)
                total.append(time.perf_counter() - t0)
                for s in per:
                    per[s].append(r.timings.get(s, 0.0))
            rows.append(Row(f"{method} (whole pipeline)", f"{w}x{h}",
                            float(np.median(total)) * 1e3,
                            f"1 ORT thread; fastest frame {min(total) * 1e3:.1f} ms"))
            if method == "learned":
                for s in STAGES:
                    rows.append(Row(f"  learned: {s}", f"{w}x{h}", float(np.median(per[s])) * 1e3,
                                    f"fastest {min(per[s]) * 1e3:.2f} ms"))
            if method == "learned-fire-plume":
                s = "network/smoke"
                rows.append(Row(f"  learned-fire-plume: {s}", f"{w}x{h}",
                                float(np.median(per[s])) * 1e3,
                                f"the plume network's pass; fastest {min(per[s]) * 1e3:.2f} ms"))
    return rows
