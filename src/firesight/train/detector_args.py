"""Arguments of ``firesight train detector`` (torch-free, so ``firesight --help`` stays light)."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_arguments", "DEFAULT_VALIDATION", "DEFAULT_SYNTHETIC", "DEFAULT_SPLIT_EVENTS",
           "at_least_one"]

DEFAULT_VALIDATION = [
    "visible-fire-video/visifire-04-forest1",
    "visible-fire-video/visifire-11-fire1",
    "visible-fire-boxes/furg-house6",
    "image-labels/forest250",
    "image-labels/cair:events-1",
    "smoke-masks/smokeseg-fosp",
]
"""Sources held out for validation (threshold choice, calibration, per-source scores): whole
sources, except ``image-labels/cair`` — independent web photos, each its own "event" — whose
other half (``:events-2``, every second photo in name order) trains, so the network learns the
indoor lamps, red rooms and sunsets it otherwise never sees (docs/learned.md, "Look-alikes in
training").

With ``--split-events smoke-masks/smokeseg-fosp`` and ``smoke-masks/smokeseg-fosp:events-1``
here instead of the whole set, half of the real smoke-mask set's fires train and the other half
validate (tried, not the default: docs/learned.md)."""
DEFAULT_SPLIT_EVENTS: list[str] = ["image-labels/cair"]
"""Sources split into two parts by recording event (a fire and its camera views stay on one
side): ``<name>:events-1`` and ``<name>:events-2``."""
DEFAULT_SYNTHETIC = ["*synthetic*"]
"""Sources used for pre-training only (first part of the steps; never scored)."""


def at_least_one(text: str) -> int:
    """An integer ≥ 1 (argparse refuses anything else with a clear message)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be ≥ 1, got {v}")
    return v


def scale_range(text: str) -> tuple[float, float]:
    """``LO,HI`` with 0 < LO ≤ HI (argparse refuses anything else with a clear message)."""
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO,HI (two numbers), got {text!r}") from None
    if not 0 < lo <= hi:
        raise argparse.ArgumentTypeError(f"need 0 < LO ≤ HI, got {text!r}")
    return lo, hi


def fill_share(text: str) -> float:
    """A number in (0, 1]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"must be in (0, 1], got {v}")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", type=Path, help="labelled data folder (e.g. ../shared/data), read in "
                   "the layouts of docs/evaluation.md")
    p.add_argument("--out", type=Path, required=True,
                   help="output folder: the model file (--name), model_card.json, model_card.md")
    p.add_argument("--steps", type=int, default=4500, help="optimiser steps (default 4500)")
    p.add_argument("--batch", type=int, default=12, help="crops per step (default 12)")
    p.add_argument("--crop", type=int, default=192, help="training crop size, px (default 192)")
    p.add_argument("--lr", type=float, default=3e-3, help="peak learning rate (default 3e-3)")
    p.add_argument("--width", type=float, default=1.0,
                   help="channel width multiplier (default 1.0: 0.12 M parameters a network; "
                   "1.5 = 0.26 M, the single network shipped before the ensemble — "
                   "docs/learned.md)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--threads", type=int, default=1,
                   help="PyTorch threads (default 1; the result depends on it)")
    p.add_argument("--max-side", type=int, default=384,
                   help="training images are stored with long side ≤ this (default 384)")
    p.add_argument("--frame-step", type=int, default=2,
                   help="use every N-th video frame for training (default 2)")
    p.add_argument("--val", default=",".join(DEFAULT_VALIDATION),
                   help="comma-separated fnmatch patterns of whole sources held out for "
                   "validation (default: the protocol of docs/learned.md); '' = none")
    p.add_argument("--split-events", default=",".join(DEFAULT_SPLIT_EVENTS),
                   help="patterns of sources split in two by recording event, named "
                   "<source>:events-1 / :events-2 for --val (default image-labels/cair; '' = "
                   "none)")
    p.add_argument("--synthetic", default=",".join(DEFAULT_SYNTHETIC),
                   help="patterns of pre-training-only sources (default '*synthetic*')")
    p.add_argument("--exclude", default="", help="patterns of sources not to use at all")
    p.add_argument("--mine-fraction", type=float, default=0.5,
                   help="share of draws from a source with flame-free items that pick among "
                   "them by hardness (hard-negative mining; default 0.5, 0 = off)")
    p.add_argument("--positive-crops", type=float, default=0.0,
                   help="share of crops of items with positives placed so that they contain a "
                   "positive pixel (default 0 = random windows)")
    p.add_argument("--positive-crops-max-share", type=float, default=1.0,
                   help="with --positive-crops, only classes whose positives cover at most this "
                   "share of the item are centred on (default 1: any)")
    p.add_argument("--scale-range", type=scale_range, default=(0.5, 1.5), metavar="LO,HI",
                   help="random scale of an item before cropping (default 0.5,1.5)")
    p.add_argument("--min-fill", type=fill_share, default=0.75, metavar="F",
                   help="a scaled item whose long side is below F × --crop is scaled to 0.9 × "
                   "--crop instead (default 0.75; lower lets --scale-range shrink flames to "
                   "distant sizes, the crop padded and its padding ignored)")
    p.add_argument("--source-draw", choices=("uniform", "sqrt"), default="uniform",
                   help="how a source is drawn within its group: uniformly, or ∝ √(its items) "
                   "(default uniform)")
    p.add_argument("--refit", action=argparse.BooleanOptionalAction, default=False,
                   help="also train the same recipe on all sources, validation sources "
                   "included, and ship that network with the validation network's thresholds "
                   "(default off: measured, the transferred thresholds do not fit the refit "
                   "network — docs/learned.md)")
    p.add_argument("--ensemble", type=at_least_one, default=2,
                   help="train this many networks of the recipe (seeds --seed, --seed + 1, …) "
                   "and ship the mean of their logits as one model file, calibrated and "
                   "thresholded as a whole (default 2 — docs/learned.md, \"Two seeds as one "
                   "model\"; 1 = a single network)")
    p.add_argument("--jobs", type=at_least_one, default=2,
                   help="train the networks of --ensemble / --refit in this many processes side "
                   "by side (default 2; the weights do not depend on it)")
    p.add_argument("--max-fpr", type=float, default=1.0,
                   help="largest image-level false-positive rate on the validation negatives a "
                   "threshold may have (default 1: no limit; the threshold with the best pixel "
                   "F1 + TPR − FPR is chosen among those within it)")
    p.add_argument("--group-weights", default="",
                   help="comma-separated group=weight pairs overriding the sampling weights of "
                   "the source groups video-masks, web-masks, boxes, image-level, smoke "
                   "(default: the recipe's 0.20/0.22/0.18/0.25/0.15)")
    p.add_argument("--name", default="fire_smoke.onnx", help="model file name")
