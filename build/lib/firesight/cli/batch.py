"""``firesight batch INPUTS… --out DIR``: detect over many videos or frame folders on Dask."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..config import load_config

__all__ = ["register", "batch"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "batch",
        help="detect over many videos/folders as Dask tasks (resumable)",
        description="Run one method over every INPUT (video file or folder of frames; a folder "
        "holding videos or clip folders is expanded) as one Dask task each. Outputs go to "
        "DIR/<input>/ (detections.jsonl, summary.json, optional masks/ and annotated.mp4), "
        "written to DIR/<input>.partial/ and renamed when complete, so a rerun skips finished "
        "inputs. DIR/batch.json lists every input's summary or error.",
    )
    p.add_argument("inputs", nargs="+", help="video files, frame folders, or folders of them")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--method", default="colour", help="detection method (default: colour)")
    p.add_argument("--config", type=Path, help="TOML file overriding detector settings")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:port); 'serial' runs "
                   "in this process; default: a local cluster")
    p.add_argument("--workers", type=int, help="local cluster worker processes (default: cores)")
    p.add_argument("--save-masks", action="store_true", help="write masks/<frame>.png")
    p.add_argument("--video", action="store_true", help="write annotated.mp4 per input")
    p.add_argument("--fps", type=float, default=25.0, help="frame rate of frame folders")
    p.add_argument("--retries", type=int, default=2, help="retries of a failed input")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=batch)


def expand_inputs(inputs: list[str]) -> list[Path]:
    """Videos and frame folders named by ``inputs`` (folders of them expanded one level)."""
    from ..errors import SourceError
    from ..io.sources import VIDEO_EXTENSIONS, list_frames

    out: list[Path] = []
    for s in inputs:
        p = Path(s)
        if p.is_file():
            out.append(p)
        elif p.is_dir():
            if list_frames(p) or (p / "frames").is_dir():
                out.append(p)
                continue
            subs = sorted(q for q in p.iterdir() if (q.is_file() and q.suffix.lower() in
                          VIDEO_EXTENSIONS) or (q.is_dir() and (list_frames(q) or
                                                                (q / "frames").is_dir())))
            if not subs:
                raise SourceError(str(p), "holds no videos, frames or clip folders")
            out.extend(subs)
        else:
            raise SourceError(s, "no such file or folder")
    return out


def batch(args: argparse.Namespace) -> int:
    from ..eval.runner import BatchTask, run_batch_task, slug, write_json_atomic
    from ..methods.registry import make_detector

    config = load_config(args.config)
    make_detector(args.method, config)  # unknown method → error before any work
    inputs = expand_inputs(args.inputs)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    names: dict[str, int] = {}
    tasks: list[BatchTask] = []
    for p in inputs:
        name = slug(p.stem if p.is_file() else p.name)
        names[name] = names.get(name, 0) + 1
        if names[name] > 1:
            name = f"{name}-{names[name]}"
        tasks.append(BatchTask(str(p), str((out / name).resolve()), args.method, config,
                               args.save_masks, args.video, args.fps))
    todo = [t for t in tasks if not (Path(t.out_dir) / "summary.json").is_file()]
    print(f"{len(tasks)} inputs, {len(tasks) - len(todo)} already done", file=sys.stderr)
    results: dict[str, dict] = {}
    for t in tasks:
        if t not in todo:
            results[t.source] = json.loads((Path(t.out_dir) / "summary.json").read_text())
    errors: dict[str, str] = {}
    bar = None
    if not args.no_progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="input", file=sys.stderr, dynamic_ncols=True)
    if args.scheduler == "serial":
        for t in todo:
            for attempt in range(args.retries + 1):
                try:
                    results[t.source] = run_batch_task(t)
                    break
                except (KeyboardInterrupt, SystemExit):
                    raise
                except Exception as exc:  # noqa: BLE001 - reported per input
                    if attempt == args.retries:
                        errors[t.source] = f"{type(exc).__name__}: {exc}"
            if bar is not None:
                bar.update(1)
    elif todo:
        from distributed import as_completed

        from ..eval.runner import close_client, open_client

        client = open_client(args.scheduler, args.workers)
        try:
            futs = {client.submit(run_batch_task, t, retries=args.retries, pure=False): t
                    for t in todo}
            for f in as_completed(list(futs)):
                t = futs[f]
                if f.status == "finished":
                    results[t.source] = f.result()
                else:
                    errors[t.source] = f"{type(f.exception()).__name__}: {f.exception()}"
                if bar is not None:
                    bar.update(1)
        finally:
            close_client(client)
    if bar is not None:
        bar.close()
    doc = {"method": args.method,
           "inputs": [{"source": t.source, "out": t.out_dir, **(
               {"summary": results[t.source]} if t.source in results
               else {"error": errors.get(t.source, "not run")})} for t in tasks]}
    write_json_atomic(out / "batch.json", doc)
    for t in tasks:
        if t.source in results:
            s = results[t.source]
            alarm = s["first_alarm_frame"]
            print(f"{t.source}: {s['frames']} frames, "
                  + (f"first alarm at frame {alarm}" if alarm is not None else "no alarm"))
        else:
            print(f"FAILED {t.source}: {errors.get(t.source)}", file=sys.stderr)
    print(f"wrote {out / 'batch.json'}")
    return 1 if errors else 0
