"""``frame-masks`` and ``image-masks`` readers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from firesight.eval.datasets import detect_layout, open_dataset
from tests.eval import fixtures as fx
from tests.eval.datasets import items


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


def test_synthetic_sets_below_the_root_are_skipped_not_scored(tmp_path: Path) -> None:
    """The shared data's synthetic smoke composites are training material: a walk over a folder
    of datasets lists them as skipped; given as the dataset itself, they are read."""
    fx.image_masks(tmp_path / "data" / "smoke-masks-synthetic")
    fx.image_masks(tmp_path / "data" / "real")
    ds = open_dataset(tmp_path / "data")
    assert len(ds.clips) == 1 and "synthetic" not in str(ds.clips[0].root.relative_to(tmp_path))
    assert any("synthetic" in i.problem and "smoke-masks-synthetic" in i.path
               for i in ds.skipped)
    (c,) = open_dataset(tmp_path / "data" / "smoke-masks-synthetic").clips
    assert len(c) == 3
