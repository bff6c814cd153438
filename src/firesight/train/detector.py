"""``firesight train detector``: data → training → ONNX export → validation → model card."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import shlex
import sys
import time
from pathlib import Path

from ..errors import InputError
from .card import card_stem, source_licence, write_card
from .data import SourceData, load_sources
from .export import OPSET, export_onnx, max_export_error
from .loop import TrainConfig, group_of, train
from .model import CLASSES, count_parameters
from .validate import validate

__all__ = ["run", "train_detector"]


def _patterns(s: str) -> list[str]:
    return [p.strip() for p in s.split(",") if p.strip()]


def _group_weights(spec: str, default: dict[str, float]) -> dict[str, float]:
    """``--group-weights`` ("smoke=0.5,boxes=0.2") over the recipe's defaults."""
    out = dict(default)
    for part in _patterns(spec):
        name, sep, val = part.partition("=")
        try:
            w = float(val)
        except ValueError:
            w = -1.0
        if not sep or name.strip() not in default or w < 0:
            raise InputError("--group-weights", f"{part!r}: expected <group>=<weight ≥ 0> with "
                             f"group one of {', '.join(default)}")
        out[name.strip()] = w
    return out


def _describe(data_root: Path, s: SourceData) -> dict:
    return {"name": s.name, "layout": s.layout, "group": group_of(s), "counts": s.counts(),
            **source_licence(data_root, s.name)}


def _exit_with_parent(poll_seconds: float = 2.0) -> None:
    """In a worker process: exit as soon as the parent is gone (a stopped ``firesight train``
    would otherwise leave its trainings running as orphans)."""
    import multiprocessing as mp
    import threading

    if mp.parent_process() is None:
        return
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_seconds)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _fit(data: Path, load: dict, cfg: TrainConfig, label: str) -> dict:
    """Load the sources ``load`` selects and train one network (runs in a worker process when
    the networks of ``--ensemble`` / ``--refit`` train side by side; the result does not depend
    on that)."""
    _exit_with_parent()
    t0 = time.perf_counter()
    sources = [s for s in load_sources(data, **load) if s.items]
    if not sources:
        raise InputError(str(data), "no usable training items in any known layout")
    print(f"[{label}] {len(sources)} sources, {sum(len(s.items) for s in sources)} items, "
          f"loaded in {time.perf_counter() - t0:.0f} s", flush=True)
    def progress(k: int, loss: float, sec: float) -> None:
        eta = sec / (k + 1) * (cfg.steps - k - 1) / 60
        print(f"[{label}] step {k + 1}/{cfg.steps} loss {loss:.4f} {sec / 60:.1f} min "
              f"(≈ {eta:.0f} min left)", flush=True)

    res = train(sources, cfg, progress=progress)
    return {"state": {k: v.detach().numpy().copy() for k, v in res.model.state_dict().items()},
            "seed": cfg.seed, "losses": res.losses, "seconds": res.seconds,
            "sources": [_describe(data, s) for s in sources],
            "issues": [i.to_json() for s in sources for i in s.issues]}


def _model_from(fits: list[dict], width: float):
    """The network of one fit, or the mean of the logits of several (an ensemble)."""
    import torch

    from .model import FireSmokeNet, LogitMean

    nets = []
    for fit in fits:
        m = FireSmokeNet(width)
        m.load_state_dict({k: torch.from_numpy(v) for k, v in fit["state"].items()})
        nets.append(m)
    model = nets[0] if len(nets) == 1 else LogitMean(nets)
    model.eval()
    return model


def _run_fits(data: Path, jobs: list[tuple[dict, TrainConfig, str]], workers: int
              ) -> list[dict]:
    """Train every ``(load, config, label)`` job, ``workers`` at a time in separate processes
    (the weights do not depend on it: each job seeds its own generators)."""
    if workers <= 1 or len(jobs) == 1:
        return [_fit(data, load, cfg, label) for load, cfg, label in jobs]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=mp.get_context("spawn")) as ex:
        futs = [ex.submit(_fit, data, load, cfg, label) for load, cfg, label in jobs]
        return [f.result() for f in futs]


def _member_scores(fits: list[dict], width: float, base_meta: dict, path: Path,
                   val_sources: list[SourceData], max_fpr: float) -> list[dict]:
    """Each ensemble member validated on its own (at its own thresholds), for the card."""
    out = []
    for k, fit in enumerate(fits):
        tmp = path.with_name(f"{path.stem}.member{k}{path.suffix}")
        export_onnx(_model_from([fit], width), tmp, base_meta)
        try:
            v = validate(tmp, val_sources, max_fpr=max_fpr)
        finally:
            tmp.unlink()
        out.append({"seed": fit["seed"], "thresholds": v.thresholds, "pooled": v.pooled,
                    "per_source": v.per_source})
    return out


SUMMARY = ("Compact fire + smoke segmentation network (depthwise-separable encoder–decoder, "
           "1/2-resolution output) for firesight method `learned`.")


def train_detector(args: argparse.Namespace, log=print, summary: str = SUMMARY,
                   task: str = "detector") -> dict:
    """Run the whole task; returns the model card dict (also written to ``args.out``).

    Without ``--refit`` one network is trained with the validation sources held out, validated
    (calibration, thresholds, per-source scores) and shipped (the default). With ``--refit`` a
    second network with the same recipe and seed is trained on **all** sources, validation
    sources included, and shipped with the first one's temperatures and thresholds; the card's
    scores stay those of the first (validation) network, which never saw the scored sources.

    With ``--ensemble N`` every network above is N networks of the same recipe with seeds
    ``seed … seed + N − 1``, and the model file holds the mean of their logits (one graph):
    calibration, thresholds and scores are those of the mean; each member's own validation
    scores are listed in the card.
    """
    t_start = time.perf_counter()
    val_pat = _patterns(args.val)
    syn_pat = _patterns(args.synthetic)
    excl = _patterns(args.exclude)
    refit = bool(getattr(args, "refit", False)) and bool(val_pat)
    split = _patterns(getattr(args, "split_events", ""))
    common = {"max_side": args.max_side, "frame_step": args.frame_step, "synthetic": syn_pat,
              "split_events": split}
    val_sources = list(load_sources(args.data, include=val_pat, exclude=excl + syn_pat,
                                    max_side=640, frame_step=args.frame_step,
                                    split_events=split)) if val_pat else []
    log(f"validation sources: {len(val_sources)} "
        f"({sum(len(s.items) for s in val_sources)} items)")
    cfg = TrainConfig(steps=args.steps, batch=args.batch, crop=args.crop, lr=args.lr,
                      seed=args.seed, threads=args.threads, width=args.width,
                      mine_fraction=args.mine_fraction,
                      positive_crops=getattr(args, "positive_crops", 0.0),
                      positive_crops_max_share=getattr(args, "positive_crops_max_share", 1.0),
                      source_draw=getattr(args, "source_draw", "uniform"),
                      scale_range=getattr(args, "scale_range", TrainConfig().scale_range),
                      min_fill=getattr(args, "min_fill", TrainConfig().min_fill),
                      group_weights=_group_weights(getattr(args, "group_weights", ""),
                                                   TrainConfig().group_weights))
    n_members = max(1, int(getattr(args, "ensemble", 1)))
    seeds = [cfg.seed + k for k in range(n_members)]

    def member(k: int) -> TrainConfig:
        return dataclasses.replace(cfg, seed=seeds[k])

    def label(what: str, k: int) -> str:
        return what if n_members == 1 else f"{what}, member {k + 1}/{n_members} (seed {seeds[k]})"

    jobs = [({"exclude": excl + val_pat, **common}, member(k), label("validation model", k))
            for k in range(n_members)]
    if refit:
        jobs += [({"exclude": excl, **common}, member(k), label("shipped model, all sources", k))
                 for k in range(n_members)]
    fits = _run_fits(args.data, jobs, getattr(args, "jobs", 1))
    val_fits, refit_fits = fits[:n_members], fits[n_members:]
    fit = val_fits[0]
    issues = fit["issues"] + [i.to_json() for s in val_sources for i in s.issues]
    for i in issues:
        log(f"data issue: {i['path']}: {i['problem']}")
    train_desc = fit["sources"]
    res_model = _model_from(val_fits, cfg.width)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / args.name
    base_meta = {"input_size": cfg.crop, "seed": cfg.seed,
                 **({"ensemble_seeds": seeds} if n_members > 1 else {}),
                 "temperature": {c: 1.0 for c in CLASSES}, "thresholds": {c: 0.5 for c in CLASSES}}
    export_onnx(res_model, path, base_meta)
    err = max_export_error(res_model, path)
    notes = [
        "Licences: the weights are derived from the training sources in the table; several "
        "state no licence for their images or restrict them to research use (see each "
        "provenance file under the data's sources/). Whether the weights may be redistributed "
        "under the project's licence is the project owner's decision.",
        "Validation numbers are on sources the network never trained on, but the temperature "
        "and the thresholds were chosen on these same sources.",
    ]
    if val_sources:
        v = validate(path, val_sources, max_fpr=args.max_fpr)
        meta = {**base_meta, "temperature": v.temperature, "thresholds": v.thresholds}
        validation = {"per_source": v.per_source, "pooled": v.pooled, "curves": v.curves,
                      "source_curves": v.source_curves}
        if n_members > 1:
            validation["members"] = _member_scores(val_fits, cfg.width, base_meta, path,
                                                   val_sources, args.max_fpr)
    else:
        meta = base_meta
        validation = {"per_source": {}, "pooled": {}, "curves": {}}
        notes.append("no validation sources matched --val: thresholds 0.5 and T = 1 are "
                     "defaults, not chosen on data")
    export_onnx(res_model, path, meta)  # calibrated temperatures and thresholds
    shipped_model = res_model
    if refit:
        val_path = path.with_name(path.stem + ".validation" + path.suffix)
        path.replace(val_path)
        shipped_model = _model_from(refit_fits, cfg.width)
        export_onnx(shipped_model, path, meta)
        err = max_export_error(shipped_model, path)
        notes.insert(0, f"The shipped file is a refit: the same recipe and seed trained on all "
                     f"sources, the validation sources included; its temperatures and "
                     f"thresholds are those chosen for the validation network "
                     f"({val_path.name}, which never saw the validation sources). The scores "
                     f"below are the validation network's; the shipped network has no score on "
                     f"held-out data of its own here.")
    seconds = time.perf_counter() - t_start
    la = os.getloadavg() if hasattr(os, "getloadavg") else (0, 0, 0)
    card = {
        "model_file": path.name,
        "summary": summary,
        "command": f"firesight train {task} " + " ".join(shlex.quote(a) for a in sys.argv[3:])
        if len(sys.argv) > 3 and sys.argv[1:3] == ["train", task] else
        f"firesight train {task} {args.data} --out {args.out} --steps {args.steps} "
        f"--seed {args.seed}",
        "seed": cfg.seed,
        "config": {k: getattr(cfg, k) for k in ("steps", "batch", "crop", "lr", "weight_decay",
                                               "threads", "width", "pretrain_fraction",
                                               "mine_fraction", "positive_crops",
                                               "positive_crops_max_share",
                                               "source_draw", "scale_range", "min_fill",
                                               "image_loss_weight", "dice_weight",
                                               "group_weights")},
        "train_seconds": max(f["seconds"] for f in fits),
        "refit": refit,
        "ensemble": {"members": n_members, "seeds": seeds,
                     "rule": "the mean of the members' logits"} if n_members > 1 else None,
        "validation_model_file": (path.stem + ".validation" + path.suffix) if refit else None,
        "total_seconds": seconds,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, load average at the end "
                   f"{la[0]:.1f}/{la[1]:.1f}/{la[2]:.1f} (shared machine)",
        "parameters": count_parameters(shipped_model),
        "file_bytes": path.stat().st_size,
        "opset": OPSET,
        "export_max_abs_error": err,
        "classes": list(CLASSES),
        "temperature": meta["temperature"],
        "thresholds": meta["thresholds"],
        "threshold_rule": f"per class, on the grid 0.05…0.95, the largest pooled pixel F1 + "
                          f"image TPR − image FPR on the validation sources among thresholds "
                          f"whose image-level FPR on validation negatives is ≤ {args.max_fpr} "
                          f"(else among all)",
        "protocol": "whole sources held out for validation (a clip, a dataset folder is never "
                    "split"
                    + (f"; {', '.join(split)} split in two by recording event — one fire and "
                       "its camera views never on both sides —, named :events-1 / :events-2"
                       if split else "")
                    + "): " + ", ".join(s.name for s in val_sources) + "; synthetic sources "
                    "used for pre-training only (the first "
                    f"{cfg.pretrain_fraction:.0%} of the steps) and never scored"
                    + ("; the shipped network is a refit of the same recipe and seed on all "
                       "sources, validation sources included, with the validation network's "
                       "temperatures and thresholds" if refit else ""),
        "sources": {
            "train": [d for d in train_desc if d["group"] != "synthetic"],
            "pretrain": [d for d in train_desc if d["group"] == "synthetic"],
            "validation": [_describe(args.data, s) for s in val_sources],
        },
        "validation": validation,
        "losses_every_25": fit["losses"][::25],
        **({"losses_every_25_shipped": refit_fits[0]["losses"][::25]} if refit else {}),
        "issues": issues,
        "notes": notes,
    }
    write_card(out, card)
    stem = card_stem(path.name)
    log(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB), {stem}.json, {stem}.md "
        f"in {out}; max |ONNX - PyTorch| {err:.2e}; {seconds / 60:.1f} min in all")
    if validation["pooled"]:
        log(json.dumps(validation["pooled"], indent=1))
    return card


def run(args: argparse.Namespace) -> int:
    train_detector(args)
    return 0
