"""Fusion scored on real RGB + thermal triplets, in the thermal plane, against
``thermal_mask.png`` — visible-only, IR-only and fused side by side.

``firesight eval --protocol fusion-triplets DATA/uav-rgb-thermal [--calib flame3]
[--ir-mask spots] [--visible-method colour] [--combine pixel|blob]``

For every triplet folder with a mask (``rgb.*``, ``temperature_c.tiff``, ``thermal_mask.png``),
method ``fusion`` runs once on (RGB, °C map) with the calibration H, and three masks are scored
pixel-wise in the thermal plane (pooled counts over the triplets, and per triplet):

- ``visible-only``: the final mask of ``fusion.visible_method`` warped by H (stage ``visible``);
- ``ir-only``: the IR mask fusion intersects with (stage ``ir``: ``fusion.ir_mask``);
- ``fused``: fusion's final mask (warped visible ∧ IR, opening, blobs).

Also ``identity``: the fused mask with H = the plain resize (no registration), to show what the
calibration buys.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ...config import Config
from ...register.calibration import Calibration, load_calibration
from .. import metrics as M
from . import Protocol

__all__ = ["evaluate_fusion_triplets", "PROTOCOL"]


def _triplets(root: Path) -> list[Path]:
    if (root / "thermal_mask.png").is_file():
        return [root]
    return sorted(d for d in root.iterdir() if (d / "thermal_mask.png").is_file()
                  and (d / "temperature_c.tiff").is_file() and any(d.glob("rgb.*")))


def _scores(c: M.Counts) -> dict[str, Any]:
    return {"precision": M.precision(c), "recall": M.recall(c), "f1": M.f1_score(c),
            "iou": M.iou(c)}


def evaluate_fusion_triplets(folders: Sequence[Path], calibration: Calibration,
                             config: Config | None = None) -> dict[str, Any]:
    """Pooled and per-triplet pixel scores of the three masks (module docstring)."""
    from ...ir.thermal import read_thermal
    from ...methods.fusion import FusionDetector
    from ...types import Frame

    config = config or Config()
    ident = Calibration(np.diag([calibration.thermal_size[0] / calibration.visible_size[0],
                                 calibration.thermal_size[1] / calibration.visible_size[1], 1.0]),
                        calibration.visible_size, calibration.thermal_size, "resize")
    kinds = ("visible-only", "ir-only", "fused", "identity")
    pooled = {k: np.zeros(4, np.int64) for k in kinds}
    per: dict[str, dict[str, Any]] = {}
    for f in folders:
        rgb_p = next(iter(sorted(f.glob("rgb.*"))))
        rgb = cv2.cvtColor(cv2.imread(str(rgb_p), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        temp = read_thermal(f / "temperature_c.tiff")
        truth = cv2.imread(str(f / "thermal_mask.png"), cv2.IMREAD_GRAYSCALE) > 127
        frame = Frame(rgb, 0, 0.0, f.name, f.name, ir=temp)
        res = FusionDetector(config, calibration).process(frame)
        res_id = FusionDetector(config, ident).process(frame)
        masks = {"visible-only": res.stages["visible"], "ir-only": res.stages["ir"],
                 "fused": res.mask, "identity": res_id.mask}
        per[f.name] = {}
        for k, m in masks.items():
            c = M.pixel_counts(m, truth)
            pooled[k] += np.asarray([c.tp, c.fp, c.fn, c.tn])
            per[f.name][k] = _scores(c)
    return {"triplets": [f.name for f in folders],
            "calibration": {"method": calibration.method, "H": calibration.H.tolist()},
            "visible_method": config.fusion.visible_method, "ir_mask": config.fusion.ir_mask,
            "combine": config.fusion.combine,
            "pooled": {k: _scores(M.Counts(*v.tolist())) for k, v in pooled.items()},
            "per_triplet": per}


def _add(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("data", type=Path, help="a triplet folder or a folder of them")
    ap.add_argument("--calib", default="flame3", help="calibration file or shipped name")
    ap.add_argument("--ir-mask", default="spots", choices=["fire", "hot", "spots"])
    ap.add_argument("--visible-method", default="colour")
    ap.add_argument("--combine", default="pixel", choices=["pixel", "blob"])


def run(args: argparse.Namespace) -> int:
    cfg = Config()
    cfg = dataclasses.replace(cfg, fusion=dataclasses.replace(
        cfg.fusion, ir_mask=args.ir_mask, visible_method=args.visible_method,
        combine=args.combine))
    out = evaluate_fusion_triplets(_triplets(args.data), load_calibration(args.calib), cfg)
    json.dump(out, sys.stdout, indent=1)
    print()
    return 0


PROTOCOL = Protocol("fusion-triplets",
                    "FLAME 3 triplets: visible-only, IR-only and fused pixel P/R/F1 in the "
                    "thermal plane (shipped calibration)", _add, run, __doc__ or "")
