"""``firesight bench``: speed of every colour rule and method, as a table (ms/frame, frames/s).

Run it pinned to one core (``make bench`` uses ``taskset -c 0``) so numbers compare with the
README's. Frames are synthetic (:mod:`firesight.synth`) at the requested sizes.
"""

from __future__ import annotations

import argparse
import os
import time

import cv2
import numpy as np

from ..color.rules import RULES
from ..config import Config
from ..detect.methods import make_detector
from ..synth import render_clip
from ..types import Frame

__all__ = ["register", "bench", "time_method"]

SIZES = {"400x256": (256, 400), "640x360": (360, 640), "1280x720": (720, 1280)}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmark rules and methods (ms/frame, frames/s)")
    p.add_argument("--sizes", default="400x256,640x360,1280x720",
                   help="comma-separated WxH sizes (default: 400x256,640x360,1280x720)")
    p.add_argument("--methods", default=None,
                   help="comma-separated methods (default: every rule:* and colour)")
    p.add_argument("--frames", type=int, default=40, help="frames timed per case (default 40)")
    p.set_defaults(func=bench)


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


def bench(args: argparse.Namespace) -> int:
    methods = (args.methods.split(",") if args.methods
               else [f"rule:{r}" for r in RULES] + ["colour"])
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"firesight bench — {cores} core(s) available to this process, "
          f"OpenCV threads {cv2.getNumThreads()}, median of {args.frames} frames")
    print(f"| {'method':<16} | {'size':<9} | {'ms/frame':>9} | {'frames/s':>9} |")
    print(f"|{'-' * 18}|{'-' * 11}|{'-' * 11}|{'-' * 11}|")
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.lower().split("x"))
        clip = render_clip(n_frames=args.frames + 1, size=(h, w), fire_start=0)
        frames = [Frame(img, k, k / clip.fps, f"{k:06d}", "bench")
                  for k, img in enumerate(clip.frames)]
        for m in methods:
            s = time_method(m, frames)
            print(f"| {m:<16} | {size:<9} | {s * 1e3:>9.2f} | {1 / s:>9.1f} |", flush=True)
    return 0
