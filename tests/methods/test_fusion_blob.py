"""Object-level fusion (``fusion.combine = "blob"``)."""

from __future__ import annotations

import numpy as np
import pytest

from firesight.config import config_from_dict
from firesight.errors import ConfigError
from firesight.methods.fusion import FusionDetector, blobs_near
from firesight.register.calibration import Calibration
from firesight.types import Frame


def test_blobs_near_keeps_whole_blobs_with_visible_evidence_nearby():
    ir = np.zeros((40, 40), bool)
    ir[5:10, 5:20] = True  # blob A
    ir[25:35, 25:35] = True  # blob B
    vis = np.zeros_like(ir)
    vis[12, 8] = True  # 2 px below blob A
    out = blobs_near(ir, vis, tolerance=3)
    assert out[5:10, 5:20].all() and not out[25:35, 25:35].any()
    assert not blobs_near(ir, vis, tolerance=1).any()
    assert not blobs_near(ir, np.zeros_like(ir), 10).any()


def test_fusion_blob_mode_end_to_end():
    rgb = np.zeros((60, 80, 3), np.uint8)
    rgb[20:24, 30:34] = (255, 190, 40)  # a small flame-coloured patch
    ir = np.full((60, 80), 30.0, np.float32)
    ir[15:30, 25:45] = 400.0  # the hot area around it, larger than the flames
    cal = Calibration(np.eye(3), (80, 60), (80, 60))
    cfg = config_from_dict({"fusion": {"combine": "blob", "ir_mask": "hot"}})
    res = FusionDetector(cfg, cal).process(Frame(rgb, 0, 0.0, "f", "s", ir=ir))
    assert res.stages["fused"][15:30, 25:45].all()  # the whole hot blob, not just the patch
    pix = FusionDetector(config_from_dict({"fusion": {"ir_mask": "hot"}}), cal).process(
        Frame(rgb, 0, 0.0, "f", "s", ir=ir))
    assert pix.stages["fused"].sum() < res.stages["fused"].sum()
    with pytest.raises(ConfigError):
        config_from_dict({"fusion": {"combine": "or"}})
