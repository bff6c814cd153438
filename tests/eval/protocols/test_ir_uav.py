"""``ir-uav-pixels``: pixel scores of thermal masks on FLAME 3 stills."""

from __future__ import annotations

import numpy as np
import pytest

from firesight.config import Config, with_settings
from firesight.eval.protocols.ir_uav import evaluate_uav, pixel_scores
from tests.conftest import require_data


def _with_ir(cfg: Config, **kw) -> Config:
    return with_settings(cfg, {"ir": kw})  # flat spot_* names: the old keys still work


def test_pixel_scores_known_answer_and_empty_prediction():
    truth = np.zeros((4, 4), bool)
    truth[:2, :2] = True
    pred = np.zeros((4, 4), bool)
    pred[:2, :3] = True                                    # TP 4, FP 2, FN 0
    assert pixel_scores(pred, truth) == {"precision": 0.6667, "recall": 1.0, "f1": 0.8,
                                         "iou": 0.6667}
    empty = pixel_scores(np.zeros((4, 4), bool), truth)  # nothing predicted: P undefined
    assert empty == {"precision": None, "recall": 0.0, "f1": 0.0, "iou": 0.0}


@pytest.mark.realdata
def test_ir_plus_masks_a_wilamette_fire_front():
    folder = require_data("uav-rgb-thermal", "flame3-wilamette-00002")
    # held out for the growth settings (tuned on -00001 and FLAME-T a + b; docs/notes/infrared.md)
    scores = evaluate_uav(folder, Config(), ["ir-plus"])
    assert scores is not None
    got = scores["ir-plus"]
    assert got["f1"] >= 0.85 and got["precision"] >= 0.9
    off = evaluate_uav(folder, _with_ir(Config(), spot_grow="off"), ["ir-plus"])
    assert off is not None and off["ir-plus"]["recall"] < 0.2  # cores only without growth
