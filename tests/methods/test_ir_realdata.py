"""Method ``ir`` end to end: the CLI on thermal sources, and a FLAME-T site (real data)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from firesight.cli import main
from tests.conftest import require_data
from tests.ir.test_hot_motion import scene


def test_cli_ir_on_16_bit_folder(tmp_path):
    frames, _, blob = scene(n=6)
    folder = tmp_path / "th"
    folder.mkdir()
    for k, f in enumerate(frames):  # as radiometric counts
        cv2.imwrite(str(folder / f"{k:03d}.tiff"), (f.astype(np.uint16) * 40 + 2000))
    cfg = tmp_path / "c.toml"
    cfg.write_text('[ir]\ndecision = "blob"\ncounts_range = [2000, 12200]\n')
    out = tmp_path / "out"
    assert main(["detect", str(folder), "--method", "ir", "--config", str(cfg), "--out",
                 str(out), "--save-masks", "--no-progress"]) == 0
    recs = [json.loads(x) for x in (out / "detections.jsonl").read_text().splitlines()]
    assert len(recs) == 6 and not recs[0]["detections"]  # no flow on the first frame
    assert all(len(r["detections"]) == 1 for r in recs[1:])
    m = cv2.imread(str(out / "masks" / "005.png"), cv2.IMREAD_GRAYSCALE) > 0
    assert m[blob].mean() > 0.8 and m.sum() < np.pi * 18**2  # the blob (radius ≤ 17) only
    assert not m[40:70, 30:60].any()  # the rigid square is gone


@pytest.mark.realdata
def test_cli_ir_on_raw16(tmp_path):
    raw = require_data("thermal-boxes", "flame-t-point-a", "raw16")
    out = tmp_path / "out"
    assert main(["detect", str(raw), "--method", "ir", "--out", str(out), "--max-frames", "4",
                 "--save-masks", "--no-progress", "--no-video"]) == 0
    masks = sorted((out / "masks").glob("*.png"))
    assert len(masks) == 4
    assert cv2.imread(str(masks[0]), cv2.IMREAD_GRAYSCALE).shape == (256, 320)


def test_cli_ir_on_paired_source_reports_in_thermal_plane(tmp_path):
    frames, _, blob = scene(n=4)
    (tmp_path / "vis").mkdir()
    (tmp_path / "th").mkdir()
    for k, f in enumerate(frames):
        cv2.imwrite(str(tmp_path / "vis" / f"{k:03d}.png"), np.zeros((300, 400, 3), np.uint8))
        cv2.imwrite(str(tmp_path / "th" / f"{k:03d}.png"), f)
    out = tmp_path / "out"
    assert main(["detect", str(tmp_path / "vis"), "--ir", str(tmp_path / "th"), "--method", "ir",
                 "--out", str(out), "--save-masks", "--no-progress", "--no-video"]) == 0
    m = cv2.imread(str(out / "masks" / "003.png"), cv2.IMREAD_GRAYSCALE)
    assert m.shape == frames[0].shape
