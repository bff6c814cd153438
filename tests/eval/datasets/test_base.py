"""The shared reader base: file readers, the one grey → RGB helper, ``Clip`` boilerplate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from firesight.errors import InputError
from firesight.eval.datasets import (
    LAYOUTS,
    Clip,
    grey_to_rgb,
    minmax_u8,
    read_mask,
    read_mask_any_channel,
)
from firesight.io.sinks import write_png
from firesight.ir.thermal import gray_to_rgb


def test_grey_to_rgb_is_the_thermal_helper_of_a_truncating_minmax_scale() -> None:
    a = np.array([[0.0, 1.0], [2.0, 4.0]], np.float32)
    assert minmax_u8(a).tolist() == [[0, 63], [127, 255]]       # ⌊v · 255 / 4⌋, truncated
    assert np.array_equal(grey_to_rgb(a), gray_to_rgb(minmax_u8(a)))
    u = np.array([[3, 200]], np.uint8)
    assert minmax_u8(u) is u and grey_to_rgb(u)[0, 1].tolist() == [200, 200, 200]
    assert not minmax_u8(np.full((2, 2), 7.0)).any()            # constant: all 0
    assert minmax_u8(np.array([[np.nan, 1.0, 3.0]])).tolist() == [[0, 85, 255]]


def test_mask_readers(tmp_path: Path) -> None:
    m = np.array([[0, 1, 127, 128, 255]], np.uint8)
    write_png(tmp_path / "m.png", m)
    assert read_mask(tmp_path / "m.png").tolist() == [[False, False, False, True, True]]
    assert read_mask(tmp_path / "m.png", threshold=0).tolist() == [[False, True, True, True,
                                                                    True]]
    assert read_mask_any_channel(tmp_path / "m.png").tolist() == [[False, True, True, True,
                                                                   True]]
    with pytest.raises(InputError, match="not a readable image"):
        read_mask(tmp_path / "missing.png")


def test_every_layout_shares_the_base() -> None:
    assert set(LAYOUTS) == {"frame-masks", "image-masks", "yolo-boxes", "furg-xml",
                            "via-polygons", "class-folders", "thermal-triplets"}
    for name, cls in LAYOUTS.items():
        assert issubclass(cls, Clip) and cls.layout == name
        assert cls.scoring in ("pixel", "box", "image")
