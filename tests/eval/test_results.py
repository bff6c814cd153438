"""Typed results: the JSON they write is what they read back; stale files are recomputed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from firesight.eval.datasets import open_dataset
from firesight.eval.report import build_metrics
from firesight.eval.results import ClipResult, FrameScore
from firesight.eval.runner import load_done, plan_tasks, run_tasks
from firesight.eval.scoring import evaluate_clip, summarise
from tests.eval import fixtures as fx


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("data")
    fx.visible_fire_video(root, clips=1, n=8)
    fx.thermal_boxes(root)
    return root


def test_clip_result_round_trips_through_its_json(data: Path) -> None:
    ds = open_dataset(data)
    video = next(c for c in ds.clips if c.layout == "frame-masks")
    boxes = next(c for c in ds.clips if c.layout == "yolo-boxes")
    for clip, method, plane in ((boxes, "ir-otsu", "thermal"), (video, "colour", "visible")):
        res = evaluate_clip(method, clip, plane=plane)
        js = res.to_json()
        back = ClipResult.from_json(json.loads(json.dumps(js)))
        assert back.to_json() == js and back.entry_json() == res.entry_json()
        assert back.frames == res.frames and back.scores == res.scores
        assert isinstance(back.frames[0], FrameScore)
        # the metrics are a function of the per-frame scores alone
        assert summarise(back.frames, clip.sequential) == res.scores
        if clip is boxes:
            assert "box" in js and "box" in js["frames_detail"][0]


def test_metrics_doc_entries_are_the_stored_results_minus_heavy_parts(data: Path) -> None:
    ds = open_dataset(data / "visible-fire-video")
    res = evaluate_clip("colour", ds.clips[0])
    doc = build_metrics([res]).to_json()
    (entry,) = doc["entries"]
    stored = res.to_json()
    for heavy in ("frames_detail", "gallery", "panel", "issues"):
        assert heavy in stored and heavy not in entry
    assert entry["scoring"] == "pixel"
    assert {k: v for k, v in stored.items() if k in entry} == \
        {k: v for k, v in entry.items() if k != "scoring"}


def test_stale_or_broken_result_files_are_recomputed(data: Path, tmp_path: Path) -> None:
    ds = open_dataset(data / "visible-fire-video")
    tasks, _ = plan_tasks(ds.clips, ["colour"])
    (task,) = tasks
    run_tasks(tasks, tmp_path, scheduler="serial", progress=False)
    path = task.result_path(tmp_path)
    assert load_done(task, tmp_path) is not None
    good = json.loads(path.read_text())
    # same key, but the file lacks a section the results need (e.g. cut short by hand)
    broken = {k: v for k, v in good.items() if k != "frames_detail"}
    path.write_text(json.dumps(broken))
    assert load_done(task, tmp_path) is None
    _, _, info = run_tasks(tasks, tmp_path, scheduler="serial", progress=False)
    assert info.computed == 1 and info.resumed == 0
    # an older harness (another key) is recomputed too
    old = {**json.loads(path.read_text()), "key": "made-by-harness-1"}
    path.write_text(json.dumps(old))
    _, _, info = run_tasks(tasks, tmp_path, scheduler="serial", progress=False)
    assert info.computed == 1
    path.write_text("{not json")
    assert load_done(task, tmp_path) is None
