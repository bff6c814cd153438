"""``ir-uav-pixels``: pixel scores of the thermal hot mask on FLAME 3 stills
(``docs/notes/infrared.md``).

Data: ``uav-rgb-thermal/<id>/`` (``temperature_c.tiff`` + ``thermal_mask.png``, > 127 = fire).
Pixel precision, recall, F1 and IoU (:mod:`firesight.eval.metrics`, rounded to 4 decimals;
``null`` when undefined) of the Otsu hot mask α (single stills: no previous frame, so no motion
rule) with and without a °C floor, of α from the colour-mapped ``thermal.jpg`` inverted by
palette, and of the final mask of each method in ``--methods`` (e.g. ``ir-otsu,ir-plus``) on the
same still. One JSON line per folder × floor.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ...config import Config
from ...ir.thermal import gray_to_rgb, read_thermal
from ...methods.ir import IRDetector
from ...methods.registry import make_detector
from ...types import Frame
from .. import metrics as M
from ..datasets import read_mask
from . import Protocol
from ._common import add_ir_config_arguments, ir_config, method_list

__all__ = ["pixel_scores", "evaluate_uav", "PROTOCOL"]


def pixel_scores(pred: np.ndarray, truth: np.ndarray) -> dict[str, float | None]:
    """Precision, recall, F1 and IoU of a mask, rounded to 4 decimals (None when undefined)."""
    c = M.pixel_counts(pred, truth)
    return {"precision": M.rounded(M.precision(c), 4), "recall": M.rounded(M.recall(c), 4),
            "f1": M.rounded(M.f1_score(c), 4), "iou": M.rounded(M.iou(c), 4)}


def evaluate_uav(folder: Path, config: Config, methods: Sequence[str] = ()
                 ) -> dict[str, dict[str, float | None]] | None:
    """Pixel scores of α against ``thermal_mask.png`` (None when the folder has no mask): from
    the radiometric TIFF, and from the colour-mapped ``thermal.jpg`` inverted by palette; and of
    the final mask of each registered method in ``methods`` (e.g. ``ir-plus``) on the TIFF."""
    mask_path = folder / "thermal_mask.png"
    if not mask_path.is_file():
        return None
    truth = read_mask(mask_path)
    raw = read_thermal(folder / "temperature_c.tiff")
    det = IRDetector(config, motion=False)
    res = det.process(Frame(gray_to_rgb(np.zeros(raw.shape, np.uint8)), 0, 0.0, folder.name,
                            folder.name, ir=raw))
    out = {"alpha": pixel_scores(res.stages["hot"], truth),
           "alpha+opening": pixel_scores(res.mask, truth)}
    jpg = folder / "thermal.jpg"
    if jpg.is_file():  # the colour-mapped JPEG, inverted by palette (no temperatures)
        cm = read_thermal(jpg, config.ir.palette)
        r2 = IRDetector(config, motion=False).process(
            Frame(gray_to_rgb(cm), 0, 0.0, folder.name, folder.name, ir=cm))
        out["alpha_from_thermal_jpg"] = pixel_scores(r2.stages["hot"], truth)
    for name in methods:
        r3 = make_detector(name, config).process(
            Frame(gray_to_rgb(np.zeros(raw.shape, np.uint8)), 0, 0.0, folder.name, folder.name,
                  ir=raw))
        out[name] = pixel_scores(r3.mask, truth)
    return out


def run(args: argparse.Namespace) -> int:
    cfg = ir_config(args)
    methods = method_list(args.methods)
    floors = [float("-inf")] + [float(v) for v in args.floors]
    for folder in args.folders:
        for floor in floors:
            c = dataclasses.replace(cfg, ir=dataclasses.replace(cfg.ir, min_temperature_c=floor))
            res = evaluate_uav(Path(folder), c, methods)
            if res is None:
                print(json.dumps({"id": Path(folder).name, "skipped": "no thermal_mask.png"}))
                break
            print(json.dumps({"id": Path(folder).name, "floor_c": floor, **res}))
    return 0


def _add(p: argparse.ArgumentParser) -> None:
    p.add_argument("folders", nargs="+", help="uav-rgb-thermal/<id> folders")
    add_ir_config_arguments(p)
    p.add_argument("--floors", nargs="*", default=["100"], help="°C floors to compare")
    p.add_argument("--methods", default="",
                   help="also score the final mask of these registered methods, e.g. ir-plus "
                        "(comma-separated; default: none, α only)")


PROTOCOL = Protocol("ir-uav-pixels",
                    "FLAME 3 stills: pixel P/R/F1/IoU of the hot mask α (± °C floor) and of "
                    "any thermal method vs thermal_mask.png", _add, run, __doc__ or "")
