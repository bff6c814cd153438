"""``furg-xml`` reader."""

from __future__ import annotations

from pathlib import Path

from firesight.eval.datasets import open_dataset
from tests.eval import fixtures as fx
from tests.eval.datasets import items


def test_furg_xml(tmp_path: Path) -> None:
    fx.furg(tmp_path, n=10)
    (c,) = open_dataset(tmp_path / "visible-fire-boxes").clips
    assert c.layout == "furg-xml" and c.sequential and len(c) == 10
    s = items(c)
    assert len(s) == 10
    assert s[0].label.fire is False and s[0].label.boxes == ()
    assert s[1].label.fire is True and len(s[1].label.boxes) == 1
    assert any("frame 10 is not in the video" in i.problem for i in c.issues)
