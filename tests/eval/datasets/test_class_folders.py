"""``class-folders`` reader."""

from __future__ import annotations

from pathlib import Path

from firesight.eval.datasets import open_dataset
from tests.eval import fixtures as fx
from tests.eval.datasets import items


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
