"""``motion-clips``, ``motion-warp``, ``motion-pan``: pixel precision/recall of visible methods on
the labelled real clips, still and under known camera motion (``docs/notes/motion.md``).

Data: ``visible-fire-video/<clip>/`` (``frames/NNNN.jpg`` + ``masks/NNNN.png``, > 127 = fire),
read by :class:`~firesight.eval.datasets.FrameMaskClip`; the first ``--limit`` frames of each
clip, of which the labelled ones are run in order (``t = k / 15`` s). Every frame's final mask
is scored against its label, TP/FP/FN summed over the clip (:mod:`firesight.eval.metrics`).
``motion-warp`` first warps each clip with the known moving homography of
:func:`firesight.warp.warp_clip` (pan + zoom + shake, seed 0; masks warped with it) at a peak
pan of 1.5 px/frame, ``motion-pan`` at 6 px/frame (``--pan`` changes either).

Prints a Markdown table: per clip ``P / R`` of each method, the pooled ``P / R (F1)``, and each
method against the first: on how many clips it is more precise, its recall and false-positive
pixels as multiples of the first method's (``–`` where undefined).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ...config import Config, load_config
from ...methods.registry import make_detector
from ...types import Frame
from .. import metrics as M
from ..datasets import FrameMaskClip, open_dataset
from . import Protocol
from ._common import default_data, fmt

__all__ = ["load_clip", "score", "labelled_clips", "MOTION_CLIPS", "MOTION_WARP", "MOTION_PAN"]

FPS = 15.0
"""Frame rate the clips are run at (``Frame.t = k / FPS``)."""


def labelled_clips(root: Path, names: list[str] | None = None) -> list[FrameMaskClip]:
    """The ``frame-masks`` clips under ``root`` (only those in ``names`` when given)."""
    clips = [c for c in open_dataset(root).clips if isinstance(c, FrameMaskClip)]
    return [c for c in clips if not names or c.name in names]


def load_clip(clip: FrameMaskClip, limit: int | None = None
              ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Images and bool masks of the labelled frames among the clip's first ``limit``."""
    imgs, masks = [], []
    for k, s in enumerate(clip.samples("visible")):
        if limit is not None and k >= limit:
            break
        if s.label is not None and s.label.mask is not None:
            imgs.append(s.image)
            masks.append(s.label.mask)
    return imgs, masks


def score(method: str, imgs: list[np.ndarray], masks: list[np.ndarray], name: str,
          config: Config | None = None) -> M.Counts:
    """Pixel counts of ``method`` over a clip's frames, summed."""
    det = make_detector(method, config)
    total = M.Counts()
    for k, (img, gt) in enumerate(zip(imgs, masks, strict=True)):
        res = det.process(Frame(img, k, k / FPS, f"{k:04d}", name))
        total = total + M.pixel_counts(res.mask, gt)
    return total


def run(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    clips = labelled_clips(Path(args.data), args.clips)
    totals = {m: M.Counts() for m in args.methods}
    precision: dict[str, list[float | None]] = {m: [] for m in args.methods}
    print("| clip | " + " | ".join(f"{m} P / R" for m in args.methods) + " |")
    print("|---|" + "---|" * len(args.methods))
    for clip in clips:
        imgs, masks = load_clip(clip, args.limit)
        if args.warp:
            from ...warp import warp_clip

            w = warp_clip(np.stack(imgs), np.stack(masks), seed=0, pan_px=args.pan)
            imgs, masks = list(w.frames), list(w.masks)
        cells = []
        for m in args.methods:
            c = score(m, imgs, masks, clip.name, config)
            totals[m] = totals[m] + c
            precision[m].append(M.precision(c))
            cells.append(f"{fmt(M.precision(c))} / {fmt(M.recall(c))}")
        print(f"| {clip.name} | " + " | ".join(cells) + " |", flush=True)
    cells = [f"{fmt(M.precision(totals[m]))} / {fmt(M.recall(totals[m]))} "
             f"(F1 {fmt(M.f1_score(totals[m]))})" for m in args.methods]
    print("| **all** | " + " | ".join(cells) + " |")
    base = args.methods[0]
    bt = totals[base]
    cells = []
    for m in args.methods:
        better = sum(p is not None and q is not None and p > q
                     for p, q in zip(precision[m], precision[base], strict=True))
        rec, base_rec = M.recall(totals[m]), M.recall(bt)
        ratio = None if rec is None or base_rec is None else M.ratio(rec, base_rec)
        fp_ratio = M.ratio(totals[m].fp, bt.fp)
        cells.append(f"{better}/{len(clips)} clips more precise, recall ×{fmt(ratio, 2)}, "
                     f"false-positive pixels ×{fmt(fp_ratio, 2)}")
    print(f"| vs {base} | " + " | ".join(cells) + " |")
    return 0


def _arguments(warp: bool, pan: float):  # noqa: ANN202
    def add(p: argparse.ArgumentParser) -> None:
        p.add_argument("--methods", nargs="+",
                       default=["rule:lab-thesis", "visible", "visible-plus"])
        p.add_argument("--data", default=str(default_data() / "visible-fire-video"))
        p.add_argument("--clips", nargs="*", default=None, help="only these clips (names)")
        p.add_argument("--limit", type=int, default=None, help="first N frames of each clip")
        p.add_argument("--config", default=None,
                       help="a firesight TOML config for every method")
        if warp:
            p.add_argument("--pan", type=float, default=pan,
                           help=f"peak pan speed of the warp, px/frame (default {pan})")
        p.set_defaults(warp=warp, pan=pan)
    return add


MOTION_CLIPS = Protocol(
    "motion-clips",
    "visible-fire-video clips as filmed: pixel P/R per clip and pooled, vs the first method",
    _arguments(False, 0.0), run, __doc__ or "")
MOTION_WARP = Protocol(
    "motion-warp",
    "visible-fire-video clips warped by a known moving homography (pan 1.5 px/frame + zoom + "
    "shake): pixel P/R", _arguments(True, 1.5), run, __doc__ or "")
MOTION_PAN = Protocol(
    "motion-pan",
    "visible-fire-video clips warped with a fast pan (6 px/frame): pixel P/R",
    _arguments(True, 6.0), run, __doc__ or "")
