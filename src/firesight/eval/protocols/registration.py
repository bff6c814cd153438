"""``registration-cv``: visible → thermal homography errors on labelled corner pairs
(``docs/notes/infrared.md``).

Data: ``registration/<pair>/correspondences.json`` (``visible_px``, ``thermal_px``: the 54
chessboard corners in both images). H (visible → thermal) is fitted by normalised DLT on all
corners; mean and max transfer error in the thermal plane (px) and back-projected into the
visible plane through H⁻¹ (px); k-fold cross-validation (fit on the other folds, score the
held-out corners) against the all-corner fit. One JSON line per pair, then the mean and max
CV/all ratio.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ...register.homography import fit_homography_dlt, transfer_errors
from . import Protocol

__all__ = ["read_correspondences", "evaluate_registration", "PROTOCOL"]


def read_correspondences(pair: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(visible, thermal)`` N×2 corner arrays of ``pair/correspondences.json``."""
    data = json.loads((pair / "correspondences.json").read_text())
    return (np.asarray(data["visible_px"], np.float64),
            np.asarray(data["thermal_px"], np.float64))


def evaluate_registration(pair: Path, folds: int = 6, seed: int = 0,
                          split: str = "random", row_length: int = 9) -> dict[str, float]:
    """All-corner and cross-validated DLT errors of one registration pair (module docstring).

    ``split="random"``: ``folds`` shuffled folds (interpolation: held-out corners lie between
    training corners). ``split="rows"``: each fold is one board row of ``row_length`` corners
    (the file's order), so the held-out corners lie outside or at the edge of the training set
    (extrapolation, harder).
    """
    vis, ir = read_correspondences(pair)
    h_all = fit_homography_dlt(vis, ir)
    e_ir = transfer_errors(h_all, vis, ir)
    e_vis = transfer_errors(np.linalg.inv(h_all), ir, vis)
    order = np.random.default_rng(seed).permutation(len(vis))
    if split == "rows":
        groups = [np.arange(i, min(i + row_length, len(vis)))
                  for i in range(0, len(vis), row_length)]
    elif split == "random":
        groups = [order[f::folds] for f in range(folds)]
    else:
        raise ValueError(f"split must be 'random' or 'rows', got {split!r}")
    cv_ir, cv_vis = np.empty(len(vis)), np.empty(len(vis))
    for test in groups:
        train = np.setdiff1d(order, test)
        h = fit_homography_dlt(vis[train], ir[train])
        cv_ir[test] = transfer_errors(h, vis[test], ir[test])
        cv_vis[test] = transfer_errors(np.linalg.inv(h), ir[test], vis[test])
    return {"points": len(vis),
            "all_mean_vis_px": float(e_vis.mean()), "all_max_vis_px": float(e_vis.max()),
            "all_mean_ir_px": float(e_ir.mean()), "all_max_ir_px": float(e_ir.max()),
            "cv_mean_vis_px": float(cv_vis.mean()), "cv_max_vis_px": float(cv_vis.max()),
            "cv_mean_ir_px": float(cv_ir.mean()), "cv_max_ir_px": float(cv_ir.max()),
            "cv_ratio": float(cv_vis.mean() / e_vis.mean())}


def run(args: argparse.Namespace) -> int:
    ratios = []
    for pair in args.pairs:
        r = evaluate_registration(Path(pair), args.folds, split=args.split)
        ratios.append(r["cv_ratio"])
        print(json.dumps({"pair": Path(pair).name, **{k: round(v, 3) if isinstance(v, float)
                                                      else v for k, v in r.items()}}))
    print(json.dumps({"pairs": len(ratios), "split": args.split,
                      "mean_cv_ratio": round(float(np.mean(ratios)), 3),
                      "max_cv_ratio": round(float(np.max(ratios)), 3)}))
    return 0


def _add(p: argparse.ArgumentParser) -> None:
    p.add_argument("pairs", nargs="+", help="registration/<pair> folders")
    p.add_argument("--folds", type=int, default=6)
    p.add_argument("--split", choices=["random", "rows"], default="random",
                   help="random folds, or one board row (9 corners) per fold")


PROTOCOL = Protocol("registration-cv",
                    "registration pairs: DLT homography transfer errors, all corners vs "
                    "cross-validated", _add, run, __doc__ or "")
