"""``motion-clips`` / ``motion-warp`` / ``motion-breakdown`` on a fixture video."""

from __future__ import annotations

from pathlib import Path

import pytest

from firesight.cli import main
from firesight.eval import metrics as M
from firesight.eval.protocols.motion import labelled_clips, load_clip, score
from firesight.methods.registry import make_detector
from firesight.types import Frame
from tests.eval import fixtures as fx


@pytest.fixture
def video(tmp_path: Path) -> Path:
    d = fx.visible_fire_video(tmp_path, clips=2, n=8)
    (d / "clip-02" / "masks" / "0003.png").unlink()      # an unlabelled frame is not run
    return d


def test_load_clip_takes_the_labelled_frames_of_the_first_limit(video: Path) -> None:
    a, b = labelled_clips(video)
    assert [c.name for c in labelled_clips(video, ["clip-02"])] == ["clip-02"]
    imgs, masks = load_clip(a, 5)
    assert len(imgs) == len(masks) == 5
    imgs, masks = load_clip(b, 5)
    assert len(imgs) == 4 and masks[0].dtype == bool


def test_score_sums_pixel_counts_over_the_clip(video: Path) -> None:
    (clip,) = labelled_clips(video, ["clip-01"])
    imgs, masks = load_clip(clip)
    got = score("colour", imgs, masks, clip.name)
    det = make_detector("colour")
    want = M.Counts()
    for k, (img, gt) in enumerate(zip(imgs, masks, strict=True)):
        want = want + M.pixel_counts(det.process(Frame(img, k, k / 15, "", "")).mask, gt)
    assert got == want and got.tp > 0


def test_cli_table(video: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["eval", "--protocol", "motion-clips", "--data", str(video), "--methods",
                 "colour", "rule:rgb"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "| clip | colour P / R | rule:rgb P / R |"
    assert [ln.split(" | ")[0] for ln in out[2:]] == ["| clip-01", "| clip-02", "| **all**",
                                                      "| vs colour"]
    assert "2/2 clips" in out[-1] or "clips more precise" in out[-1]
    assert main(["eval", "--protocol", "motion-warp", "--data", str(video), "--methods",
                 "colour", "--limit", "4"]) == 0
    assert "| clip-01 |" in capsys.readouterr().out


def test_breakdown_cli(video: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["eval", "--protocol", "motion-breakdown", "--data", str(video),
                 "--limit", "6"]) == 0
    rows = capsys.readouterr().out.splitlines()[2:]
    assert len(rows) == 2 and all(r.count(" / ") == 3 for r in rows)
