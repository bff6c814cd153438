"""``firesight demo``: the built-in mission, needing no data from outside the repository.

Flies the default ``lab`` scenario (the thesis's 4 m × 4 m field, tracks 1 m apart, one fire,
three 6-s confirmation hovers) with the detector in the loop, writes the simulator's outputs to
``--out`` and prints where they are and the summary numbers. ``--scenario forest`` flies the larger
outdoor one.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register", "demo"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="fly the built-in UAV mission (no external data needed)")
    p.add_argument("--out", type=Path, default=Path("demo-output"),
                   help="output folder (default: demo-output/)")
    p.add_argument("--method", default="visible",
                   help="detection method in the loop (default: visible, the thesis two-layer)")
    p.add_argument("--scenario", default="lab", help="scenario (default: lab)")
    p.set_defaults(func=demo)


def demo(args: argparse.Namespace) -> int:
    from ..uav.outputs import summary_lines
    from .simulate import run_scenario

    print(f"firesight demo: flying scenario {args.scenario!r} with detector {args.method!r} "
          f"in the loop …", flush=True)
    res, paths = run_scenario(args.scenario, args.out, args.method)
    for line in summary_lines(res.summary):
        print(line)
    for name, p in paths.items():
        print(f"{name + ':':13s} {p}")
    return 0
