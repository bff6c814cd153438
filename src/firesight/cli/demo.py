"""``firesight demo``: the built-in default job, needing no data from outside the repository.

Renders a short synthetic clip (a flickering fire over a textured forest floor, with a static
red-brown distractor), runs the ``colour`` detector on it and writes the usual outputs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import Config
from ..detect.methods import make_detector
from ..io.sinks import JsonlSink, MaskSink, VideoSink, write_png
from ..io.sources import FolderSource
from ..run import run_detection
from ..synth import render_clip

__all__ = ["register", "demo"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the built-in demo (no external data needed)")
    p.add_argument("--out", type=Path, default=Path("demo-output"),
                   help="output folder (default: demo-output/)")
    p.add_argument("--method", default="colour", help="detection method (default: colour)")
    p.set_defaults(func=demo)


def demo(args: argparse.Namespace) -> int:
    out: Path = args.out
    frames_dir = out / "input" / "frames"
    masks_dir = out / "input" / "masks"
    frames_dir.mkdir(parents=True, exist_ok=True)
    masks_dir.mkdir(parents=True, exist_ok=True)
    clip = render_clip(n_frames=60)
    for k, (img, gt) in enumerate(zip(clip.frames, clip.masks, strict=True)):
        write_png(frames_dir / f"{k + 1:04d}.png", img)
        write_png(masks_dir / f"{k + 1:04d}.png", gt.astype("uint8") * 255)
    source = FolderSource(frames_dir, fps=clip.fps)
    detector = make_detector(args.method, Config())
    sinks = [JsonlSink(out / "detections.jsonl"), MaskSink(out / "masks"),
             VideoSink(out / "annotated.mp4", fps=clip.fps)]
    summary = run_detection(source, detector, sinks, progress=False)
    import numpy as np

    from ..io.sources import read_image

    tp = fp = fn = 0
    for k, gt in enumerate(clip.masks):
        pred = read_image(out / "masks" / f"{k + 1:04d}.png")[..., 0] > 127
        tp += int((pred & gt).sum())
        fp += int((pred & ~gt).sum())
        fn += int((~pred & gt).sum())
    prec = tp / (tp + fp) if tp + fp else 0.0
    rec = tp / (tp + fn) if tp + fn else 0.0
    print(summary.line())
    print(f"pixel precision {prec:.3f}, recall {rec:.3f} against the clip's exact masks "
          f"({int(np.sum(clip.masks))} fire pixels)")
    print(f"input clip:   {frames_dir}/ (+ ground truth in {masks_dir}/)")
    print(f"detections:   {out / 'detections.jsonl'}")
    print(f"masks:        {out / 'masks'}/")
    print(f"video:        {out / 'annotated.mp4'}")
    return 0
