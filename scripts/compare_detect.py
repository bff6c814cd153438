"""Prove a refactor left detection unchanged: run ``firesight detect`` on real inputs, then
compare two such runs byte for byte (``detections.jsonl``) and pixel for pixel (saved masks).

    .venv/bin/python scripts/compare_detect.py run OUT [--methods ir-learned,ir-plus]
                                               [--data ../shared/data] [--firesight BIN]
    .venv/bin/python scripts/compare_detect.py diff BASE NEW

``run`` writes ``OUT/<method>/<input>/`` (``detections.jsonl`` + ``masks/``) for each method on
each input: the four FLAME-T site folders (``thermal-boxes/flame-t-point-{a,b,c,d}/images``, all
cameras in one stream, as ``firesight detect`` reads a folder) and the airborne FLIR clip
(``thermal-video/airborne-flir-fire.mp4``). Run it once on the old code and once on the new (from
two checkouts, or before and after the change). ``diff`` compares every ``detections.jsonl`` line
exactly and every mask PNG pixel for pixel; exit 0 when all are identical, 1 with one line per
difference (first 20 per input), 2 when an input is missing from either run.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

SITES = ("flame-t-point-a", "flame-t-point-b", "flame-t-point-c", "flame-t-point-d")
VIDEO = "thermal-video/airborne-flir-fire.mp4"


def inputs(data: Path) -> dict[str, Path]:
    out = {s: data / "thermal-boxes" / s / "images" for s in SITES}
    out["airborne-flir"] = data / VIDEO
    return out


def run(out: Path, methods: list[str], data: Path, firesight: str) -> int:
    for method in methods:
        for name, src in inputs(data).items():
            if not src.exists():
                print(f"missing input {src}", file=sys.stderr)
                return 2
            dest = out / method / name
            cmd = [firesight, "detect", str(src), "--method", method, "--out", str(dest),
                   "--no-video", "--save-masks", "--no-progress"]
            print(" ".join(cmd), flush=True)
            subprocess.run(cmd, check=True)
    return 0


def diff(base: Path, new: Path) -> int:
    runs = sorted(p.parent.relative_to(base) for p in base.glob("*/*/detections.jsonl"))
    if not runs:
        print(f"no runs under {base}", file=sys.stderr)
        return 2
    bad = 0
    for rel in runs:
        a, b = base / rel, new / rel
        if not (b / "detections.jsonl").is_file():
            print(f"{rel}: missing in {new}", file=sys.stderr)
            return 2
        la = (a / "detections.jsonl").read_text().splitlines()
        lb = (b / "detections.jsonl").read_text().splitlines()
        msgs = []
        if len(la) != len(lb):
            msgs.append(f"{len(la)} vs {len(lb)} lines")
        msgs += [f"line {i + 1} differs:\n  - {x}\n  + {y}"
                 for i, (x, y) in enumerate(zip(la, lb, strict=False)) if x != y]
        ma = sorted(p.name for p in (a / "masks").glob("*.png"))
        mb = sorted(p.name for p in (b / "masks").glob("*.png"))
        if ma != mb:
            msgs.append(f"mask files differ: {len(ma)} vs {len(mb)}")
        for name in sorted(set(ma) & set(mb)):
            ia = cv2.imread(str(a / "masks" / name), cv2.IMREAD_UNCHANGED)
            ib = cv2.imread(str(b / "masks" / name), cv2.IMREAD_UNCHANGED)
            if ia.shape != ib.shape or not np.array_equal(ia, ib):
                n = -1 if ia.shape != ib.shape else int((ia != ib).sum())
                msgs.append(f"mask {name}: {n} pixels differ")
        status = "identical" if not msgs else f"{len(msgs)} differences"
        print(f"{rel}: {len(la)} frames, {len(ma)} masks — {status}")
        for m in msgs[:20]:
            print("  " + m)
        bad += bool(msgs)
    print("ALL IDENTICAL" if not bad else f"{bad} of {len(runs)} runs differ")
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run firesight detect on every input")
    r.add_argument("out", type=Path)
    r.add_argument("--methods", default="ir-learned,ir-plus")
    r.add_argument("--data", type=Path, default=Path("../shared/data"))
    r.add_argument("--firesight", default=".venv/bin/firesight")
    d = sub.add_parser("diff", help="compare two runs")
    d.add_argument("base", type=Path)
    d.add_argument("new", type=Path)
    args = ap.parse_args(argv)
    if args.cmd == "run":
        return run(args.out, args.methods.split(","), args.data, args.firesight)
    return diff(args.base, args.new)


if __name__ == "__main__":
    sys.exit(main())
