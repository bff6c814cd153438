"""``yolo-boxes`` reader and the YOLO label parser."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from firesight.eval.datasets import open_dataset
from tests.eval import fixtures as fx
from tests.eval.datasets import items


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


def test_parse_yolo_known_answer_and_errors() -> None:
    from firesight.eval.datasets import YoloBox, parse_yolo
    from firesight.eval.datasets.yolo import YoloLineError

    boxes = parse_yolo("1 0.5 0.5 0.2 0.4\n\n0 0.1 0.2 0.05 0.1\n")
    assert boxes == [YoloBox(1, 0.5, 0.5, 0.2, 0.4), YoloBox(0, 0.1, 0.2, 0.05, 0.1)]
    assert boxes[0].pixels(100, 50) == pytest.approx((40.0, 15.0, 20.0, 20.0))
    assert boxes[0].pixel_grid(100, 50) == (40, 15, 20, 20)
    for bad, line, msg in (("1 0.5 0.5 0.2", 1, "expected 5 fields"),
                           ("1 0.5 0.5 0.2 0.2\nx 0.5 0.5 0.2 0.2", 2, "invalid literal"),
                           ("1 0.5 nan 0.2 0.2", 1, "non-finite"),
                           ("1 0.5 0.5 0 0.2", 1, "normalised")):
        with pytest.raises(YoloLineError, match=msg) as exc:
            parse_yolo(bad)
        assert exc.value.line == line


def test_read_yolo_names_the_file_and_line(tmp_path: Path) -> None:
    from firesight.errors import InputError
    from firesight.eval.datasets import read_yolo

    p = tmp_path / "a.txt"
    p.write_text("1 0.5 0.5 0.2 0.2\n1 2 0.5 0.2 0.2\n")
    with pytest.raises(InputError, match=r"a\.txt:2.*malformed YOLO line"):
        read_yolo(p)
    assert read_yolo(tmp_path / "none.txt", missing_ok=True) == []
    with pytest.raises(InputError, match="unreadable label file"):
        read_yolo(tmp_path / "none.txt")


@pytest.mark.parametrize(("w", "h", "n"), [(160, 120, 50), (320, 256, 50), (7, 5, 50)])
def test_grid_boxes_are_the_exact_boxes_rounded(w: int, h: int, n: int) -> None:
    """The pixel-grid conversion never moves a box by more than a pixel from the exact one."""
    from firesight.eval.datasets import YoloBox

    rng = np.random.default_rng(w)
    for xc, yc, bw, bh in rng.uniform(0.02, 0.98, (n, 4)) * [1, 1, 0.5, 0.5]:
        b = YoloBox(1, xc, yc, bw, bh)
        ex, gr = b.pixels(w, h), b.pixel_grid(w, h)
        assert all(abs(a - g) <= 1.0 for a, g in zip(ex[:2], gr[:2], strict=True))
        assert gr[2] == max(1, round(ex[2])) and gr[3] == max(1, round(ex[3]))
