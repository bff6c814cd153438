"""``firesight train-smoke DATASET --out params.toml``: supervised EKF tuning (spec §7).

Tunes every membership-function parameter (71) of the fuzzy smoke system on the labelled
pixels of a ``smoke-masks`` style dataset (``images/*.jpg`` + ``masks/*.png``) and writes the
learned model (parameters + rule table + the list of tuning files) to a TOML file that
``[smoke] params = "<file>"`` loads.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register", "train_smoke"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train-smoke",
        help="tune the fuzzy smoke system by EKF on labelled smoke masks",
        description="Supervised EKF tuning (eqs. (67)-(71)) of the fuzzy smoke membership "
        "functions on DATASET (folders images/ and masks/), written to --out as TOML.",
    )
    p.add_argument("dataset", type=Path, help="folder with images/*.jpg and masks/*.png "
                   "(or a folder of such sets)")
    p.add_argument("--out", required=True, type=Path, help="parameter file to write (.toml)")
    p.add_argument("--split", default="all", choices=["all", "half", "other-half"],
                   help="which images to tune on: all, half (sorted positions 0, 2, 4, …) or "
                   "other-half (1, 3, 5, …); default all")
    p.add_argument("--rules", default="table-5.1",
                   help="rule table: table-5.1 (as printed), corrected, or a TOML file")
    p.add_argument("--steps", type=int, default=600, help="EKF steps (default 600)")
    p.add_argument("--batch", type=int, default=256, help="pixels per EKF step (default 256)")
    p.add_argument("--pos-fraction", type=float, default=0.5,
                   help="fraction of smoke pixels in each batch (default 0.5)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the pixel sampling")
    p.add_argument("--plot", type=Path,
                   help="also write the membership functions before/after (Figs. 5.4/5.6) here")
    p.set_defaults(func=train_smoke)


def train_smoke(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..eval.datasets.smoke_sets import find_mask_pairs, load_pair, split_pairs
    from ..smoke.ekf import TrainingPool, train_supervised
    from ..smoke.fuzzy import get_rules
    from ..smoke.params import SmokeModel, initial_params, save_model

    if args.steps < 1 or args.batch < 2:
        raise InputError("--steps/--batch", "need steps ≥ 1 and batch ≥ 2")
    pairs = split_pairs(find_mask_pairs(args.dataset), args.split)
    loaded = [load_pair(p) for p in pairs]
    pool = TrainingPool.from_images([a for a, _ in loaded], [b for _, b in loaded])
    rules = get_rules(args.rules)
    start = initial_params()
    res = train_supervised(pool, start, rules, steps=args.steps, batch=args.batch,
                           pos_fraction=args.pos_fraction, seed=args.seed)
    meta = {
        "source": "firesight train-smoke",
        "dataset": str(args.dataset),
        "split": args.split,
        "steps": args.steps,
        "batch": args.batch,
        "pos_fraction": args.pos_fraction,
        "seed": args.seed,
        "error_before": res.errors[0],
        "error_after": res.errors[-1],
        "files": [p.name for p in pairs],
    }
    save_model(args.out, SmokeModel(res.params, rules, meta))
    print(f"tuned on {len(pairs)} images ({int(pool.pos.sum())} smoke, {int(pool.neg.sum())} "
          f"background pixels), rules {rules.name}")
    print(f"weighted squared error {res.errors[0]:.4f} -> {res.errors[-1]:.4f}")
    print(f"wrote {args.out}")
    if args.plot:
        from ..smoke.plots import plot_memberships

        plot_memberships(start, res.params, args.plot)
        print(f"wrote {args.plot}")
    return 0
