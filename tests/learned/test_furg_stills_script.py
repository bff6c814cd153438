"""``scripts/furg_stills.py``: a FURG video's labelled frames as a YOLO still folder the harness
reads as independent stills, with the same boxes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from firesight.eval.datasets import open_dataset
from firesight.eval.datasets.furg import furg_clips

from ..conftest import load_script
from ..eval.fixtures import furg


def test_labelled_frames_become_stills_with_the_same_boxes(tmp_path: Path) -> None:
    src = furg(tmp_path / "data", n=10)  # frames 0–9 labelled (and one past the end)
    out = tmp_path / "stills"
    mod = load_script("furg_stills")
    assert mod.main([str(src), "--out", str(out), "--step", "2"]) == 0
    video = furg_clips(src, "d", "house", "fire")[0]
    want = {s.name: s.label.boxes for s in video.samples("visible")
            if s.label is not None and s.index % 2 == 0}
    ds = open_dataset(out)
    clips = [c for c in ds.clips]
    assert len(clips) == 1 and not clips[0].sequential  # stills, not a video
    got = {s.name: s.label.boxes for s in clips[0].samples("visible")}
    assert sorted(got) == sorted(want) and len(got) == 5
    for k, boxes in want.items():
        assert len(got[k]) == len(boxes)
        for a, b in zip(got[k], boxes, strict=True):
            assert np.allclose(a, b, atol=0.01)  # YOLO's normalised numbers, 6 decimals
