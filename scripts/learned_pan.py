"""A learned method on real clips as filmed and warped with a known camera pan: frames found,
pixel F1 and fire-free frames flagged, for several ``[learned]`` settings side by side.

    .venv/bin/python scripts/learned_pan.py ../shared/data/visible-fire-video \\
        --clips visifire-11-fire1,visifire-06-forest3 --pans 0,6,12 \\
        --settings 'off={"fire_verifier_hold_follow": false}' \\
        --settings 'follow={"fire_verifier_hold_follow": true}'

Each clip's labelled frames are run in order (as ``firesight eval`` runs a clip), after warping
them and their masks with :func:`firesight.warp.warp_clip` (seed 0, peak pan ``P`` px/frame,
with its zoom and shake) for every ``P`` > 0; ``0`` runs the clip as filmed. Per clip, pan and
setting it prints the share of fire frames with a detection (*found*), the share whose final
mask touches the labelled fire (*hit*), the pixel F1 over the clip, the fire-free frames with
a detection, the frames from the first fire frame to the first alarm (–: none) and the fire-free
frames with the alarm raised.
``--settings NAME=JSON`` (repeatable) lays a ``[learned]`` table over the method's preset
(default: the preset alone); a key whose value is an object is a section of its own, e.g.
``'track={"tracker": {"follow_camera": true}}'``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np

from firesight.config import config_from_dict
from firesight.errors import FiresightError
from firesight.eval import metrics as M
from firesight.eval.protocols._common import fmt
from firesight.eval.protocols.motion import FPS, labelled_clips, load_clip
from firesight.methods.registry import make_detector
from firesight.types import Frame
from firesight.warp import warp_clip


class ClipScore(NamedTuple):
    found: float
    hit: float
    f1: float | None  # pixel F1 over the clip (None: no fire labelled, none detected)
    flagged: int
    fire_free: int
    first_alarm: int | None  # frames from the first fire frame to the first alarm at or after it
    alarmed_free: int  # fire-free frames with the alarm raised


def score_clip(method: str, settings: dict, imgs: list[np.ndarray], masks: list[np.ndarray],
               name: str) -> ClipScore:
    """Run ``method`` with ``[learned]`` ``settings`` over one clip's frames in order."""
    det = make_detector(method, config_from_dict(as_config(settings)) if settings else None)
    fire = found = hit = flagged = free = alarmed_free = 0
    counts = M.Counts()
    labels, alarms = [], []
    for k, (img, gt) in enumerate(zip(imgs, masks, strict=True)):
        r = det.process(Frame(img, k, k / FPS, f"{k:04d}", name))
        labels.append(bool(gt.any()))
        alarms.append(r.alarm)
        counts = counts + M.pixel_counts(r.mask, gt)
        if labels[-1]:
            fire += 1
            found += bool(r.detections)
            hit += bool((r.mask & gt).any())
        else:
            free += 1
            flagged += bool(r.detections)
            alarmed_free += bool(r.alarm)
    return ClipScore(found / max(fire, 1), hit / max(fire, 1), M.f1_score(counts), flagged, free,
                     M.frames_to_first_alarm(labels, alarms), alarmed_free)


def as_config(settings: dict) -> dict:
    """``--settings``'s JSON as a config table: objects are sections, the rest ``[learned]``."""
    out = {k: v for k, v in settings.items() if isinstance(v, dict)}
    learned = {k: v for k, v in settings.items() if not isinstance(v, dict)}
    if learned:
        out["learned"] = {**out.get("learned", {}), **learned}
    return out


def _settings(text: str) -> tuple[str, dict]:
    name, sep, js = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=JSON, got {text!r}")
    try:
        value = json.loads(js)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"{name}: not JSON ({exc})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"{name}: expected a JSON object")
    return name, value


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("data", type=Path, help="a folder of frame/mask clips (visible-fire-video)")
    p.add_argument("--clips", default="", help="comma-separated clip names (default: all)")
    p.add_argument("--pans", default="0,6,12",
                   help="comma-separated peak pans, px/frame; 0 = as filmed (default 0,6,12)")
    p.add_argument("--method", default="learned")
    p.add_argument("--settings", type=_settings, action="append", default=None,
                   metavar="NAME=JSON", help="a [learned] table laid over the preset")
    args = p.parse_args(argv)
    settings = args.settings or [("preset", {})]
    pans = [float(v) for v in args.pans.split(",") if v]
    try:
        clips = labelled_clips(args.data, [c for c in args.clips.split(",") if c] or None)
    except FiresightError as exc:
        print(f"learned_pan: {exc}", file=sys.stderr)
        return 2
    if not clips:
        print(f"no labelled frame/mask clips under {args.data}", file=sys.stderr)
        return 2
    print("| clip | pan px/frame | setting | found | hit | pixel F1 | fire-free flagged | "
          "first alarm | fire-free alarmed |")
    print("|---|---|---|---|---|---|---|---|---|")
    for clip in clips:
        imgs0, masks0 = load_clip(clip)
        for pan in pans:
            imgs, masks = imgs0, masks0
            if pan > 0:
                w = warp_clip(np.stack(imgs0), np.stack(masks0), seed=0, pan_px=pan)
                imgs, masks = list(w.frames), list(w.masks)
            for name, s in settings:
                c = score_clip(args.method, s, imgs, masks, clip.name)
                print(f"| {clip.name} | {pan:g} | {name} | {c.found:.3f} | {c.hit:.3f} | "
                      f"{fmt(c.f1)} | {c.flagged}/{c.fire_free} | "
                      f"{'–' if c.first_alarm is None else c.first_alarm} | "
                      f"{c.alarmed_free}/{c.fire_free} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
