"""``firesight eval DATASET``: score detection methods on labelled data; metrics and report.

``firesight eval --protocol NAME [ARGS…]`` runs a named evaluation protocol instead
(:mod:`firesight.eval.protocols`; ``--protocol list`` lists them).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from ..config import load_config
from ..methods.registry import method_names

__all__ = ["register", "evaluate"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "eval",
        help="score methods on a labelled dataset (metrics.json, report.md, report.html)",
        description="Find every labelled clip under DATASET (layouts: frame/mask folders, "
        "image/mask folders, YOLO boxes, FURG XML, VIA polygons, class folders, thermal/RGB "
        "triplets; see docs/evaluation.md), run each method on each applicable clip as Dask "
        "tasks, and write DIR/metrics.json, DIR/report.md and a self-contained DIR/report.html. "
        "Finished clips are kept in DIR/clips/ and not recomputed by a rerun. "
        "With --protocol NAME, runs the named evaluation protocol instead (its own arguments "
        "follow the name; `--protocol list` lists the protocols, `--protocol NAME --help` shows "
        "a protocol's arguments).",
    )
    p.add_argument("dataset", type=Path, nargs="?",
                   help="dataset folder (or a folder of datasets)")
    p.add_argument("--protocol", nargs=argparse.REMAINDER, metavar="NAME [ARGS]",
                   help="run the named evaluation protocol with ARGS (`list`: list them); "
                   "must come after any other option")
    p.add_argument("--methods", help="comma-separated methods (default: every registered "
                   "method, see `firesight methods`)")
    p.add_argument("--out", type=Path, default=Path("eval-output"),
                   help="output folder (default: eval-output)")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:port) of a running "
                   "cluster; 'serial' runs in this process; default: a local cluster")
    p.add_argument("--workers", type=int, help="worker processes of the local cluster "
                   "(default: one per core)")
    p.add_argument("--config", type=Path, help="TOML file overriding detector settings")
    p.add_argument("--target", choices=["fire", "smoke"],
                   help="what the labels mark (default: guessed from folder names)")
    p.add_argument("--stills", action="store_true",
                   help="score YOLO image folders as independent stills even when their names "
                   "are camera frame sequences (<camera>_<frame>; default: one video per camera)")
    p.add_argument("--max-frames", type=int, help="score at most this many items per clip")
    p.add_argument("--save-masks", action="store_true",
                   help="also write every predicted mask to DIR/masks/<method>/<dataset>/<clip>/"
                   "<item>.png (255 = detected); workers must share DIR")
    p.add_argument("--retries", type=int, default=2, help="retries of a failed task (default 2)")
    p.add_argument("--no-resume", action="store_true",
                   help="recompute every clip even when DIR/clips/ has its result")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=evaluate)


def evaluate(args: argparse.Namespace) -> int:
    from ..errors import InputError

    if args.protocol is not None:
        from ..eval.protocols import run_protocol

        if not args.protocol:
            raise InputError("--protocol", "needs a protocol name (or `list`)")
        return run_protocol(args.protocol[0], args.protocol[1:])
    if args.dataset is None:
        raise InputError("firesight eval", "needs a DATASET folder (or --protocol NAME)")
    from ..eval.datasets import open_dataset
    from ..eval.report import build_metrics, write_report
    from ..eval.runner import plan_tasks, run_tasks

    config = load_config(args.config)
    methods = ([m.strip() for m in args.methods.split(",") if m.strip()] if args.methods
               else method_names())
    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", f"must be ≥ 1, got {args.workers}")
    ds = open_dataset(args.dataset, target=args.target, sequences=not args.stills)
    if not ds.clips:
        for i in ds.issues:
            print(f"  {i}", file=sys.stderr)
        raise InputError(str(args.dataset), "no labelled clips found in a known layout")
    tasks, not_applicable = plan_tasks(ds.clips, methods, config, args.max_frames,
                                       args.out if args.save_masks else None)
    n_frames = sum(len(c) for c in ds.clips)
    print(f"{args.dataset}: {len(ds.clips)} clips ({n_frames} items) in "
          f"{len(ds.datasets())} dataset(s); {len(ds.issues)} issues; "
          f"{len(tasks)} tasks for {len(methods)} methods", file=sys.stderr)
    results, failures, info = run_tasks(
        tasks, args.out, scheduler=args.scheduler, workers=args.workers, retries=args.retries,
        progress=not args.no_progress, resume=not args.no_resume)
    scored = list(dict.fromkeys([*methods, *(t.method for t in tasks)]))  # + companions
    doc = build_metrics(results, failures, not_applicable, ds.issues, info,
                        str(args.dataset), scored)
    command = "firesight " + " ".join(shlex.quote(a) for a in sys.argv[1:]) \
        if Path(sys.argv[0]).name == "firesight" else ""
    paths = write_report(args.out, results, doc, command)
    print(f"{len(results)} clip results ({info.resumed} resumed), {len(failures)} failed; "
          f"wrote {paths['metrics']}, {paths['md']}, {paths['html']}")
    for f in failures:
        print(f"FAILED {f.method} on {f.dataset}/{f.clip}: {f.error}", file=sys.stderr)
    return 1 if failures else 0
