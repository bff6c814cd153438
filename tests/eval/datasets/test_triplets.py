"""``thermal-triplets`` reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from firesight.eval.datasets import open_dataset
from tests.eval import fixtures as fx
from tests.eval.datasets import items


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
