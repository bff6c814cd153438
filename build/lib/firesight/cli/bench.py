"""``firesight bench``: speed tables (ms/frame, frames/s) of every benchmark suite.

Run it pinned to one core (``make bench`` uses ``taskset -c 0``) so numbers compare with the
README's. Frames are synthetic (:mod:`firesight.synth`) at the requested sizes.
"""

from __future__ import annotations

import argparse
import importlib
import os

import cv2

from ..benchmarks import SUITES

__all__ = ["register", "bench"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmark the detectors (ms/frame, frames/s)")
    p.add_argument("--sizes", default="400x256,640x360,1280x720",
                   help="comma-separated WxH sizes (default: 400x256,640x360,1280x720)")
    p.add_argument("--suites", default=",".join(SUITES),
                   help=f"comma-separated suites (default: all = {','.join(SUITES)})")
    p.add_argument("--frames", type=int, default=40, help="frames timed per case (default 40)")
    p.set_defaults(func=bench)


def bench(args: argparse.Namespace) -> int:
    from ..errors import MethodError

    sizes = []
    for s in args.sizes.split(","):
        try:
            w, h = (int(v) for v in s.lower().split("x"))
        except ValueError:
            raise MethodError(f"bad size {s!r}; expected WxH such as 640x360") from None
        sizes.append((h, w))
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"firesight bench — {cores} core(s) available to this process, "
          f"OpenCV threads {cv2.getNumThreads()}, median of {args.frames} frames per case")
    for name in args.suites.split(","):
        if name not in SUITES:
            raise MethodError(f"unknown suite {name!r}; known: {', '.join(SUITES)}")
        module, fn = SUITES[name].split(":")
        print(f"\n## {name}\n")
        print(f"| {'case':<28} | {'size':<9} | {'ms/frame':>9} | {'frames/s':>9} | note")
        print(f"|{'-' * 30}|{'-' * 11}|{'-' * 11}|{'-' * 11}|------")
        for row in getattr(importlib.import_module(module), fn)(sizes, args.frames):
            print(f"| {row.case:<28} | {row.size:<9} | {row.ms:>9.2f} | {row.fps:>9.1f} | "
                  f"{row.note}", flush=True)
    return 0
