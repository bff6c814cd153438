"""``firesight train ir DATA --out MODEL.json``: train the ``ir-learned`` verifier.

DATA is the data root (``thermal-boxes/<site>/`` and optionally ``uav-rgb-thermal/<id>/`` below
it, used only with ``--triplets``). Collects the candidates of every site
(:func:`firesight.train.ir_verifier.collect`), validates leaving whole sites out (nested:
reported scores never see the held-out site, neither in the trees nor in the threshold), fits
the shipped model on all sites with the threshold from the leave-one-site-out out-of-fold
predictions, and writes the model (JSON), its model card (Markdown, next to it) and the
validation report (JSON). Needs scikit-learn at train time only (``pip install
'firesight[train-ir]'``); the model runs with NumPy.

Reproduce the shipped model:
``firesight train ir ../shared/data --out src/firesight/ir/models/ir_learned.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", type=Path, help="data root holding thermal-boxes/<site>/ (and "
                   "uav-rgb-thermal/<id>/)")
    p.add_argument("--out", required=True, type=Path, help="model file to write (.json); the "
                   "model card goes next to it (.md), the validation report to .report.json")
    p.add_argument("--sites", default="", help="comma-separated thermal-boxes site folder "
                   "names (default: every folder under thermal-boxes/)")
    p.add_argument("--triplets", action="store_true",
                   help="also train on the uav-rgb-thermal triplets with a thermal_mask.png "
                   "(off by default: they are the only 640×512 frames and all fire, which "
                   "teaches the trees that a large frame means fire)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the trees (default 0)")
    p.add_argument("--max-false", type=float, default=0.3,
                   help="false-box budget per frame on validation when choosing the threshold "
                   "(default 0.3)")
    p.add_argument("--max-frames", type=int, default=None,
                   help="at most this many frames per camera (quick runs, tests)")
    p.add_argument("--no-nested", action="store_true",
                   help="skip the nested per-site validation (faster; the card then has no "
                   "per-site scores)")


def run(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from .ir_card import write_card
    from .ir_verifier import collect, train

    root: Path = args.data
    boxes = root / "thermal-boxes"
    if not boxes.is_dir():
        raise InputError(str(root), "no thermal-boxes/ folder under the data root")
    names = [s for s in args.sites.split(",") if s] or sorted(
        p.name for p in boxes.iterdir() if (p / "images").is_dir())
    sites = [boxes / n for n in names]
    for s in sites:
        if not (s / "images").is_dir():
            raise InputError(str(s), "not a thermal-boxes site")
    trip_root = root / "uav-rgb-thermal"
    triplets = [] if not args.triplets or not trip_root.is_dir() else sorted(
        p for p in trip_root.iterdir() if (p / "thermal_mask.png").is_file())
    data = collect(sites, triplets, max_frames=args.max_frames)
    res = train(data, seed=args.seed, max_false=args.max_false, nested=not args.no_nested)
    cmd = (f"firesight train ir {root} --out {args.out} --seed {args.seed} "
           f"--max-false {args.max_false}"
           + (f" --sites {args.sites}" if args.sites else "")
           + (" --triplets" if args.triplets else "")
           + (f" --max-frames {args.max_frames}" if args.max_frames else "")
           + (" --no-nested" if args.no_nested else ""))
    res.model.meta["command"] = cmd
    res.model.meta["sites"] = names
    res.model.meta["triplets"] = [p.name for p in triplets]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    res.model.save(args.out)
    report = {"command": cmd, "seconds": round(res.seconds, 1), **res.validation}
    args.out.with_suffix(".report.json").write_text(json.dumps(report, indent=1) + "\n")
    write_card(args.out.with_suffix(".md"), res.model, report, root)
    print(f"wrote {args.out} (threshold {res.model.threshold:.3f}), "
          f"{args.out.with_suffix('.md')}, {args.out.with_suffix('.report.json')}")
    return 0
