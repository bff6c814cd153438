"""Arguments of ``firesight train plume``: the distant-smoke-plume network of methods
``learned-plume`` / ``learned-fire-plume`` (torch-free, like ``detector_args``).

The same trainer as ``firesight train detector`` (the same network, losses, sampler, export and
card) with another recipe — the defaults of :data:`RECIPE` — for faint, distant wildfire plumes
seen from mountain tops and the air: the real smoke-mask set of such plumes
(``smoke-masks/smokeseg-fosp``) is split by fire, one half trains and the other validates; the
other smoke sets of that kind (``smoke-polygons/fesb``) and flame-free landscape photos
(``image-labels/forest250-train``: what is *not* smoke) train; the synthetic plumes pre-train;
web and CCTV photos (close, dense urban smoke) and the fire-only sources are left out; crops
are centred on small positives; images are kept at 512 px. The shipped network is a *refit*:
the same recipe and seed on all of it, both halves of the plume set included, with the
thresholds the validation network chose on the held-out half (docs/learned.md, "A network for
distant plumes").
"""

from __future__ import annotations

import argparse
import re

from . import detector_args

__all__ = ["add_arguments", "run", "RECIPE", "SUMMARY"]

RECIPE: dict[str, object] = {
    "name": "plume.onnx",
    "width": 2.0,
    "ensemble": 1,
    "steps": 3000,
    "max_side": 512,
    "positive_crops": 0.5,
    "positive_crops_max_share": 0.05,
    "source_draw": "sqrt",
    "split_events": "smoke-masks/smokeseg-fosp",
    "val": "smoke-masks/smokeseg-fosp:events-1,image-labels/forest250",
    "exclude": "visible-fire-video/*,visible-fire-boxes/*,image-labels/cair,"
               "fire-smoke-masks/*",
    "group_weights": "video-masks=0,web-masks=0,boxes=0,smoke=0.6,image-level=0.4",
    "refit": True,
}
"""Defaults of this task that differ from ``firesight train detector``."""

SUMMARY = ("Distant-smoke-plume segmentation network (the depthwise-separable encoder–decoder "
           "of `learned`, trained for faint wildfire plumes; its smoke channel is used) for "
           "firesight methods `learned-plume` / `learned-fire-plume`.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    detector_args.add_arguments(p)
    p.set_defaults(**RECIPE)
    for action in p._actions:  # the help states this task's defaults, not the detector's
        if action.dest in RECIPE and action.help:
            shown = RECIPE[action.dest]
            text = re.sub(r"\(default[^()]*(\([^()]*\)[^()]*)*\)", f"(default {shown})",
                          action.help)
            action.help = text if text != action.help else f"{action.help} (default {shown})"


def run(args: argparse.Namespace) -> int:
    from .detector import train_detector

    train_detector(args, summary=SUMMARY, task="plume")
    return 0
