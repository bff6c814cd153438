"""The two layouts added for issue 13: class-valued masks (+ COCO boxes) and YOLO + data.yaml."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from firesight.eval import metrics as M
from firesight.eval.datasets import detect_layout, open_dataset
from firesight.eval.scoring import evaluate_clip
from tests.conftest import require_data


def class_mask_set(root: Path) -> Path:
    d = root / "fire-smoke-masks" / "web"
    (d / "images").mkdir(parents=True)
    (d / "masks").mkdir()
    (d / "classes.json").write_text(json.dumps({"background": 0, "fire": 127, "smoke": 254}))
    coco = {"images": [], "annotations": [],
            "categories": [{"id": 4, "name": "smoke"}, {"id": 5, "name": "fire"},
                           {"id": 7, "name": "person"}]}
    for k in range(3):
        img = np.full((40, 60, 3), 30, np.uint8)
        m = np.zeros((40, 60), np.uint8)
        if k >= 1:
            m[5:15, 5:20] = 127
            coco["annotations"].append({"id": len(coco["annotations"]), "image_id": k,
                                        "category_id": 5, "bbox": [5, 5, 15, 10]})
        if k == 2:
            m[20:30, 30:50] = 254
            coco["annotations"].append({"id": len(coco["annotations"]), "image_id": k,
                                        "category_id": 4, "bbox": [30, 20, 20, 10]})
            coco["annotations"].append({"id": len(coco["annotations"]), "image_id": k,
                                        "category_id": 7, "bbox": [0, 0, 5, 5]})
            coco["annotations"].append({"id": len(coco["annotations"]), "image_id": k,
                                        "category_id": 5, "bbox": [500, 500, 5, 5]})  # outside
        cv2.imwrite(str(d / "images" / f"im{k}.jpg"), img)
        cv2.imwrite(str(d / "masks" / f"im{k}.png"), m)
        coco["images"].append({"id": k, "file_name": f"images/im{k}.jpg"})
    (d / "boxes.json").write_text(json.dumps(coco))
    return d


def yolo_yaml_set(root: Path) -> Path:
    d = root / "boxes" / "cctv"
    (d / "images").mkdir(parents=True)
    (d / "labels").mkdir()
    (d / "data.yaml").write_text("names:\n  0: Fire\n  1: default   # ignore\n  2: smoke\n")
    for k in range(3):
        cv2.imwrite(str(d / "images" / f"f{k}.jpg"), np.zeros((50, 50, 3), np.uint8))
    (d / "labels" / "f0.txt").write_text("0 0.5 0.5 0.2 0.2\n1 0.5 0.5 1 1\n2 0.2 0.2 0.2 0.2\n")
    (d / "labels" / "f1.txt").write_text("")  # empty: a negative image
    (d / "labels" / "f2.txt").write_text("0 1.8 1.8 0.1 0.1\n0 0.5 0.5 0.4 0.4\n")  # 1 outside
    return d


def test_class_masks_give_one_clip_per_class_with_masks_and_boxes(tmp_path: Path) -> None:
    d = class_mask_set(tmp_path)
    assert detect_layout(d) == "class-masks"
    ds = open_dataset(tmp_path / "fire-smoke-masks")
    fire, smoke = ds.clips
    assert (fire.name, fire.target, smoke.name, smoke.target) == ("web/fire", "fire",
                                                                    "web/smoke", "smoke")
    fs = list(fire.samples())
    assert [s.label.fire for s in fs] == [False, True, True]
    assert fs[1].label.mask.sum() == 150 and fs[1].label.boxes == ((5.0, 5.0, 15.0, 10.0),)
    assert fs[2].label.boxes == ((5.0, 5.0, 15.0, 10.0),)  # the box outside is dropped
    assert any("outside the image" in i.problem for i in fire.read_issues)
    ss = list(smoke.samples())
    assert [s.label.fire for s in ss] == [False, False, True]
    assert ss[2].label.mask.sum() == 200 and ss[2].label.boxes == ((30.0, 20.0, 20.0, 10.0),)


def test_yolo_yaml_gives_fire_and_smoke_clips_in_the_visible_plane(tmp_path: Path) -> None:
    d = yolo_yaml_set(tmp_path)
    assert detect_layout(d) == "yolo-yaml"
    fire, smoke = open_dataset(tmp_path / "boxes").clips
    assert fire.planes == ("visible",) and fire.target == "fire" and smoke.target == "smoke"
    fs = list(fire.samples())
    assert [s.label.fire for s in fs] == [True, False, True]
    assert fs[0].label.boxes == ((20.0, 20.0, 10.0, 10.0),)  # class 1 'default' ignored
    assert fs[2].label.boxes == ((15.0, 15.0, 20.0, 20.0),)
    assert [i.problem for i in fire.read_issues] == ["box outside the image; box ignored"]
    ss = list(smoke.samples())
    assert [len(s.label.boxes) for s in ss] == [1, 0, 0]


def test_new_layouts_are_scored_by_the_harness(tmp_path: Path) -> None:
    class_mask_set(tmp_path)
    fire, _ = open_dataset(tmp_path / "fire-smoke-masks").clips
    out = evaluate_clip("rule:chen", fire, plane="visible", images=False).to_json()
    assert out["pixel"]["frames"] == 3 and out["box"]["labels"] == 2


def test_tpr_at_fpr_known_answer() -> None:
    scores = [0.9, 0.8, 0.7, 0.6, 0.5, None]
    pos = [True, False, True, True, False, True]
    pts = {p["fpr_max"]: p for p in M.tpr_at_fpr(scores, pos, (0.0, 0.5, 1.0))}
    assert pts[0.0]["tpr"] == 0.25 and pts[0.0]["threshold"] == 0.9
    assert pts[0.5]["tpr"] == 0.75 and pts[0.5]["fpr"] == 0.5 and pts[0.5]["threshold"] == 0.6
    assert pts[1.0]["tpr"] == 0.75  # the unscored positive is never found
    assert all(p["tpr"] is None for p in M.tpr_at_fpr([0.1], [True]))


@pytest.mark.realdata
def test_real_new_layouts_counts() -> None:
    root = require_data()
    fire, smoke = open_dataset(root / "fire-smoke-masks").clips
    assert len(fire) == len(smoke) == 1141 and not fire.issues
    assert sum(len(v.get("fire", [])) for v in fire.boxes.values()) > 2000
    clips = {c.name: c for c in open_dataset(root / "visible-fire-boxes").clips}
    assert set(clips) == {"furg-house6", "roboflow-fire8/fire", "roboflow-fire8/smoke"}
    assert len(clips["roboflow-fire8/fire"]) == 877
    n_fire = sum(len(s.label.boxes) for s in clips["roboflow-fire8/fire"].samples())
    assert n_fire == 331  # source README: train has 331 Fire boxes
