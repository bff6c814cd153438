"""Per-clip tasks on Dask distributed, with retries, failure reports and resumable outputs.

One task = one method × one clip (:func:`firesight.eval.scoring.evaluate_clip`). By default the
tasks run on an in-process :class:`distributed.LocalCluster` with one single-threaded worker
process per core; ``scheduler="tcp://host:port"`` uses an existing cluster instead (its workers
must see the dataset paths), and ``scheduler="serial"`` runs in this process without Dask.

Every task result is written atomically (temporary file + ``os.replace``) to
``OUT/clips/<method>/<dataset>/<clip>.json`` as soon as it arrives. The file carries the task's
*key* — a hash of the method, its configuration, the clip and the harness version — so a rerun
after a crash loads the finished clips and computes only the missing ones. Results do not depend
on where or in which order tasks ran: each task is a pure function of its inputs, and the report
orders results by (method, dataset, clip).

:func:`run_batch_task` is the task of ``firesight batch`` (detection over many inputs).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import re
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config import Config, config_to_toml
from ..errors import FiresightError, InputError, MethodError
from .datasets import Clip, Issue, Plane
from .results import ClipResult, Failure, RunInfo

__all__ = [
    "HARNESS_VERSION",
    "Task",
    "Failure",
    "plan_tasks",
    "run_tasks",
    "run_task",
    "write_json_atomic",
    "slug",
    "default_workers",
    "open_client",
    "close_client",
    "load_done",
    "BatchTask",
    "run_batch_task",
    "PROGRESS_TOPIC",
]

log = logging.getLogger(__name__)

HARNESS_VERSION = "3"  # 3: clip results carry "camera"; fusion scored in the thermal plane
"""Bump when scoring changes so stale per-clip results are recomputed."""


def slug(text: str) -> str:
    """A file-name-safe form of ``text`` (``rule:lab-cie`` → ``rule_lab-cie``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "_"


def default_workers() -> int:
    """Worker processes of the default local cluster: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def write_json_atomic(path: Path, data: Any) -> None:
    """Write ``data`` as JSON to ``path`` so a reader sees the old file or the whole new one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=None, separators=(",", ":"), sort_keys=True)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@dataclass(frozen=True)
class Task:
    """One unit of work: ``method`` on ``clip`` in ``plane``."""

    method: str
    clip: Clip
    plane: Plane
    config: Config = field(default_factory=Config)
    max_frames: int | None = None
    #: Where to write the predicted masks (``None``: not written).
    mask_dir: str | None = None

    @property
    def key(self) -> str:
        """Hash of everything the result depends on (method, config, clip, version)."""
        ident = {"method": self.method, "config": config_to_toml(self.config),
                 "clip": self.clip.describe(), "plane": self.plane,
                 "max_frames": self.max_frames, "harness": HARNESS_VERSION}
        if self.mask_dir is not None:
            ident["masks"] = True
        return hashlib.sha1(json.dumps(ident, sort_keys=True).encode()).hexdigest()

    @property
    def label(self) -> str:
        return f"{self.method} on {self.clip.key}"

    def result_path(self, out: Path) -> Path:
        return (Path(out) / "clips" / slug(self.method) / slug(self.clip.dataset)
                / f"{slug(self.clip.name)}.json")

    def masks_path(self, out: Path) -> Path:
        """``OUT/masks/<method>/<dataset>/<clip>/`` (absolute, for workers)."""
        return (Path(out).resolve() / "masks" / slug(self.method) / slug(self.clip.dataset)
                / slug(self.clip.name))


def plan_tasks(clips: Sequence[Clip], methods: Sequence[str], config: Config | None = None,
               max_frames: int | None = None, masks_out: Path | None = None,
               ) -> tuple[list[Task], list[Issue]]:
    """Tasks for every applicable method × clip, and why the other pairs were left out.

    A method applies to a clip when its detection kind equals the clip's target (fire/smoke) and
    the clip has the plane the method reads (thermal methods need thermal images; fusion
    methods need both). A method whose kind is not the clip's target but that has
    :data:`~firesight.methods.registry.COMPANIONS` for it (``learned`` on smoke labels) has the
    clip scored by those instead, each under its own name, unless they were asked for anyway;
    the left-out pair says so. With ``masks_out`` the tasks also write their predicted masks to
    ``masks_out/masks/<method>/<dataset>/<clip>/``.
    """
    from ..methods.registry import COMPANIONS

    config = config or Config()
    tasks: list[Task] = []
    skipped: list[Issue] = []
    extra: dict[str, list[Clip]] = {}  # companion → the clips it scores, in order
    for m in methods:
        kind, plan = _plan_method(m, clips, config, max_frames, masks_out, tasks, skipped)
        for c in plan:  # clips whose target is not m's kind
            others = [o for o in COMPANIONS.get(m, {}).get(c.target, ()) if o not in methods]
            reason = f"method detects {kind}, labels are {c.target}"
            if others:
                reason += f"; scored with its {c.target} methods {', '.join(others)}"
                for o in others:
                    if all(c is not x for x in extra.setdefault(o, [])):
                        extra[o].append(c)
            skipped.append(Issue(f"{m} × {c.key}", reason))
    for o, cs in extra.items():
        _plan_method(o, cs, config, max_frames, masks_out, tasks, skipped)
    return tasks, skipped


def _plan_method(m: str, clips: Sequence[Clip], config: Config, max_frames: int | None,
                 masks_out: Path | None, tasks: list[Task], skipped: list[Issue]
                 ) -> tuple[str, list[Clip]]:
    """:func:`plan_tasks` for one method: its tasks and left-out pairs are appended; returns
    its detection kind and the clips left out because their target is another kind (for its
    companions)."""
    from ..methods.registry import make_detector
    from .scoring import method_profile

    try:
        prof = method_profile(m, make_detector(m, config))
    except MethodError:
        raise  # an unknown name is the user's mistake, not an inapplicable method
    except FiresightError as exc:  # e.g. fusion without a calibration file
        skipped.append(Issue(f"{m} × all clips", f"method cannot run with this config: {exc}"))
        return "", []
    other_kind: list[Clip] = []
    for c in clips:
        if prof.kind != c.target:
            other_kind.append(c)
            continue
        if prof.modality == "thermal":
            plane: Plane = "thermal"
            ok = "thermal" in c.planes
        elif prof.modality == "fusion":
            plane = "visible"
            ok = "visible" in c.planes and "thermal" in c.planes
        else:
            plane = "visible"
            ok = "visible" in c.planes
        if not ok:
            skipped.append(Issue(f"{m} × {c.key}", f"{prof.modality} method, clip has "
                                 f"{'+'.join(c.planes)} images"))
            continue
        if len(c) == 0:
            skipped.append(Issue(f"{m} × {c.key}", "clip has no readable items"))
            continue
        t = Task(m, c, plane, config, max_frames)
        if masks_out is not None:
            t = Task(m, c, plane, config, max_frames, str(t.masks_path(masks_out)))
        tasks.append(t)
    return prof.kind, other_kind


PROGRESS_TOPIC = "firesight-eval-progress"


def run_task(task: Task, progress: Callable[[int], None] | None = None) -> ClipResult:
    """Evaluate one task (the function Dask workers run); the result carries the task key.

    On a Dask worker, progress is published as events on :data:`PROGRESS_TOPIC`
    (``{"key", "n"}``) for the client's progress bar; in-process, ``progress(n)`` is called.
    """
    try:
        from distributed import get_worker

        worker = get_worker()
        import cv2

        cv2.setNumThreads(1)  # one core per worker process: no oversubscription

        def progress(n: int) -> None:  # noqa: F811 - the worker's reporter
            worker.log_event(PROGRESS_TOPIC, {"key": task.key, "n": n})
    except (ImportError, ValueError):
        pass
    from .scoring import evaluate_clip

    res = evaluate_clip(task.method, task.clip, task.config, task.plane, task.max_frames,
                        progress=progress, mask_dir=task.mask_dir)
    return dataclasses.replace(res, key=task.key)


def load_done(task: Task, out: Path) -> ClipResult | None:
    """The stored result of ``task`` when present and made by the same task key, else None.

    The key hashes :data:`HARNESS_VERSION`, so a file of an older harness is recomputed; a file
    that is unreadable or not a result (e.g. cut short) is recomputed with a warning.
    """
    p = task.result_path(out)
    if not p.is_file():
        return None
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        if not isinstance(data, dict) or data.get("key") != task.key:
            return None
        return ClipResult.from_json(data)
    except (OSError, ValueError, KeyError, TypeError):
        log.warning("%s: unreadable result file, recomputing", p)
        return None


def open_client(scheduler: str | None, workers: int | None):  # noqa: ANN201 - dask types
    """A Dask client: the cluster at ``scheduler``, or a new local cluster (closed with it)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise FiresightError(f"dask distributed is not installed ({exc})") from None
    if not log.isEnabledFor(logging.INFO):
        logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler:
        try:
            return Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise InputError(f"scheduler {scheduler}", f"cannot connect ({exc})") from None
    n = workers or default_workers()
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    client._firesight_cluster = cluster  # closed together in close_client
    return client


def close_client(client) -> None:  # noqa: ANN001
    cluster = getattr(client, "_firesight_cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


class _Progress:
    """tqdm bar over frames (tasks are weighted by their frame count): done and time left."""

    def __init__(self, total: int, enabled: bool, desc: str):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="frame", desc=desc, file=sys.stderr,
                            dynamic_ncols=True, smoothing=0.1)

    def update(self, n: int, note: str = "") -> None:
        if self.bar is not None:
            self.bar.update(n)
            if note:
                self.bar.set_postfix_str(note[:40], refresh=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _frames_of(task: Task) -> int:
    n = len(task.clip)
    return n if task.max_frames is None else min(n, task.max_frames)


def run_tasks(
    tasks: Sequence[Task],
    out: Path,
    scheduler: str | None = None,
    workers: int | None = None,
    retries: int = 2,
    progress: bool = True,
    resume: bool = True,
    task_fn: Callable[[Task], ClipResult] = run_task,
) -> tuple[list[ClipResult], list[Failure], RunInfo]:
    """Run every task (skipping those already done in ``out``); results, failures, run info.

    ``scheduler``: None → local cluster of ``workers`` processes (default: one per core);
    ``"serial"`` → this process, no Dask; otherwise the address of a running scheduler.
    A task that raises is retried ``retries`` times, then reported as a :class:`Failure`.
    """
    out = Path(out)
    results: dict[int, ClipResult] = {}
    todo: list[int] = []
    for i, t in enumerate(tasks):
        done = load_done(t, out) if resume else None
        if done is not None:
            results[i] = done
        else:
            todo.append(i)
    failures: list[Failure] = []
    info: dict[str, Any] = {"tasks": len(tasks), "resumed": len(tasks) - len(todo),
                            "computed": 0, "scheduler": scheduler or "local", "workers": 0}
    bar = _Progress(sum(_frames_of(tasks[i]) for i in todo), progress and bool(todo),
                    "eval")
    t0 = time.perf_counter()
    shown: dict[str, int] = {}   # frames shown on the bar per task key (live + final)

    def advance(key: str, n: int, total: int, note: str = "") -> None:
        done = shown.get(key, 0)
        step = max(0, min(n, total - done))
        shown[key] = done + step
        bar.update(step, note)

    def store(i: int, res: ClipResult) -> None:
        write_json_atomic(tasks[i].result_path(out), res.to_json())
        results[i] = res
        info["computed"] += 1
        advance(tasks[i].key, _frames_of(tasks[i]), _frames_of(tasks[i]), tasks[i].label)

    def fail(i: int, exc: BaseException) -> None:
        t = tasks[i]
        msg = f"{type(exc).__name__}: {exc}"
        log.error("task failed: %s: %s", t.label, msg)
        failures.append(Failure(t.method, t.clip.dataset, t.clip.name, msg))
        advance(t.key, _frames_of(t), _frames_of(t), f"FAILED {t.label}")

    try:
        if not todo:
            pass
        elif scheduler == "serial":
            info["workers"] = 1
            for i in todo:
                key, total = tasks[i].key, _frames_of(tasks[i])
                for attempt in range(retries + 1):
                    try:
                        if task_fn is run_task:
                            res = run_task(tasks[i], lambda n, k=key, t=total: advance(k, n, t))
                        else:
                            res = task_fn(tasks[i])
                    except (KeyboardInterrupt, SystemExit):
                        raise
                    except Exception as exc:  # noqa: BLE001 - reported, never dropped
                        if attempt == retries:
                            fail(i, exc)
                        continue
                    store(i, res)
                    break
        else:
            from distributed import as_completed

            client = open_client(scheduler, workers)
            totals = {tasks[i].key: _frames_of(tasks[i]) for i in todo}

            def on_progress(event: tuple[float, dict[str, Any]]) -> None:
                msg = event[1]
                if msg.get("key") in totals:
                    advance(msg["key"], int(msg.get("n", 0)), totals[msg["key"]])

            try:
                try:
                    client.subscribe_topic(PROGRESS_TOPIC, on_progress)
                except (AttributeError, TypeError):  # pragma: no cover - old distributed
                    pass
                info["workers"] = len(client.scheduler_info().get("workers", {}))
                futs = {}
                for i in todo:
                    f = client.submit(task_fn, tasks[i], retries=retries, pure=False,
                                      key=f"firesight-eval-{tasks[i].key}-{i}")
                    futs[f] = i
                for f in as_completed(list(futs)):
                    i = futs[f]
                    if f.status == "finished":
                        store(i, f.result())
                    else:
                        fail(i, f.exception())
            finally:
                close_client(client)
    finally:
        bar.close()
    info["seconds"] = time.perf_counter() - t0
    failures.sort(key=lambda f: (f.method, f.dataset, f.clip))
    return [results[i] for i in sorted(results)], failures, RunInfo(**info)


# ----------------------------------------------------------------------------------------- batch


@dataclass(frozen=True)
class BatchTask:
    """``firesight batch``: detect with ``method`` over one input into ``out_dir``."""

    source: str
    out_dir: str
    method: str
    config: Config = field(default_factory=Config)
    save_masks: bool = False
    video: bool = False
    fps: float = 25.0


def run_batch_task(task: BatchTask) -> dict[str, Any]:
    """Run detection over one input; outputs appear atomically (``<out>.partial`` → ``<out>``).

    Returns the run summary as a dict. Paths must be visible to the worker.
    """
    import shutil

    from ..io.sinks import JsonlSink, MaskSink, Sink, VideoSink
    from ..io.sources import open_source
    from ..methods.registry import make_detector
    from ..pipeline.run import run_detection

    final = Path(task.out_dir)
    part = final.with_name(final.name + ".partial")
    if part.exists():
        shutil.rmtree(part)
    part.mkdir(parents=True)
    det = make_detector(task.method, task.config)
    src = open_source(task.source, fps=task.fps, skip_bad=True)
    sinks: list[Sink] = [JsonlSink(part / "detections.jsonl")]
    if task.save_masks:
        sinks.append(MaskSink(part / "masks"))
    if task.video:
        sinks.append(VideoSink(part / "annotated.mp4", fps=src.fps))
    s = run_detection(src, det, sinks, progress=False)
    if s.interrupted:
        raise KeyboardInterrupt
    summary = {"source": task.source, "method": task.method, "frames": s.frames,
               "bad_frames": s.bad_frames, "alarm_frames": s.alarm_frames,
               "first_alarm_frame": s.first_alarm_frame, "tracks": len(s.tracks),
               "seconds": s.seconds, "fps": s.fps}
    write_json_atomic(part / "summary.json", summary)
    if final.exists():
        shutil.rmtree(final)
    os.replace(part, final)
    return summary
