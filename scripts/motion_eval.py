"""Pixel-level precision/recall of detection methods on the labelled real clips (docs/motion.md).

    .venv/bin/python scripts/motion_eval.py [--methods rule:lab-thesis visible visible-plus]
        [--data ../shared/data/visible-fire-video] [--warp] [--clips NAME ...]
        [--config FILE.toml] [--limit N] [--pan PX]

Scores every frame's final mask against ``masks/NNNN.png`` (> 127 = fire), summing TP/FP/FN over
the clip. ``--warp`` first warps each clip with the known moving homography of
:func:`firesight.warp.warp_clip` (pan + zoom + shake), masks warped with it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from firesight.config import Config, load_config
from firesight.methods.registry import make_detector
from firesight.types import Frame


def load_clip(folder: Path, limit: int | None = None):
    frames = sorted((folder / "frames").glob("*.jpg"))[:limit]
    imgs, masks = [], []
    for f in frames:
        mpath = folder / "masks" / (f.stem + ".png")
        if not mpath.exists():
            continue
        imgs.append(cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB))
        masks.append(cv2.imread(str(mpath), cv2.IMREAD_GRAYSCALE) > 127)
    return imgs, masks


def score(method: str, imgs, masks, name: str, config: Config | None = None
          ) -> tuple[int, int, int]:
    det = make_detector(method, config)
    tp = fp = fn = 0
    for k, (img, gt) in enumerate(zip(imgs, masks, strict=True)):
        res = det.process(Frame(img, k, k / 15.0, f"{k:04d}", name))
        pred = res.mask
        tp += int((pred & gt).sum())
        fp += int((pred & ~gt).sum())
        fn += int((~pred & gt).sum())
    return tp, fp, fn


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--methods", nargs="+", default=["rule:lab-thesis", "visible", "visible-plus"])
    ap.add_argument("--data", default="../shared/data/visible-fire-video")
    ap.add_argument("--clips", nargs="*", default=None)
    ap.add_argument("--warp", action="store_true", help="warp each clip by a moving homography")
    ap.add_argument("--pan", type=float, default=1.5,
                    help="with --warp: peak pan speed, px/frame (default 1.5)")
    ap.add_argument("--limit", type=int, default=None, help="first N frames of each clip")
    ap.add_argument("--config", default=None, help="a firesight TOML config for every method")
    args = ap.parse_args(argv)
    config = load_config(args.config)
    root = Path(args.data)
    clips = sorted(p for p in root.iterdir() if (p / "frames").is_dir())
    if args.clips:
        clips = [c for c in clips if c.name in args.clips]
    totals = {m: [0, 0, 0] for m in args.methods}
    precision: dict[str, list[float]] = {m: [] for m in args.methods}
    print("| clip | " + " | ".join(f"{m} P / R" for m in args.methods) + " |")
    print("|---|" + "---|" * len(args.methods))
    for clip in clips:
        imgs, masks = load_clip(clip, args.limit)
        if args.warp:
            from firesight.warp import warp_clip

            w = warp_clip(np.stack(imgs), np.stack(masks), seed=0, pan_px=args.pan)
            imgs, masks = list(w.frames), list(w.masks)
        cells = []
        for m in args.methods:
            tp, fp, fn = score(m, imgs, masks, clip.name, config)
            for i, x in enumerate((tp, fp, fn)):
                totals[m][i] += x
            p = tp / max(tp + fp, 1)
            r = tp / max(tp + fn, 1)
            precision[m].append(p)
            cells.append(f"{p:.3f} / {r:.3f}")
        print(f"| {clip.name} | " + " | ".join(cells) + " |", flush=True)
    cells = []
    for m in args.methods:
        tp, fp, fn = totals[m]
        p, r = tp / max(tp + fp, 1), tp / max(tp + fn, 1)
        f1 = 2 * p * r / max(p + r, 1e-12)
        cells.append(f"{p:.3f} / {r:.3f} (F1 {f1:.3f})")
    print("| **all** | " + " | ".join(cells) + " |")
    base = args.methods[0]
    bt = totals[base]
    base_recall = bt[0] / max(bt[0] + bt[2], 1)
    cells = []
    for m in args.methods:
        better = sum(p > q for p, q in zip(precision[m], precision[base], strict=True))
        tp, fp, fn = totals[m]
        ratio = tp / max(tp + fn, 1) / max(base_recall, 1e-12)
        fp_ratio = fp / max(bt[1], 1)
        cells.append(f"{better}/{len(clips)} clips more precise, recall ×{ratio:.2f}, "
                     f"false-positive pixels ×{fp_ratio:.2f}")
    print(f"| vs {base} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
