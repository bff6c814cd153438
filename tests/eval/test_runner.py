"""The runner: Dask gives the serial result, failures are reported, crashed runs resume."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from firesight.cli import main
from firesight.eval.datasets import open_dataset
from firesight.eval.report import build_metrics
from firesight.eval.results import ClipResult
from firesight.eval.runner import Task, plan_tasks, run_task, run_tasks
from tests.eval import fixtures as fx

METHODS = ["colour", "rule:rgb"]


def strip_timing(doc: Any) -> Any:
    """metrics.json without the parts that are timings by design (``speed``, ``run``)."""
    if isinstance(doc, dict):
        return {k: strip_timing(v) for k, v in doc.items() if k not in ("speed", "run")}
    if isinstance(doc, list):
        return [strip_timing(v) for v in doc]
    return doc


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("data")
    fx.visible_fire_video(root, clips=3, n=10)
    fx.class_folders(root)
    fx.furg(root, n=8)
    return root


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as c:
        yield c


def test_two_worker_cluster_gives_the_serial_metrics(data: Path, tmp_path: Path,
                                                     cluster) -> None:
    common = [str(data), "--methods", ",".join(METHODS), "--no-progress"]
    assert main(["eval", *common, "--out", str(tmp_path / "serial"), "--scheduler", "serial"]) == 0
    assert main(["eval", *common, "--out", str(tmp_path / "dask"),
                 "--scheduler", cluster.scheduler_address]) == 0
    a = json.loads((tmp_path / "serial" / "metrics.json").read_text())
    b = json.loads((tmp_path / "dask" / "metrics.json").read_text())
    assert b["run"]["workers"] == 2 and b["run"]["computed"] == len(b["entries"])
    assert len(a["entries"]) == 2 * 5            # 2 methods × (3 clips + class set + FURG)
    assert strip_timing(a) == strip_timing(b)
    for name in ("report.md", "report.html"):
        assert (tmp_path / "dask" / name).stat().st_size > 1000


def test_failed_task_is_retried_and_reported(data: Path, tmp_path: Path) -> None:
    """On the default in-process local cluster (two workers here)."""
    ds = open_dataset(data / "visible-fire-video")
    tasks, _ = plan_tasks(ds.clips[:1], ["colour"])
    bad = Task("no-such-method", ds.clips[1], "visible")
    results, failures, info = run_tasks([*tasks, bad], tmp_path, workers=2, retries=1,
                                        progress=False)
    assert info.workers == 2 and info.scheduler == "local"
    assert [r.clip for r in results] == [ds.clips[0].name]
    assert len(failures) == 1 and failures[0].method == "no-such-method"
    assert "unknown method" in failures[0].error
    # a failed clip leaves no result file, so a rerun tries it again
    assert not bad.result_path(tmp_path).exists()


def test_serial_retry_then_success(data: Path, tmp_path: Path) -> None:
    ds = open_dataset(data / "visible-fire-video")
    tasks, _ = plan_tasks(ds.clips[:1], ["colour"])
    calls = {"n": 0}

    def flaky(task: Task) -> ClipResult:
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("transient")
        return run_task(task)

    results, failures, _ = run_tasks(tasks, tmp_path, scheduler="serial", retries=2,
                                     progress=False, task_fn=flaky)
    assert calls["n"] == 2 and len(results) == 1 and not failures


def test_interrupted_run_resumes_with_the_same_result(data: Path, tmp_path: Path) -> None:
    ds = open_dataset(data)
    tasks, _ = plan_tasks(ds.clips, METHODS)
    assert len(tasks) == 10
    full, _, _ = run_tasks(tasks, tmp_path / "full", scheduler="serial", progress=False)

    done: list[str] = []

    def crash_after_four(task: Task) -> ClipResult:
        if len(done) == 4:
            raise KeyboardInterrupt  # the run dies here
        done.append(task.key)
        return run_task(task)

    with pytest.raises(KeyboardInterrupt):
        run_tasks(tasks, tmp_path / "crash", scheduler="serial", progress=False,
                  task_fn=crash_after_four)
    assert len(list((tmp_path / "crash").rglob("*.json"))) == 4
    assert not list((tmp_path / "crash").rglob("*.tmp"))

    recomputed: list[str] = []

    def counting(task: Task) -> ClipResult:
        recomputed.append(task.key)
        return run_task(task)

    resumed, failures, info = run_tasks(tasks, tmp_path / "crash", scheduler="serial",
                                        progress=False, task_fn=counting)
    assert not failures and info.resumed == 4 and info.computed == 6
    assert set(recomputed).isdisjoint(done) and len(recomputed) == 6
    assert (strip_timing(build_metrics(resumed).to_json())
            == strip_timing(build_metrics(full).to_json()))


def test_changed_config_is_recomputed(data: Path, tmp_path: Path) -> None:
    from firesight.config import Config, OpeningConfig

    ds = open_dataset(data / "visible-fire-video")
    t1, _ = plan_tasks(ds.clips[:1], ["colour"])
    t2, _ = plan_tasks(ds.clips[:1], ["colour"], Config(opening=OpeningConfig(size=5)))
    run_tasks(t1, tmp_path, scheduler="serial", progress=False)
    _, _, info = run_tasks(t2, tmp_path, scheduler="serial", progress=False)
    assert info.resumed == 0 and info.computed == 1


def test_batch_on_the_cluster(data: Path, tmp_path: Path, cluster) -> None:
    clips = data / "visible-fire-video"
    out = tmp_path / "batch"
    assert main(["batch", str(clips), "--out", str(out), "--scheduler",
                 cluster.scheduler_address, "--no-progress"]) == 0
    doc = json.loads((out / "batch.json").read_text())
    assert [Path(i["out"]).name for i in doc["inputs"]] == ["clip-01", "clip-02", "clip-03"]
    serial = tmp_path / "serial"
    assert main(["batch", str(clips), "--out", str(serial), "--scheduler", "serial",
                 "--no-progress"]) == 0
    for name in ("clip-01", "clip-02", "clip-03"):
        assert (out / name / "detections.jsonl").read_text() == \
            (serial / name / "detections.jsonl").read_text()


def test_learned_on_smoke_labels_is_scored_with_its_smoke_methods(tmp_path: Path) -> None:
    """``--methods learned`` on smoke labels: the clip is scored by ``learned-smoke`` and
    ``learned-plume`` (registry ``COMPANIONS``), each under its own name, and the left-out
    pair says so; a companion asked for anyway is planned once; fire clips get ``learned``
    only."""
    fx.image_masks(tmp_path)  # smoke labels: smoke-masks/set
    fx.visible_fire_video(tmp_path / "fire", clips=1, n=4)
    smoke = open_dataset(tmp_path / "smoke-masks", target="smoke").clips
    fire = open_dataset(tmp_path / "fire", target="fire").clips  # (tmp_path's name has "smoke")
    assert {c.target for c in smoke} == {"smoke"} and {c.target for c in fire} == {"fire"}
    tasks, skipped = plan_tasks([*smoke, *fire], ["learned"])
    assert sorted((t.method, t.clip.target) for t in tasks) == [
        ("learned", "fire"), ("learned-plume", "smoke"), ("learned-smoke", "smoke")]
    assert any("scored with its smoke methods learned-smoke, learned-plume" in i.problem
               for i in skipped)
    tasks, _ = plan_tasks(smoke, ["learned", "learned-smoke"])
    assert sorted(t.method for t in tasks) == ["learned-plume", "learned-smoke"]
    tasks, skipped = plan_tasks(smoke, ["rule:rgb"])  # no companions: left out as before
    assert tasks == [] and "labels are smoke" in skipped[0].problem
