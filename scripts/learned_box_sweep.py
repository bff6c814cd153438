"""Sweep the box settings of a learned method's tail over box-labelled data: threshold, merge gap
and minimum area (both relative to the frame), scored as ``firesight eval`` scores boxes.

    .venv/bin/python scripts/learned_box_sweep.py \\
        ../shared/data/visible-fire-boxes/roboflow-fire8 --kind smoke \\
        --gaps 0.13,0.2,0.33,0.5 --areas 0,0.0005,0.001,0.002,0.004

The network runs once per image as the method runs it on a still (the shipped model unless
``--model``; with the preset's second scale on stills, ``[learned] still_second_side``). Every
setting then goes through the method's own tail (:class:`~firesight.pipeline.detector.MaskTracker`
with the ``learned`` preset's opening and ``[blobs]`` values, each image a fresh track, as still
photos are) and :func:`~firesight.eval.metrics.match_boxes`. One line per setting: box hit rate
and false boxes per image per source, and the same pooled. The `learned` preset's smoke grouping
(docs/learned.md, "Smoke boxes") was chosen with this sweep on roboflow-fire8: the largest hit
rate with at most 0.3 false boxes per image.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from firesight.config import Config
from firesight.config.presets import apply_preset
from firesight.eval.datasets import open_dataset
from firesight.eval.datasets.base import Sample
from firesight.eval.metrics import match_boxes
from firesight.learned.runtime import SegmentationModel
from firesight.methods.learned import NetworkPass
from firesight.pipeline.detector import MaskTracker, Stopwatch
from firesight.types import Frame


def floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v.strip()]


def box_samples(folders: list[Path], kind: str, step: int = 1) -> Iterator[tuple[str, Sample]]:
    """``(dataset, sample)`` of every ``step``-th image with ``kind`` box labels in ``folders``
    (the images the sweep scores)."""
    for folder in folders:
        for clip in open_dataset(folder).clips:
            if clip.target != kind:
                continue
            k = 0
            for s in clip.samples("visible"):
                if s.label is None or s.label.boxes is None:
                    continue
                k += 1
                if (k - 1) % step == 0:
                    yield clip.dataset, s


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", nargs="+", type=Path, help="box-labelled dataset folders")
    ap.add_argument("--kind", choices=("fire", "smoke"), default="smoke")
    ap.add_argument("--model", type=Path, default=None, help="ONNX model (default: shipped)")
    ap.add_argument("--thresholds", type=floats, default=[-1.0],
                    help="calibrated probabilities; -1 = the model file's (default)")
    ap.add_argument("--gaps", type=floats, default=[0.0],
                    help="merge gap fractions of the frame's long side")
    ap.add_argument("--areas", type=floats, default=[0.0],
                    help="minimum area fractions of the frame")
    ap.add_argument("--step", type=int, default=1, help="every STEP-th labelled image (default 1)")
    args = ap.parse_args(argv)

    model = SegmentationModel(args.model)
    config = apply_preset(Config(), "learned")
    lc = config.learned
    network = NetworkPass(model, (args.kind,), second_side=lc.network_second_side,
                          second_combine=lc.network_second_combine,
                          still_second_side=lc.still_second_side)
    maps: dict[str, list[tuple[np.ndarray, np.ndarray, tuple]]] = {}
    for dataset, s in box_samples(args.data, args.kind, args.step):
        p = network.run(s.image, True, lc.upscale_below).maps[args.kind]  # a still
        maps.setdefault(dataset, []).append((s.image, p, s.label.boxes))
    if not maps:
        print(f"no {args.kind} box labels in {', '.join(map(str, args.data))}", file=sys.stderr)
        return 2
    print(f"{sum(len(v) for v in maps.values())} images: "
          + ", ".join(f"{k} {len(v)}" for k, v in maps.items()))
    for t, gap, area in itertools.product(args.thresholds, args.gaps, args.areas):
        thr = model.info.thresholds[args.kind] if t < 0 else t
        tail = MaskTracker(config, args.kind, merge_gap_fraction=gap, min_area_fraction=area)
        tallies = {}  # source -> (labelled boxes, hit, false boxes, images)
        for source, items in maps.items():
            bms = []
            for img, p, boxes in items:
                tail.reset()
                r = tail(Frame(img, 0, 0.0, "0"), p >= thr, Stopwatch(), score=p)
                bms.append(match_boxes([d.bbox for d in r.detections], boxes))
            tallies[source] = (sum(b.labels for b in bms), sum(b.hits for b in bms),
                               sum(b.false_boxes for b in bms), len(bms))
        tallies["pooled"] = tuple(sum(col) for col in zip(*tallies.values(), strict=True))
        print(f"t={thr:.2f} gap={gap:g} area={area:g} | " + " | ".join(
            f"{src} {hit / max(lab, 1):.3f} ({false / n:.2f})"
            for src, (lab, hit, false, n) in tallies.items()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
