"""Method ``fusion`` (spec §6): synthetic aligned masks, errors, CLI, and a FLAME 3 triplet."""

from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest

from firesight.cli import main
from firesight.color.rules import get_rule
from firesight.config import Config
from firesight.errors import ConfigError, InputError
from firesight.io.sinks import write_png
from firesight.methods.fusion import FusionDetector, fuse_masks, warp_mask
from firesight.methods.registry import make_detector
from firesight.register.calibration import Calibration, save_calibration
from firesight.synth import render_clip
from firesight.types import Frame
from tests.conftest import require_data

HALF = np.array([[0.5, 0, 0], [0, 0.5, 0], [0, 0, 1.0]])


def test_warp_and_fuse_synthetic_masks():
    vis = np.zeros((100, 160), bool)
    vis[20:60, 40:100] = True
    ir = np.zeros((50, 80), bool)
    ir[15:25, 25:35] = True   # overlaps the warped visible region
    ir[40:45, 70:75] = True   # hot but not fire-coloured: must not survive
    warped, fused = fuse_masks(vis, ir, HALF)
    assert warped.shape == (50, 80)
    assert warped[10:30, 20:50].all() and warped.sum() == 20 * 30
    np.testing.assert_array_equal(fused, warped & ir)
    assert fused.sum() == 100 and not fused[40:45, 70:75].any()
    shifted = warp_mask(vis, np.array([[1, 0, 5], [0, 1, -3], [0, 0, 1.0]]), (100, 160))
    assert shifted[17:57, 45:105].all() and shifted.sum() == vis.sum()


def _paired_frames(n=6):
    clip = render_clip(n_frames=n, size=(96, 160), fire_start=0)
    frames = []
    for k in range(n):
        truth = clip.masks[k]
        ir = np.full((48, 80), 40, np.uint8)
        ir[warp_mask(truth, HALF, (48, 80))] = 220
        ir[2:10, 2:12] = 230  # a hot roof outside the visible fire
        frames.append(Frame(clip.frames[k], k, k / 25, f"{k:04d}", "synthetic", ir=ir))
    return clip, frames


def _config(**fusion):
    c = Config()
    return dataclasses.replace(c, fusion=dataclasses.replace(c.fusion, **fusion))


def test_fusion_detector_on_aligned_synthetic_pair():
    clip, frames = _paired_frames()
    cal = Calibration(HALF, (160, 96), (80, 48))
    det = FusionDetector(_config(ir_mask="hot"), calibration=cal)
    res = [det.process(f) for f in frames]
    r = res[-1]
    assert r.mask.shape == (48, 80) and r.frame.shape == (48, 80)
    assert set(r.stages) >= {"visible", "hot", "ir", "fused", "opening"}
    for name in ("visible", "hot", "ir", "fused"):
        assert r.stages[name].shape == (48, 80)
    colour = get_rule(Config().colour.rule)(frames[-1].image)
    assert r.stages["visible"].sum() > 0
    np.testing.assert_array_equal(r.stages["fused"], r.stages["visible"] & r.stages["ir"])
    assert not r.mask[2:10, 2:12].any()  # hot roof: no visible fire there
    assert r.stages["hot"][2:10, 2:12].all()
    truth_ir = warp_mask(clip.masks[-1], HALF, (48, 80))
    assert (r.mask & truth_ir).sum() > 0.4 * truth_ir.sum()
    assert r.detections and colour.any()
    # ir_mask="spots" (the ir-plus candidate) also drops the roof and keeps the fire
    det3 = FusionDetector(_config(ir_mask="spots"), calibration=cal)
    r3 = [det3.process(f) for f in frames][-1]
    np.testing.assert_array_equal(r3.stages["fused"], r3.stages["visible"] & r3.stages["ir"])
    assert not r3.mask[2:10, 2:12].any()
    assert (r3.mask & truth_ir).sum() > 0.4 * truth_ir.sum()
    # default ir_mask="fire": the first frame has no flow, so nothing can be fused there
    det2 = FusionDetector(_config(), calibration=cal)
    assert not det2.process(frames[0]).mask.any()


def test_fusion_errors(tmp_path):
    _, frames = _paired_frames(1)
    with pytest.raises(ConfigError, match="calibration"):
        make_detector("fusion", Config())
    det = FusionDetector(_config(ir_mask="hot"),
                         calibration=Calibration(HALF, (320, 240), (80, 48)))
    with pytest.raises(InputError, match="made for 320x240 visible frames, got 160x96"):
        det.process(frames[0])
    ok = FusionDetector(_config(), calibration=Calibration(HALF, (160, 96), (80, 48)))
    with pytest.raises(InputError, match="paired thermal"):
        ok.process(Frame(frames[0].image, 0, 0.0, "x"))


def _write_pair(tmp_path, n_vis, n_ir):
    clip, frames = _paired_frames(max(n_vis, n_ir))
    (tmp_path / "vis").mkdir()
    (tmp_path / "ir").mkdir()
    for k in range(n_vis):
        write_png(tmp_path / "vis" / f"{k:04d}.png", clip.frames[k])
    for k in range(n_ir):
        cv2.imwrite(str(tmp_path / "ir" / f"{k:04d}.png"), frames[k].ir)
    save_calibration(tmp_path / "cal.toml", Calibration(HALF, (160, 96), (80, 48)))


def test_cli_fusion_end_to_end(tmp_path):
    _write_pair(tmp_path, 6, 6)
    cfg = tmp_path / "cfg.toml"
    cfg.write_text('[fusion]\nir_mask = "hot"\n')
    out = tmp_path / "out"
    code = main(["detect", str(tmp_path / "vis"), "--ir", str(tmp_path / "ir"), "--method",
                 "fusion", "--calib", str(tmp_path / "cal.toml"), "--config", str(cfg),
                 "--out", str(out), "--save-masks", "--no-progress"])
    assert code == 0
    recs = [json.loads(x) for x in (out / "detections.jsonl").read_text().splitlines()]
    assert len(recs) == 6 and any(r["detections"] for r in recs)
    m = cv2.imread(str(out / "masks" / "0005.png"), cv2.IMREAD_GRAYSCALE)
    assert m.shape == (48, 80) and m[2:10, 2:12].max() == 0 and m.max() == 255


def test_cli_bad_pairs(tmp_path, capsys):
    _write_pair(tmp_path, 5, 6)
    args = ["detect", str(tmp_path / "vis"), "--ir", str(tmp_path / "ir"), "--method", "fusion",
            "--calib", str(tmp_path / "cal.toml"), "--out", str(tmp_path / "o"), "--no-progress"]
    assert main(args) == 2
    assert "visible has 5 frames, thermal 6" in capsys.readouterr().err
    assert main(["detect", str(tmp_path / "vis"), "--method", "fusion", "--out",
                 str(tmp_path / "o"), "--no-progress", "--calib", str(tmp_path / "cal.toml")]) == 2
    assert "--ir" in capsys.readouterr().err
    save_calibration(tmp_path / "other.toml", Calibration(HALF, (640, 480), (80, 48)))
    args[args.index(str(tmp_path / "cal.toml"))] = str(tmp_path / "other.toml")
    (tmp_path / "ir" / "0005.png").unlink()
    assert main(args) == 2
    assert "made for 640x480" in capsys.readouterr().err


def _flame3(name: str):
    """A FLAME 3 triplet: folder, RGB, °C image, thermal-plane truth mask, and H = identity —
    FLAME 3 gives no calibration: RGB and thermal are 640×512 with roughly the same view (not
    pixel-registered), so identity is a coarse registration for these smoke tests."""
    from firesight.io.sources import read_image
    from firesight.ir.thermal import read_thermal

    d = require_data("uav-rgb-thermal", name)
    truth = cv2.imread(str(d / "thermal_mask.png"), cv2.IMREAD_GRAYSCALE) > 127
    cal = Calibration(np.eye(3), (640, 512), (640, 512), "identity")
    return d, read_image(d / "rgb.jpg"), read_thermal(d / "temperature_c.tiff"), truth, cal


@pytest.mark.realdata
def test_fusion_on_flame3_triplet():
    d, rgb, temp, truth, cal = _flame3("flame3-wilamette-00001")
    det = FusionDetector(_config(ir_mask="hot"), calibration=cal)
    r = det.process(Frame(rgb, 0, 0.0, "00001", d.name, ir=temp))
    st = r.stages
    assert st["visible"].any() and st["hot"].any()
    assert not (st["fused"] & ~st["ir"]).any() and not (st["fused"] & ~st["visible"]).any()
    assert st["fused"].sum() < st["hot"].sum()
    # the hot mask itself follows the radiometric fire mask
    hot = st["hot"]
    assert (hot & truth).sum() / truth.sum() > 0.5


@pytest.mark.realdata
def test_fusion_with_spots_on_flame3_triplet():
    """``ir_mask = "spots"``: the IR side of the fusion is the ir-plus mask (works on a still)."""
    d, rgb, temp, truth, cal = _flame3("flame3-wilamette-00002")
    st = FusionDetector(_config(ir_mask="spots"), calibration=cal).process(
        Frame(rgb, 0, 0.0, "00002", d.name, ir=temp)).stages
    ir = st["ir"]
    assert (ir & truth).sum() > 0.9 * truth.sum() and (ir & truth).sum() > 0.9 * ir.sum()
    assert not (st["fused"] & ~ir).any() and not (st["fused"] & ~st["visible"]).any()
