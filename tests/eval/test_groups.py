"""Per-camera and per-site pooling in the harness; fusion scored in the thermal plane."""

from __future__ import annotations

import json

import pytest

from firesight.cli import main
from firesight.eval.groups import group_rows, group_summaries, site_of
from firesight.eval.report import build_metrics
from firesight.eval.results import ClipResult, FrameScore, Speed
from firesight.eval.scoring import summarise

from ..conftest import require_data


def _res(clip: str, camera: str | None, frames: list[list[int]], method: str = "m",
         dataset: str = "thermal-boxes") -> ClipResult:
    # frames: [labels, hits, detections, false boxes] per frame
    detail = tuple(FrameScore.from_json(
        {"i": k, "name": f"{k:04d}", "label": True, "pred": True, "pred_det": True,
         "alarm": False, "n_det": 1, "max_area": 1, "max_score": None, "box": b})
        for k, b in enumerate(frames))
    return ClipResult(method, dataset, clip, "yolo-boxes", "fire", "thermal", False,
                      summarise(detail, False), Speed(1.0, None), detail, camera=camera)


def test_pooling_per_camera_type_and_per_site():
    res = [_res("a/A35", "A35", [[1, 1, 3, 2], [1, 0, 1, 1]]),
           _res("b/A35", "A35", [[1, 1, 1, 0]]),
           _res("a/Lepton", "Lepton", [[1, 1, 6, 5]]),
           _res("still-set", None, [[1, 1, 1, 0]])]
    cams = {g["camera"]: g for g in group_summaries(res, "camera")}
    assert set(cams) == {"A35", "Lepton"}
    assert cams["A35"]["box"]["false_boxes_per_frame"] == pytest.approx(3 / 3)
    assert cams["A35"]["box"]["hit_rate"] == pytest.approx(2 / 3)
    assert cams["A35"]["clips"] == 2
    assert cams["Lepton"]["box"]["false_boxes_per_frame"] == pytest.approx(5.0)
    sites = {g["site"]: g for g in group_summaries(res, "site")}
    assert set(sites) == {"a", "b"}
    assert sites["a"]["box"]["false_boxes_per_frame"] == pytest.approx(8 / 3)
    assert site_of(_res("A35", "A35", [[1, 1, 1, 0]], dataset="flame-t-point-a")) == \
        "flame-t-point-a"
    rows = group_rows(group_summaries(res, "camera"), "camera")
    assert rows[1][:3] == ["m", "thermal-boxes", "Lepton"] and rows[1][5] == "5.00"
    doc = build_metrics(res)
    assert {g["camera"] for g in doc.per_camera} == {"A35", "Lepton"}
    assert {g["camera"] for g in doc.to_json()["per_camera"]} == {"A35", "Lepton"}
    with pytest.raises(ValueError):
        group_summaries(res, "lens")


@pytest.mark.realdata
@pytest.mark.slow
def test_eval_reports_per_camera_and_scores_fusion_in_the_thermal_plane(tmp_path):
    boxes = require_data("thermal-boxes", "flame-t-point-d")
    out = tmp_path / "ev"
    assert main(["eval", str(boxes), "--methods", "ir-plus", "--max-frames", "3",
                 "--scheduler", "serial", "--out", str(out), "--no-progress"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert {g["camera"] for g in doc["per_camera"]} == {"A35", "Lepton", "Tau"}
    assert "## Per camera type" in (out / "report.md").read_text()
    trip = require_data("uav-rgb-thermal")
    cfg = tmp_path / "f.toml"
    cfg.write_text('[fusion]\ncalibration = "flame3"\nir_mask = "spots"\n')
    out2 = tmp_path / "ev2"
    assert main(["eval", str(trip), "--methods", "fusion", "--config", str(cfg),
                 "--max-frames", "4", "--scheduler", "serial", "--out", str(out2),
                 "--no-progress"]) == 0
    doc2 = json.loads((out2 / "metrics.json").read_text())
    (s,) = doc2["summary"]
    assert s["pixel"]["frames"] >= 1  # the thermal_mask labels were scored
