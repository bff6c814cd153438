"""Every reader on a small fixture laid out like the real data, and on the real folders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from firesight.eval.datasets import detect_layout, open_dataset
from tests.conftest import require_data
from tests.eval import fixtures as fx


def items(clip, plane="visible"):
    return list(clip.samples(plane))


def test_frame_masks(tmp_path: Path) -> None:
    d = fx.visible_fire_video(tmp_path, clips=2, n=6)
    ds = open_dataset(d)
    assert [c.key for c in ds.clips] == ["visible-fire-video/clip-01",
                                        "visible-fire-video/clip-02"]
    c = ds.clips[0]
    assert c.layout == "frame-masks" and c.sequential and c.scoring == "pixel" and len(c) == 6
    s = items(c)
    assert [x.name for x in s] == ["0001", "0002", "0003", "0004", "0005", "0006"]
    assert s[0].label.fire is False and s[3].label.fire is True
    assert s[3].label.mask.dtype == np.bool_ and s[3].label.mask.shape == s[3].image.shape[:2]
    assert not ds.issues


def test_frame_masks_inconsistent_items_are_reported(tmp_path: Path) -> None:
    d = tmp_path / "vid" / "clip"
    fx.frame_mask_clip(d, n=5)
    (d / "masks" / "0009.png").write_bytes((d / "masks" / "0001.png").read_bytes())  # no image
    (d / "masks" / "0002.png").unlink()                                              # no mask
    import cv2
    cv2.imwrite(str(d / "masks" / "0003.png"), np.zeros((10, 10), np.uint8))          # size
    (d / "frames" / "0004.png").write_bytes(b"not an image")                         # unreadable
    ds = open_dataset(tmp_path / "vid")
    c = ds.clips[0]
    scan = {Path(i.path).name: i.problem for i in c.issues}
    assert "without an image" in scan["0009.png"]
    assert "without a mask" in scan["0002.png"]
    s = items(c)
    read = {Path(i.path).name: i.problem for i in c.read_issues}
    assert "differs from image" in read["0003.png"]
    assert "unreadable image" in read["0004.png"]
    # 0004 is skipped; 0002 and 0003 are processed but unlabelled
    assert [x.name for x in s] == ["0001", "0002", "0003", "0005"]
    assert [x.label is None for x in s] == [False, True, True, False]


def test_image_masks(tmp_path: Path) -> None:
    d = fx.image_masks(tmp_path)
    ds = open_dataset(tmp_path / "smoke-masks")
    (c,) = ds.clips
    assert c.layout == "image-masks" and not c.sequential and c.target == "smoke"
    assert len(items(c)) == 3 and all(x.label.mask is not None for x in items(c))
    assert detect_layout(d) == "image-masks"


def test_yolo_boxes(tmp_path: Path) -> None:
    fx.thermal_boxes(tmp_path)
    ds = open_dataset(tmp_path / "thermal-boxes")
    assert [c.name for c in ds.clips] == ["site-a", "site-b"]
    a = ds.clips[0]
    assert a.layout == "yolo-boxes" and a.planes == ("thermal",)
    s = items(a, "thermal")
    assert len(s) == 3
    assert s[0].label.boxes[0] == pytest.approx((20.0, 10.0, 10.0, 10.0))
    assert s[1].label.distractors[0] == pytest.approx((2.5, 2.0, 5.0, 4.0))
    assert s[0].ir.dtype == np.uint16          # raw16 is the IR array
    b = items(ds.clips[1], "thermal")
    assert b[0].ir.dtype == np.uint8           # no raw16: the 8-bit image
    with pytest.raises(Exception, match="no visible images"):
        items(a, "visible")


def test_yolo_malformed_lines_are_per_file(tmp_path: Path) -> None:
    d = fx.thermal_boxes(tmp_path) / "site-b"
    (d / "labels" / "cam_1.txt").write_text("1 0.5 0.5 0.2\n")
    (d / "labels" / "cam_2.txt").write_text("1 1.5 0.5 0.2 0.2\n")
    (d / "labels" / "orphan.txt").write_text("1 0.5 0.5 0.1 0.1\n")
    (d / "images" / "nolabel.jpeg").write_bytes((d / "images" / "cam_0.jpeg").read_bytes())
    c = open_dataset(d).clips[0]
    s = items(c, "thermal")
    assert [x.label is None for x in s] == [False, True, True]
    probs = {Path(i.path.split(":")[0]).name: i.problem for i in [*c.issues, *c.read_issues]}
    assert "expected 5 fields" in probs["cam_1.txt"]
    assert "normalised" in probs["cam_2.txt"]
    assert "without an image" in probs["orphan.txt"]
    assert "without a label" in probs["nolabel.jpeg"]


def test_furg_xml(tmp_path: Path) -> None:
    fx.furg(tmp_path, n=10)
    (c,) = open_dataset(tmp_path / "visible-fire-boxes").clips
    assert c.layout == "furg-xml" and c.sequential and len(c) == 10
    s = items(c)
    assert len(s) == 10
    assert s[0].label.fire is False and s[0].label.boxes == ()
    assert s[1].label.fire is True and len(s[1].label.boxes) == 1
    assert any("frame 10 is not in the video" in i.problem for i in c.issues)


def test_via_polygons(tmp_path: Path) -> None:
    d = fx.via(tmp_path)
    (d / "extra.jpg").write_bytes((d / "image_00000.jpg").read_bytes())
    (c,) = open_dataset(tmp_path / "smoke-polygons").clips
    assert c.key == "smoke-polygons/fesb/train" and c.layout == "via-polygons"
    assert c.target == "smoke" and len(c) == 3
    s = items(c)
    assert s[0].label.boxes == ((10.0, 5.0, 20.0, 20.0),)
    assert s[0].label.mask.sum() == 21 * 21
    assert any("not in via_region_data.json" in i.problem for i in c.issues)


def test_via_malformed_region(tmp_path: Path) -> None:
    import json
    d = fx.via(tmp_path)
    j = d / "via_region_data.json"
    data = json.loads(j.read_text())
    first = next(iter(data))
    data[first]["regions"][0]["shape_attributes"] = {"name": "spline"}
    j.write_text(json.dumps(data))
    c = open_dataset(d).clips[0]
    assert len(c) == 2
    assert any("unsupported region shape" in i.problem for i in c.issues)


def test_class_folders(tmp_path: Path) -> None:
    d = fx.class_folders(tmp_path)
    (d / "fire" / "broken.jpg").write_bytes(b"xx")
    (d / "fire" / "notes.txt").write_text("x")
    (c,) = open_dataset(tmp_path / "image-labels").clips
    assert c.layout == "class-folders" and c.scoring == "image"
    s = items(c)
    assert sorted(x.label.fire for x in s) == [False, False, True, True]
    probs = {Path(i.path).name: i.problem for i in [*c.issues, *c.read_issues]}
    assert "unreadable" in probs["broken.jpg"] and "not an image" in probs["notes.txt"]


def test_triplets_supply_ir(tmp_path: Path) -> None:
    fx.triplets(tmp_path)
    (tmp_path / "uav-rgb-thermal" / "broken").mkdir()
    (tmp_path / "uav-rgb-thermal" / "broken" / "rgb.jpg").write_bytes(b"")
    (c,) = open_dataset(tmp_path / "uav-rgb-thermal").clips
    assert c.layout == "thermal-triplets" and len(c) == 2
    assert any("incomplete triplet" in i.problem for i in c.issues)
    vis = items(c, "visible")
    th = items(c, "thermal")
    assert vis[0].ir.dtype == np.float32 and vis[0].ir.max() == 400.0   # Frame.ir = °C
    assert vis[0].label.plane == "thermal" and th[0].plane == "thermal"
    assert th[0].label.mask.sum() == 8 * 10
    assert vis[1].label is None                                         # no thermal_mask.png


def test_folder_of_folders_finds_every_layout(tmp_path: Path) -> None:
    fx.all_layouts(tmp_path)
    (tmp_path / "thermal-video").mkdir()
    (tmp_path / "thermal-video" / "x.mp4").write_bytes(b"")
    ds = open_dataset(tmp_path)
    layouts = {c.dataset: c.layout for c in ds.clips}
    assert layouts == {"visible-fire-video": "frame-masks", "smoke-masks": "image-masks",
                       "thermal-boxes": "yolo-boxes", "visible-fire-boxes": "furg-xml",
                       "smoke-polygons": "via-polygons", "image-labels": "class-folders",
                       "uav-rgb-thermal": "thermal-triplets"}
    assert any("no labels" in i.problem for i in ds.skipped)


# -------------------------------------------------------------------------- the real data


@pytest.mark.realdata
def test_real_visible_fire_video_counts() -> None:
    d = require_data("visible-fire-video")
    ds = open_dataset(d)
    counts = {c.name: len(c) for c in ds.clips}
    assert len(counts) == 8 and counts["visifire-01-controlled1"] == 260
    assert sum(counts.values()) == 1890
    assert not ds.issues
    s = next(iter(ds.clips[0].samples()))
    assert s.image.shape == (256, 400, 3) and s.label.mask.shape == (256, 400)


@pytest.mark.realdata
def test_real_furg_counts() -> None:
    (c,) = open_dataset(require_data("visible-fire-boxes", "furg-house6")).clips
    assert len(c) == 899                    # video frames
    assert sum(len(b) for b in c.boxes.values()) == 3662   # README of the source: 3,662 boxes
    assert len(c.boxes) == 900              # 900 XML entries: frame 899 has no video frame
    assert [i.path.rsplit("#", 1)[1] for i in c.issues] == ["frame-899"]


@pytest.mark.realdata
def test_real_thermal_boxes_counts() -> None:
    # as stills (--stills); by default each site is three camera sequences (test_sequences.py)
    ds = open_dataset(require_data("thermal-boxes"), sequences=False)
    counts = {c.name: len(c) for c in ds.clips}
    assert counts == {"flame-t-point-a": 360, "flame-t-point-b": 414, "flame-t-point-c": 480,
                      "flame-t-point-d": 360}
    assert sum(c.entries[k][2] is not None for c in ds.clips for k in range(len(c))) == 40
    assert not ds.issues


@pytest.mark.realdata
def test_real_other_layouts_counts() -> None:
    root = require_data()
    (sm,) = open_dataset(root / "smoke-masks").clips
    assert len(sm) == 24 and sm.target == "smoke"
    via = {c.name: len(c) for c in open_dataset(root / "smoke-polygons").clips}
    assert via == {"fesb/train": 27, "fesb/val": 1}      # val: one image is not in its JSON
    cls = {c.name: c for c in open_dataset(root / "image-labels").clips}
    assert {k: len(v) for k, v in cls.items()} == {"cair": 272, "forest250": 190,
                                                    "forest250-train": 1512}
    assert sum(p for _, p in cls["cair"].entries) == 50
    (tri,) = open_dataset(root / "uav-rgb-thermal").clips
    assert len(tri) == 6 and sum("mask" in p for _, p in tri.entries) == 3


@pytest.mark.realdata
def test_real_root_is_a_collection() -> None:
    ds = open_dataset(require_data())
    assert set(ds.datasets()) == {"visible-fire-video", "visible-fire-boxes", "thermal-boxes",
                                  "uav-rgb-thermal", "smoke-masks", "smoke-polygons",
                                  "image-labels", "fire-smoke-masks", "smoke-masks-synthetic"}
    skipped = {Path(i.path).name for i in ds.skipped}
    assert {"thermal-video", "smoke-video"} <= skipped
    assert any(n.startswith("fwi-checkerboard") for n in skipped)
