"""Every reader on a small fixture laid out like the real data, and on the real folders."""

from __future__ import annotations

from pathlib import Path

import pytest

from firesight.eval.datasets import open_dataset
from tests.conftest import require_data
from tests.eval import fixtures as fx


def items(clip, plane="visible"):
    return list(clip.samples(plane))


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
                                  "image-labels", "fire-smoke-masks"}
    skipped = {Path(i.path).name for i in ds.skipped}
    assert {"thermal-video", "smoke-video", "smoke-masks-synthetic"} <= skipped
    assert any(n.startswith("fwi-checkerboard") for n in skipped)
