"""`firesight detect --method learned*` end to end, and the masks it writes vs the runtime."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import jsonschema
import numpy as np
import pytest

import firesight
from firesight.cli import main
from firesight.io.sinks import write_png
from firesight.learned.runtime import SegmentationModel
from firesight.methods.registry import make_detector
from firesight.synth import render_clip
from firesight.types import Frame

SCHEMA = json.loads(
    (Path(firesight.__file__).parent / "schemas" / "detections.schema.json").read_text())


def _write_clip(clip, tmp_path: Path) -> Path:
    """The clip's frames as a PNG folder ``tmp_path/clip`` (0001.png, …)."""
    src = tmp_path / "clip"
    src.mkdir()
    for k, img in enumerate(clip.frames):
        write_png(src / f"{k + 1:04d}.png", img)
    return src


@pytest.mark.parametrize("method,kinds", [("learned", {"fire"}),
                                          ("learned-fire-smoke", {"fire", "smoke"})])
def test_detect_cli_with_learned(tmp_path: Path, method: str, kinds: set[str]) -> None:
    clip = render_clip(n_frames=6, size=(90, 150), fire_start=1)
    src, out = _write_clip(clip, tmp_path), tmp_path / "out"
    assert main(["detect", str(src), "--out", str(out), "--method", method, "--save-masks",
                 "--no-progress", "--no-video"]) == 0
    records = [json.loads(x) for x in (out / "detections.jsonl").read_text().splitlines()]
    assert [r["frame"] for r in records] == list(range(6))
    for r in records:
        jsonschema.validate(r, SCHEMA)
        assert {d["kind"] for d in r["detections"]} <= kinds
    seg = SegmentationModel()
    # the candidate thresholds of the method (fire: the verifier's, below the network's own;
    # on video inside the hold in time its lower hold_candidate)
    det = make_detector(method)
    thresholds = dict(det.thresholds)
    assert thresholds["fire"] < seg.info.thresholds["fire"]
    low = det.config.learned.fire_verifier_hold_candidate
    assert 0 < low < thresholds["fire"]
    thresholds["fire"] = low
    for k in range(6):
        m = cv2.imread(str(out / "masks" / f"{k + 1:04d}.png"), cv2.IMREAD_GRAYSCALE) > 0
        p = seg.probabilities(clip.frames[k]).maps
        # fire's map as the method sees it: inside the held region, small pieces are rerun
        # enlarged (fire_verifier_hold_zoom), which can only raise it
        fire = det.process(Frame(np.asarray(clip.frames[k]), k, k / 25, "clip")).stages["score"]
        assert (fire >= p["fire"]).all()
        p["fire"] = fire
        cand = np.zeros(m.shape, bool)
        for c in kinds:
            cand |= p[c] >= thresholds[c]
        assert m.shape == (90, 150) and not (m & ~cand).any()  # the tail only removes


def test_harness_scores_learned_and_learned_smoke_on_class_masks(tmp_path: Path) -> None:
    from firesight.eval.datasets import open_dataset
    from firesight.eval.runner import plan_tasks
    from firesight.eval.scoring import evaluate_clip
    from tests.eval.test_layouts_class_yolo import class_mask_set

    class_mask_set(tmp_path)
    clips = open_dataset(tmp_path / "fire-smoke-masks").clips
    tasks, skipped = plan_tasks(clips, ["learned", "learned-smoke"])
    # learned's smoke labels also go to its other smoke companion, learned-plume
    assert sorted((t.method, t.clip.target) for t in tasks) == [
        ("learned", "fire"), ("learned-plume", "smoke"), ("learned-smoke", "smoke")]
    assert len(skipped) == 2  # each method on the other kind's clip: not applicable
    for t in tasks:
        out = evaluate_clip(t.method, t.clip, plane="visible", images=False).to_json()
        assert out["pixel"]["frames"] == 3 and "box" in out
        assert sum(out["score_hist"]["pos"]) == int(out["pixel"]["counts"]["tp"]
                                                    + out["pixel"]["counts"]["fn"])


def test_detect_cli_with_learned_fire_plume(tmp_path: Path) -> None:
    """Two model files in one run: fire from the shared network, smoke from the plume network
    at the preset's ¾ input scale; the written mask holds only candidates of either."""
    from firesight.learned.model_file import PLUME_MODEL

    clip = render_clip(n_frames=4, size=(90, 150), fire_start=1)
    src, out = _write_clip(clip, tmp_path), tmp_path / "out"
    assert main(["detect", str(src), "--out", str(out), "--method", "learned-fire-plume",
                 "--save-masks", "--no-progress", "--no-video"]) == 0
    records = [json.loads(x) for x in (out / "detections.jsonl").read_text().splitlines()]
    assert [r["frame"] for r in records] == list(range(4))
    for r in records:
        jsonschema.validate(r, SCHEMA)
        assert {d["kind"] for d in r["detections"]} <= {"fire", "smoke"}
    fire, plume = SegmentationModel(), SegmentationModel(PLUME_MODEL)
    # the fire candidates' lowest threshold: inside the hold in time
    det = make_detector("learned-fire-plume")
    low = det.config.learned.fire_verifier_hold_candidate
    for k in range(4):
        m = cv2.imread(str(out / "masks" / f"{k + 1:04d}.png"), cv2.IMREAD_GRAYSCALE) > 0
        # fire's map as the method sees it (the held region's zoom can only raise it)
        p = det.process(Frame(np.asarray(clip.frames[k]), k, k / 25, "clip")).stages["score"]
        assert (p >= fire.probabilities(clip.frames[k], ("fire",)).maps["fire"]).all()
        cand = p >= low
        cand |= plume.probabilities(clip.frames[k], ("smoke",), scale=0.75).maps["smoke"] >= \
            plume.info.thresholds["smoke"]
        assert m.shape == (90, 150) and not (m & ~cand).any()


def test_detect_stills_judges_each_image_alone(tmp_path: Path, capsys) -> None:
    """``--stills``: every written mask is what a fresh `learned` detector gives that image
    alone (no hold in time, no tracking from the image before)."""
    from firesight.types import Frame

    clip = render_clip(n_frames=5, size=(90, 150), fire_start=1)
    src, out = _write_clip(clip, tmp_path), tmp_path / "out"
    assert main(["detect", str(src), "--out", str(out), "--method", "learned", "--stills",
                 "--save-masks", "--no-progress", "--no-video"]) == 0
    assert "stills" in capsys.readouterr().out
    for k in range(5):
        m = cv2.imread(str(out / "masks" / f"{k + 1:04d}.png"), cv2.IMREAD_GRAYSCALE) > 0
        alone = make_detector("learned").process(Frame(clip.frames[k], 0, 0.0, "x")).mask
        assert np.array_equal(m, alone)
