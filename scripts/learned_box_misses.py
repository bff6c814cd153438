"""Where a learned method loses the labelled boxes it misses: the stage each missed box was lost
at, per source, scored as ``firesight eval`` scores boxes.

    .venv/bin/python scripts/learned_box_misses.py \\
        ../shared/data/visible-fire-boxes/roboflow-fire8 ../shared/data/fire-smoke-masks/yomvol-web

Every image goes through the method (``--method``, default ``learned`` with its preset and
``--config`` on top) as the harness runs it: stills from a fresh detector, a sequential clip in
order. Each labelled box of the target kind is then *hit* (:func:`~firesight.eval.metrics.
match_boxes`: IoU ≥ 0.1 or a detection's centre inside) or put in the first of these that holds:

- ``mask in box, not hit``: the method's final mask has pixels in the box but no detection hits
  it (merged into a larger detection, or a detection much larger than the box);
- ``verified, no detection``: the verifier kept pixels in the box that left the mask later
  (a piece below ``[blobs] min_area``);
- ``declined by the verifier``: opened candidate pixels in the box, none verified;
- ``opened away``: candidate pixels (p ≥ the candidate threshold) in the box, none after the
  opening;
- ``network p in [a, b)``: no candidate pixel; the box's largest network probability lies in
  that band (below the candidate threshold: what only a better network finds).

Without a verifier the two verifier lines stay empty. A box is scored on the frame's pixels it
covers. ``--step N`` takes every N-th image (on a sequential clip that changes what the hold in
time sees: use 1 there).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from firesight.config import Config
from firesight.config.loader import load_config
from firesight.eval.datasets import open_dataset
from firesight.eval.metrics import hit_matrix
from firesight.methods.registry import make_detector
from firesight.types import Frame

BANDS = (0.15, 0.05, 0.0)
"""Lower edges of the network-probability bands of boxes without a candidate pixel."""


def bands(threshold: float) -> list[tuple[float, str]]:
    """``(lower edge, line)`` of each network-probability band below ``threshold``, highest
    first."""
    edges = (threshold, *BANDS)
    return [(lo, f"network p in [{lo:g}, {hi:g})") for hi, lo in zip(edges, edges[1:],
                                                                       strict=False)]


def categories(threshold: float) -> list[str]:
    """The lines of the table, in order (``threshold``: the method's candidate threshold)."""
    return ["hit", "mask in box, not hit", "verified, no detection",
            "declined by the verifier", "opened away", *(b for _, b in bands(threshold))]


def classify(result, boxes, kind: str, threshold: float) -> list[str]:
    """The category of each labelled box of one frame's ``result`` (module docstring)."""
    dets = [d.bbox for d in result.detections if d.kind == kind]
    hit = hit_matrix(dets, list(boxes), 0.1, "iou-or-centre").any(axis=0)
    band = bands(threshold)
    st = result.stages
    p = st.get("score")
    cand, opened, verified = st.get(kind), st.get("opening"), st.get(f"{kind}/verified")
    h, w = result.mask.shape
    out = []
    for j, (x, y, bw, bh) in enumerate(boxes):
        sl = (slice(max(0, int(y)), min(h, int(np.ceil(y + bh)))),
              slice(max(0, int(x)), min(w, int(np.ceil(x + bw)))))
        if hit[j]:
            out.append("hit")
        elif result.mask[sl].any():
            out.append("mask in box, not hit")
        elif verified is not None and verified[sl].any():
            out.append("verified, no detection")
        elif verified is not None and opened is not None and opened[sl].any():
            out.append("declined by the verifier")
        elif cand is not None and cand[sl].any():
            out.append("opened away")
        else:
            pm = float(p[sl].max()) if p is not None and p[sl].size else 0.0
            out.append(next(line for lo, line in band if pm >= lo))
    return out


def run(folder: Path, method: str, config: Config, kind: str, step: int
        ) -> tuple[Counter, dict[str, list[float]], float]:
    """Counts and box areas per category over the clips of ``folder`` with target ``kind``."""
    det = make_detector(method, config)
    threshold = float(det.thresholds[kind])  # type: ignore[attr-defined]
    counts: Counter = Counter()
    areas: dict[str, list[float]] = defaultdict(list)
    for clip in open_dataset(folder).clips:
        if clip.target != kind:
            continue
        det.reset()
        for i, s in enumerate(clip.samples("visible")):
            if i % step:
                continue
            if not clip.sequential:
                det.reset()
            r = det.process(Frame(s.image, s.index, s.t, s.name, clip.name, s.ir))
            lab = s.label
            if lab is None or not lab.boxes:
                continue
            for box, c in zip(lab.boxes, classify(r, lab.boxes, kind, threshold), strict=True):
                counts[c] += 1
                areas[c].append(float(box[2] * box[3]))
    return counts, areas, threshold


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", type=Path, help="box-labelled data folders")
    ap.add_argument("--method", default="learned", help="a learned method (default learned)")
    ap.add_argument("--config", type=Path, default=None, help="a firesight TOML file")
    ap.add_argument("--kind", default="fire", choices=("fire", "smoke"))
    ap.add_argument("--step", type=int, default=1, help="every N-th image (default 1)")
    a = ap.parse_args(argv)
    if a.step < 1:
        ap.error("--step must be ≥ 1")
    config = load_config(a.config) if a.config else Config()
    for folder in a.folders:
        counts, areas, threshold = run(folder, a.method, config, a.kind, a.step)
        total = sum(counts.values())
        print(f"## {folder} ({a.method}, {a.kind}: {total} labelled boxes, candidates at "
              f"p ≥ {threshold:g})\n")
        print("| box | boxes | share | median box area (px) |\n|---|---|---|---|")
        for c in categories(threshold):
            k = counts.get(c, 0)
            med = f"{np.median(areas[c]):.0f}" if k else "–"
            print(f"| {c} | {k} | {k / total if total else 0:.3f} | {med} |")
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
