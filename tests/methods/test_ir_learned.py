"""Method ``ir-learned``: end to end on generated frames, refusal of foreign input, the
training command on real data, and the shipped model on the dev sites."""

from __future__ import annotations

import json

import numpy as np
import pytest

from firesight.cli import main
from firesight.config import config_from_dict
from firesight.errors import InputError
from firesight.ir.thermal import gray_to_rgb
from firesight.methods.ir_learned import IRLearnedDetector
from firesight.methods.registry import make_detector
from firesight.types import Frame

from ..conftest import require_data


def _frames(rng: np.random.Generator, n: int = 8, h: int = 256, w: int = 320):
    """A cool textured landscape with a small flickering fire (3×3 px, hotter than every
    ring) at (120, 200)."""
    yy, xx = np.mgrid[0:h, 0:w]
    base = 70 + 15 * np.sin(xx / 17.0) * np.cos(yy / 23.0)
    for k in range(n):
        a = base + rng.normal(0, 2, (h, w))
        a[119:122, 199:202] = 235 + 15 * np.sin(k)
        yield np.clip(a, 0, 255).astype(np.uint8)


def test_finds_a_small_fire_and_nothing_on_the_landscape(rng):
    det = make_detector("ir-learned")
    assert isinstance(det, IRLearnedDetector)
    for k, a in enumerate(_frames(rng)):
        res = det.process(Frame(gray_to_rgb(a), k, k / 25, f"{k}", "s", ir=a))
        boxes = [d.bbox for d in res.detections]
        assert any(x <= 200 <= x + w and y <= 120 <= y + h for x, y, w, h in boxes), (k, boxes)
        assert len(boxes) <= 1
        assert res.stages["candidates"].sum() >= res.stages["verified"].sum()
        assert all(0 <= d.features["verifier_p"] <= 1 for d in res.detections)


def test_refuses_counts_and_foreign_sizes():
    det = make_detector("ir-learned")
    counts = np.full((256, 320), 7000, np.uint16)
    with pytest.raises(InputError, match="counts"):
        det.process(Frame(np.zeros((256, 320, 3), np.uint8), 0, 0.0, "f", "s", ir=counts))
    tiny = np.zeros((20, 30), np.uint8)
    with pytest.raises(InputError, match="size 30×20"):
        det.process(Frame(gray_to_rgb(tiny), 0, 0.0, "f", "s", ir=tiny))
    # with a documented counts → kelvin conversion the same counts are °C and accepted
    cfg = config_from_dict({"ir": {"counts_to_kelvin": [0.01, 0.0]}})
    res = make_detector("ir-learned", cfg).process(
        Frame(np.zeros((256, 320, 3), np.uint8), 0, 0.0, "f", "s",
              ir=np.full((256, 320), 30315, np.uint16)))
    assert not res.detections


def test_threshold_override(rng):
    a = next(_frames(rng))
    strict = make_detector("ir-learned", config_from_dict({"ir": {"learned_threshold": 1.01}}))
    res = strict.process(Frame(gray_to_rgb(a), 0, 0.0, "f", "s", ir=a))
    assert not res.detections and res.stages["candidates"].any()


@pytest.mark.realdata
@pytest.mark.slow
def test_train_ir_command_end_to_end(tmp_path):
    data = require_data()
    require_data("thermal-boxes", "flame-t-point-a")
    out = tmp_path / "m.json"
    rc = main(["train", "ir", str(data), "--out", str(out), "--sites",
               "flame-t-point-a,flame-t-point-b,flame-t-point-d", "--max-frames", "5"])
    assert rc == 0
    model = json.loads(out.read_text())
    assert model["format"] == "firesight-ir-verifier-1"
    report = json.loads(out.with_suffix(".report.json").read_text())
    assert set(report["per_site"]) == {"flame-t-point-a", "flame-t-point-b", "flame-t-point-d"}
    for e in report["per_site"].values():
        assert set(e["per_camera"]) == {"A35", "Lepton", "Tau"}
        assert e["boxes"]["frames"] == 15
    card = out.with_suffix(".md").read_text()
    assert "CC BY-NC 4.0" in card and "leave-one-site-out" in card
    cfg = config_from_dict({"ir": {"learned_model": str(out)}})
    assert make_detector("ir-learned", cfg).model.meta["sites"] == [
        "flame-t-point-a", "flame-t-point-b", "flame-t-point-d"]
