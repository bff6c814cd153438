"""``ir-boxes`` / ``ir-heldout-sites``: the box scoring, a fixture site end to end, FLAME-T."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from firesight.cli import main
from firesight.config import Config
from firesight.eval.datasets import read_yolo
from firesight.eval.protocols.ir_boxes import evaluate_boxes_site, score_boxes, site_labels
from tests.conftest import require_data
from tests.eval import fixtures as fx


def test_score_boxes():
    labels = [(1, (10, 10, 6, 6)), (0, (50, 50, 10, 10))]
    s = score_boxes([(12, 12, 3, 3), (55, 52, 4, 4), (100, 100, 5, 5), (0, 0, 80, 80)], labels)
    assert s.fire_hits == 1 and s.fire_hits_iou == 1
    assert s.hot_false == 1 and s.other_false == 1  # the huge box touches the fire: not false
    big = score_boxes([(0, 0, 80, 80)], labels)
    assert big.fire_hits == 1 and big.fire_hits_iou == 0


def test_score_boxes_without_fire_has_undefined_hit_rate():
    s = score_boxes([(0, 0, 4, 4)], [(0, (50, 50, 10, 10))])
    assert s.images == 1 and s.fire_images == 0 and s.other_false == 1
    assert s.hit_rate is None and s.row()["fire_hit_rate"] is None   # not NaN, not 0
    assert s.row()["other_false_per_frame"] == 1.0


def test_labels_are_snapped_to_the_pixel_grid(tmp_path: Path):
    site = tmp_path / "s"
    (site / "labels").mkdir(parents=True)
    (site / "labels" / "A_1.txt").write_text("1 0.5 0.5 0.1 0.25\n0 0.05 0.05 0.01 0.01\n")
    # 0.1·50 = 5 px wide, x = round(25 − 2.5) = 22 (half to even); the tiny box is ≥ 1 px
    assert site_labels(site, "A_1", 50, 40) == [(1, (22, 15, 5, 10)), (0, (2, 2, 1, 1))]
    assert site_labels(site, "missing", 50, 40) == []
    exact = read_yolo(site / "labels" / "A_1.txt")[0].pixels(50, 40)
    assert exact == pytest.approx((22.5, 15.0, 5.0, 10.0))


def test_cli_on_a_fixture_site(tmp_path: Path, capsys: pytest.CaptureFixture):
    fx.thermal_boxes(tmp_path)
    site = tmp_path / "thermal-boxes" / "site-b"
    assert main(["eval", "--protocol", "ir-boxes", str(site), "--methods", "otsu,ir-otsu"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    total = {r["method"]: r for r in rows if r.get("site") == "ALL"}
    assert set(total) == {"otsu", "ir-otsu"}
    assert total["otsu"]["images"] == 3
    kept = next(r for r in rows if r.get("method") == "ir-otsu" and "fire_hits_kept" in r)
    # ir-otsu is the Otsu-only baseline as a registered method: it keeps everything
    assert kept["fire_hits_kept"] in (1.0, None) and kept["all_false_cut"] in (0.0, None)


@pytest.mark.realdata
def test_ir_on_flame_t_site(tmp_path):
    site = require_data("thermal-boxes", "flame-t-point-d")
    # first 20 frames of each camera of one site. On the Tau sequence Otsu-only boxes the fire
    # tightly on every frame with no false box; the LK rule (thesis settings) keeps at most
    # Otsu's boxes — on this static-camera data it also loses most fire hits
    # (docs/notes/infrared.md)
    otsu = evaluate_boxes_site(site, Config(), motion=False, max_frames=20)
    ir = evaluate_boxes_site(site, Config(), motion=True, max_frames=20)
    assert set(otsu) == {"A35", "Lepton", "Tau"}
    assert otsu["Tau"].images == 20 and otsu["Tau"].fire_images == 20
    assert otsu["Tau"].fire_hits_iou >= 18 and otsu["Tau"].hot_false == 0
    for seq in otsu:
        assert ir[seq].hot_false + ir[seq].other_false <= \
            otsu[seq].hot_false + otsu[seq].other_false
    f = sorted((site / "images").glob("Lepton_*"))[0]
    labels = site_labels(site, f.stem, 160, 120)
    assert any(c == 1 for c, _ in labels)


@pytest.mark.realdata
def test_ir_plus_on_flame_t_a35_sequence():
    site = require_data("thermal-boxes", "flame-t-point-a")
    # tuning site of ir-plus (docs/notes/infrared.md): on the A35 camera's first 40 frames the
    # hot-spot test boxes the fire tightly on every frame and cuts Otsu-only false boxes by far
    otsu = evaluate_boxes_site(site, Config(), motion=False, max_frames=40)["A35"]
    plus = evaluate_boxes_site(site, Config(), max_frames=40, method="ir-plus")["A35"]
    assert plus.fire_images == 40 and plus.fire_hits_iou >= 39
    assert plus.hot_false <= otsu.hot_false / 2
    assert plus.hot_false + plus.other_false <= (otsu.hot_false + otsu.other_false) / 10
