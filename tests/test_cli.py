"""End-to-end runs of the ``firesight`` command: generated clips and, when present, real ones."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import jsonschema
import numpy as np
import pytest

import firesight
from firesight.cli import main
from firesight.io.sinks import write_png
from firesight.synth import render_clip
from tests.conftest import require_data

SCHEMA = json.loads(
    (Path(firesight.__file__).parent / "schemas" / "detections.schema.json").read_text()
)


def make_clip(folder: Path, n: int = 20) -> np.ndarray:
    clip = render_clip(n_frames=n, size=(96, 160), fire_start=2)
    folder.mkdir(parents=True)
    for k, img in enumerate(clip.frames):
        write_png(folder / f"{k + 1:04d}.png", img)
    return clip.masks


def read_records(path: Path) -> list[dict]:
    records = [json.loads(line) for line in path.read_text().splitlines()]
    for r in records:
        jsonschema.validate(r, SCHEMA)
    return records


@pytest.mark.parametrize("method", ["colour", "rule:lab-thesis", "rule:celik"])
def test_detect_on_generated_clip(tmp_path, method, capsys):
    truth = make_clip(tmp_path / "clip")
    out = tmp_path / "out"
    code = main(["detect", str(tmp_path / "clip"), "--out", str(out), "--method", method,
                 "--save-masks", "--no-progress"])
    assert code == 0
    records = read_records(out / "detections.jsonl")
    assert [r["frame"] for r in records] == list(range(20))
    assert {r["source"] for r in records} == {"clip"}
    masks = sorted((out / "masks").glob("*.png"))
    assert [m.stem for m in masks] == [f"{k + 1:04d}" for k in range(20)]
    m = cv2.imread(str(masks[10]), cv2.IMREAD_GRAYSCALE)
    assert m.shape == truth[10].shape and set(np.unique(m)) <= {0, 255}
    inter = ((m > 0) & truth[10]).sum()
    assert inter > 0.5 * truth[10].sum()  # finds the synthetic fire
    assert (out / "annotated.mp4").stat().st_size > 1000
    if method == "colour":
        assert any(r["alarm"] for r in records) and not records[0]["alarm"]
    assert "outputs in" in capsys.readouterr().out


def test_raw_rule_masks_are_exactly_the_rule(tmp_path):
    from firesight.color.rules import get_rule
    from firesight.io import read_image

    make_clip(tmp_path / "clip", n=4)
    out = tmp_path / "o"
    assert main(["detect", str(tmp_path / "clip"), "--out", str(out), "--method",
                 "rule:lab-thesis", "--save-masks", "--no-video", "--no-progress"]) == 0
    for k in range(1, 5):
        img = read_image(tmp_path / "clip" / f"{k:04d}.png")
        saved = cv2.imread(str(out / "masks" / f"{k:04d}.png"), cv2.IMREAD_GRAYSCALE) > 0
        np.testing.assert_array_equal(saved, get_rule("lab-thesis")(img))


def test_video_input_and_frame_names(tmp_path):
    clip = render_clip(n_frames=8, size=(64, 96), fire_start=0)
    vw = cv2.VideoWriter(str(tmp_path / "v.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10, (96, 64))
    for f in clip.frames:
        vw.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    vw.release()
    out = tmp_path / "o"
    assert main(["detect", str(tmp_path / "v.avi"), "--out", str(out), "--save-masks",
                 "--no-progress"]) == 0
    recs = read_records(out / "detections.jsonl")
    assert len(recs) == 8 and recs[0]["source"] == "v.avi"
    assert recs[2]["t"] == pytest.approx(0.2)
    assert (out / "masks" / "000007.png").exists()


@pytest.mark.parametrize(
    "args,match",
    [
        (["detect", "/no/such/clip", "--out", "X"], "no such file or folder"),
        (["detect", "SRC", "--out", "X", "--method", "rule:nope"], "unknown colour rule"),
        (["detect", "SRC", "--out", "X", "--method", "nope"], "unknown method"),
    ],
)
def test_bad_input_is_one_line_and_nonzero(tmp_path, capsys, args, match):
    make_clip(tmp_path / "clip", n=2)
    args = [a.replace("SRC", str(tmp_path / "clip")).replace("X", str(tmp_path / "o"))
            for a in args]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("firesight: error:") and match in err and "\n" not in err


def test_bad_config_names_the_key(tmp_path, capsys):
    make_clip(tmp_path / "clip", n=2)
    cfg = tmp_path / "c.toml"
    cfg.write_text("[opening]\nsizee = 3\n")
    assert main(["detect", str(tmp_path / "clip"), "--out", str(tmp_path / "o"),
                 "--config", str(cfg)]) == 2
    assert "opening.sizee" in capsys.readouterr().err


def test_corrupt_frame_mid_folder_keeps_earlier_outputs(tmp_path, capsys):
    make_clip(tmp_path / "clip", n=6)
    (tmp_path / "clip" / "0004.png").write_bytes(b"broken")
    out = tmp_path / "o"
    assert main(["detect", str(tmp_path / "clip"), "--out", str(out), "--no-progress",
                 "--no-video"]) == 2
    assert "0004.png" in capsys.readouterr().err
    assert len(read_records(out / "detections.jsonl")) == 3  # flushed before the bad frame
    assert main(["detect", str(tmp_path / "clip"), "--out", str(out), "--no-progress",
                 "--no-video", "--skip-bad-frames"]) == 0
    assert len(read_records(out / "detections.jsonl")) == 5


def test_console_script_and_demo(tmp_path):
    """``firesight demo`` flies the lab mission: the fire is detected, confirmed after the three
    hovers and geolocated within 0.2 m (issue 7 targets)."""
    exe = Path(sys.executable).parent / "firesight"
    res = subprocess.run([str(exe), "demo", "--out", str(tmp_path / "d")], capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "geolocation error" in res.stdout and "trajectory:" in res.stdout
    summary = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert summary["alarms"] == 1 and summary["false_alarms"] == 0
    assert summary["geolocation_error_m"][0] < 0.2
    assert summary["hover_rms_m"] < 0.1
    recs = [json.loads(x) for x in (tmp_path / "d" / "mission.jsonl").read_text().splitlines()]
    assert sum(r["type"] == "hover" for r in recs) == 3
    assert (tmp_path / "d" / "onboard.mp4").stat().st_size > 0


@pytest.mark.realdata
def test_detect_on_real_clip(tmp_path):
    clip = require_data("visible-fire-video", "visifire-04-forest1")
    frames = sorted((clip / "frames").glob("*.jpg"))
    out = tmp_path / "o"
    assert main(["detect", str(clip / "frames"), "--out", str(out), "--method", "colour",
                 "--save-masks", "--no-video", "--no-progress"]) == 0
    recs = read_records(out / "detections.jsonl")
    assert len(recs) == len(frames)
    assert {r["source"] for r in recs} == {"visifire-04-forest1"}
    masks = sorted((out / "masks").glob("*.png"))
    assert [m.stem for m in masks] == [f.stem for f in frames]
    # the colour method finds most of the labelled fire on this forest clip
    tp = fn = 0
    for f in frames[::20]:
        gt = cv2.imread(str(clip / "masks" / f"{f.stem}.png"), cv2.IMREAD_GRAYSCALE) > 127
        pred = cv2.imread(str(out / "masks" / f"{f.stem}.png"), cv2.IMREAD_GRAYSCALE) > 127
        tp += (gt & pred).sum()
        fn += (gt & ~pred).sum()
    assert tp / (tp + fn) > 0.5
    assert any(r["alarm"] for r in recs)
