"""End-to-end ``firesight eval`` and ``firesight batch`` runs on small fixtures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from firesight.cli import main
from firesight.eval import metrics as M
from firesight.eval.datasets import open_dataset, read_mask
from firesight.eval.report import build_metrics, write_report
from firesight.eval.runner import plan_tasks, run_tasks
from firesight.io.sinks import write_png
from firesight.synth import render_clip
from tests.conftest import require_data
from tests.eval import fixtures as fx


def test_eval_all_layouts_report(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    data = fx.all_layouts(tmp_path / "data")
    out = tmp_path / "out"
    rc = main(["eval", str(data), "--methods", "colour", "--out", str(out), "--scheduler",
               "serial", "--no-progress"])
    assert rc == 0
    doc = json.loads((out / "metrics.json").read_text())
    by = {(e["dataset"], e["clip"]): e for e in doc["entries"]}
    # the colour (visible, fire) method: fire sets in the visible plane; smoke sets and the
    # thermal-only YOLO set are listed as not applicable
    assert set(by) == {("visible-fire-video", "clip-01"), ("visible-fire-video", "clip-02"),
                       ("visible-fire-boxes", "house"), ("image-labels", "set"),
                       ("uav-rgb-thermal", "uav-rgb-thermal")}
    assert by[("visible-fire-video", "clip-01")]["scoring"] == "pixel"
    assert by[("visible-fire-boxes", "house")]["scoring"] == "box"
    assert by[("image-labels", "set")]["scoring"] == "image"
    # triplet labels are in the thermal plane: a visible method is scored per image only
    assert by[("uav-rgb-thermal", "uav-rgb-thermal")]["scoring"] == "image"
    na = " ".join(i["path"] + i["problem"] for i in doc["not_applicable"])
    assert "smoke-masks" in na and "thermal-boxes" in na and "detects fire" in na
    assert any("frame 10 is not in the video" in i["problem"] for i in doc["issues"])
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and "data:image/jpeg;base64," in html
    assert "src='figures" not in html                # self-contained
    assert "Gallery" in html and "Per-frame panels" in html and "Precision" in html
    md = (out / "report.md").read_text()
    assert "| colour |" in md and "Dataset issues" in md


def test_pixel_metrics_match_an_independent_computation(tmp_path: Path) -> None:
    """metrics.json agrees with counts recomputed from the saved masks of `firesight detect`."""
    clip_dir = tmp_path / "vid" / "c1"
    fx.frame_mask_clip(clip_dir, n=10)
    out = tmp_path / "out"
    assert main(["eval", str(tmp_path / "vid"), "--methods", "colour", "--out", str(out),
                 "--scheduler", "serial", "--no-progress", "--save-masks"]) == 0
    entry = json.loads((out / "metrics.json").read_text())["entries"][0]
    det = tmp_path / "det"
    assert main(["detect", str(clip_dir / "frames"), "--out", str(det), "--method", "colour",
                 "--save-masks", "--no-video", "--no-progress"]) == 0
    saved = out / "masks" / "colour" / "vid" / "c1"
    assert sorted(p.name for p in saved.iterdir()) == sorted(
        p.name for p in (clip_dir / "masks").iterdir())
    tp = fp = fn = tn = 0
    f1s = []
    frames = {"tp": 0, "fp": 0, "fn": 0, "tn": 0}
    for m in sorted((clip_dir / "masks").iterdir()):
        p = read_mask(det / "masks" / m.name)
        assert np.array_equal(p, read_mask(saved / m.name))   # eval's masks = detect's
        g = read_mask(m)
        key = ("t" if p.any() == g.any() else "f") + ("p" if p.any() else "n")
        frames[key] += 1
        a, b, c = int((p & g).sum()), int((p & ~g).sum()), int((~p & g).sum())
        d = p.size - a - b - c
        tp, fp, fn, tn = tp + a, fp + b, fn + c, tn + d
        if a + b + c:
            f1s.append(2 * a / (2 * a + b + c))
    assert entry["pixel"]["counts"] == {"tp": tp, "fp": fp, "fn": fn, "tn": tn}
    assert {k: entry["frame"][k] for k in frames} == frames
    assert entry["pixel"]["pooled"]["f1"] == pytest.approx(2 * tp / (2 * tp + fp + fn))
    assert entry["pixel"]["per_frame_mean"]["f1"] == pytest.approx(np.mean(f1s))
    assert entry["pixel"]["pooled"]["mcc"] == pytest.approx(
        M.mcc(M.Counts(tp, fp, fn, tn)))


def test_alarm_metrics_on_a_clip_with_known_fire_onset(tmp_path: Path) -> None:
    d = tmp_path / "vid" / "c"
    fx.frame_mask_clip(d, n=20, fire_start=6)
    (c,) = open_dataset(tmp_path / "vid").clips
    tasks, _ = plan_tasks([c], ["colour"])
    (res,), _, _ = run_tasks(tasks, tmp_path / "o", scheduler="serial", progress=False)
    frames = res.frames
    first_fire = next(k for k, f in enumerate(frames) if f.label)
    assert first_fire == 6
    first_alarm = next(k for k, f in enumerate(frames) if f.alarm and k >= first_fire)
    assert res.scores.alarm.frames_to_first_alarm == first_alarm - first_fire
    assert res.scores.alarm.fire_free_frames == 6


def test_malformed_dataset_gives_per_file_errors(tmp_path: Path) -> None:
    d = tmp_path / "vid" / "c"
    fx.frame_mask_clip(d, n=6)
    (d / "frames" / "0003.png").write_bytes(b"garbage")
    (d / "masks" / "0099.png").write_bytes(b"garbage")
    write_png(d / "masks" / "0004.png", np.zeros((5, 5), np.uint8))
    out = tmp_path / "out"
    assert main(["eval", str(tmp_path / "vid"), "--methods", "colour", "--out", str(out),
                 "--scheduler", "serial", "--no-progress"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    probs = {Path(i["path"]).name: i["problem"] for i in doc["issues"]}
    assert "unreadable image" in probs["0003.png"]
    assert "without an image" in probs["0099.png"]
    assert "differs from image" in probs["0004.png"]
    e = doc["entries"][0]
    assert e["frames"] == 5 and e["labelled"] == 4
    assert "0003.png" in (out / "report.html").read_text()


def test_no_labelled_clips_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "empty").mkdir()
    write_png(tmp_path / "empty" / "a.png", np.zeros((4, 4, 3), np.uint8))
    assert main(["eval", str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 2
    assert "no labelled clips" in capsys.readouterr().err


def test_unknown_method_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    fx.frame_mask_clip(tmp_path / "v" / "c", n=3)
    assert main(["eval", str(tmp_path / "v"), "--methods", "nope", "--out",
                 str(tmp_path / "o")]) == 2
    assert "unknown method" in capsys.readouterr().err


def test_report_of_a_score_map_method_has_pixel_pr(tmp_path: Path) -> None:
    from firesight.eval.scoring import evaluate_clip

    fx.frame_mask_clip(tmp_path / "v" / "c", n=4)
    (c,) = open_dataset(tmp_path / "v").clips
    from firesight.methods import registry as reg
    from firesight.methods.colour import ColourDetector

    class Scored(ColourDetector):
        def process(self, frame):  # noqa: ANN001, ANN202
            r = super().process(frame)
            r.stages["score"] = frame.image[..., 0].astype(np.float32) / 255
            return r

    reg.register_method("test-scored", Scored)
    res = evaluate_clip("test-scored", c)
    assert sum(res.score_hist[0]) == sum(int(s.px.tp + s.px.fn) for s in res.frames)
    doc = build_metrics([res])
    write_report(tmp_path / "o", [res], doc)
    assert (tmp_path / "o" / "figures" / "pr-pixel-test-scored-v.png").is_file()


def test_batch_over_videos_and_folders_resumes(tmp_path: Path) -> None:
    import cv2

    clip = render_clip(n_frames=8, size=(48, 64), fire_start=1)
    vids = tmp_path / "in"
    vids.mkdir()
    w = cv2.VideoWriter(str(vids / "a.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    for f in clip.frames:
        w.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    w.release()
    folder = tmp_path / "clipb" / "frames"
    folder.mkdir(parents=True)
    for k, f in enumerate(clip.frames):
        write_png(folder / f"{k:04d}.png", f)
    out = tmp_path / "out"
    args = ["batch", str(vids), str(tmp_path / "clipb"), "--out", str(out), "--scheduler",
            "serial", "--no-progress"]
    assert main(args) == 0
    doc = json.loads((out / "batch.json").read_text())
    assert [Path(i["out"]).name for i in doc["inputs"]] == ["a", "clipb"]
    assert all(i["summary"]["frames"] == 8 for i in doc["inputs"])
    lines = (out / "a" / "detections.jsonl").read_text().splitlines()
    assert len(lines) == 8
    stamp = (out / "a" / "summary.json").stat().st_mtime_ns
    assert main(args) == 0                       # finished inputs are not redone
    assert (out / "a" / "summary.json").stat().st_mtime_ns == stamp
    assert not list(out.glob("*.partial"))


def test_batch_bad_input_is_reported(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "bad.mp4").write_bytes(b"not a video")
    out = tmp_path / "out"
    rc = main(["batch", str(tmp_path / "bad.mp4"), "--out", str(out), "--scheduler", "serial",
               "--no-progress", "--retries", "0"])
    assert rc == 1
    doc = json.loads((out / "batch.json").read_text())
    assert "bad.mp4" in doc["inputs"][0]["error"]


@pytest.mark.realdata
def test_real_eval_one_clip(tmp_path: Path) -> None:
    d = require_data("visible-fire-video", "visifire-04-forest1")
    out = tmp_path / "o"
    assert main(["eval", str(d), "--methods", "rule:rgb", "--out", str(out), "--scheduler",
                 "serial", "--no-progress", "--max-frames", "30"]) == 0
    (e,) = json.loads((out / "metrics.json").read_text())["entries"]
    assert e["frames"] == 30 and e["labelled"] == 30 and e["fire_frames"] == 30
    assert 0.0 < e["pixel"]["pooled"]["f1"] < 1.0
