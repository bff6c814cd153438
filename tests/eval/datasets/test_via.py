"""``via-polygons`` reader."""

from __future__ import annotations

from pathlib import Path

from firesight.eval.datasets import open_dataset
from tests.eval import fixtures as fx
from tests.eval.datasets import items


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
