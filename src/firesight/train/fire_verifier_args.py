"""``firesight train fire-verifier DATA --out MODEL.json``: train the fire candidate verifier of
method ``learned`` (:mod:`firesight.learned.verifier`; protocol in
:mod:`firesight.train.fire_verifier`).

Reads the candidates of the network file (``--model``, default the shipped one) on the
detector's training sources, fits gradient-boosted trees on them, chooses the threshold on the
detector's validation sources and writes the verifier (JSON), its model card (``.md`` and
``.card.json`` next to it). Needs scikit-learn at train time only (``pip install
'firesight[train-ir]'``); the verifier runs with NumPy. A few minutes on one core.

Reproduce the shipped verifier:
``firesight train fire-verifier ../shared/data --out src/firesight/learned/fire_verifier.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

from .detector_args import DEFAULT_SPLIT_EVENTS, DEFAULT_VALIDATION, at_least_one

__all__ = ["add_arguments", "run", "DEFAULT_TRAINING"]

DEFAULT_TRAINING = [
    "fire-smoke-masks/*", "image-labels/cair:events-2", "image-labels/forest250-train",
    "visible-fire-boxes/roboflow-fire8", "visible-fire-video/*",
]
"""Sources the trees learn from (the detector's validation sources are taken out of these
patterns): every fire-labelled visible source the detector trained on. Smoke-only sets carry no
fire label and are not read."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", type=Path, help="data root (../shared/data)")
    p.add_argument("--out", required=True, type=Path,
                   help="verifier file to write (.json); the card goes next to it (.md, "
                   ".card.json)")
    p.add_argument("--model", type=Path, default=None,
                   help="the network file whose candidates are verified (default: the shipped "
                   "fire_smoke.onnx)")
    p.add_argument("--train", default=",".join(DEFAULT_TRAINING),
                   help="comma-separated fnmatch patterns of the training sources (minus "
                   "--val)")
    p.add_argument("--val", default=",".join(v for v in DEFAULT_VALIDATION
                                               if not v.startswith("smoke")),
                   help="patterns of the validation sources (the threshold is chosen on them; "
                   "default: the detector's fire validation sources)")
    p.add_argument("--keep", type=float, default=0.95,
                   help="threshold rule: every validation source keeps ≥ this share of the "
                   "labelled fire pixels and of the images/frames found of the network alone "
                   "(at its own threshold; default 0.95)")
    p.add_argument("--candidate-threshold", type=float, default=None,
                   help="calibrated fire probability a candidate pixel needs (default "
                   "0.3, below the network's own threshold: the trees decide; the network's "
                   "own threshold gives candidates as in the first verifier)")
    p.add_argument("--frame-step", type=at_least_one, default=3, metavar="N",
                   help="every N-th video frame of the training sources (default 3)")
    p.add_argument("--val-frame-step", type=at_least_one, default=1, metavar="N",
                   help="every N-th video frame of the validation sources, where the threshold "
                   "is chosen (default 1: every frame; a small fire's share found differs by "
                   "up to 0.16 between the three phases of every third frame)")
    p.add_argument("--second-side", type=int, default=0, metavar="PX",
                   help="a two-scale verifier: its pieces also get the network's fire "
                   "probability from a second run on the image shrunk to this long side "
                   "(384 = the training images' size; docs/learned.md, \"A two-scale "
                   "verifier\"); method `learned` then runs that second pass on frames with "
                   "candidates (default 0: one scale)")
    p.add_argument("--max-side", type=int, default=640, metavar="PX",
                   help="read images with the long side at most this many px (default 640; 0 "
                   "= at their own size, as `firesight eval` and `firesight detect` read them)")
    p.add_argument("--still-side", type=int, default=0, metavar="PX",
                   help="still images get the map method `learned` gives a still with "
                   "[learned] still_second_side = PX: also run shrunk to this long side and "
                   "the two maps combined; video frames get one run, as after a video's first "
                   "frame (default 0: one run everywhere; 384 measured and not shipped: "
                   "docs/learned.md, \"The second scale on stills only\")")
    p.add_argument("--still-combine", choices=("min", "mean"), default="mean",
                   help="how those two maps are combined (default mean, as the preset's "
                   "[learned] network_second_combine)")
    p.add_argument("--scene", nargs="?", const="shipped", default=None, metavar="ENCODER",
                   help="scene features: each piece also gets the principal components of its "
                   "image's scene vector (the ImageNet encoder file of `firesight train "
                   "scene-encoder`; no value = the shipped scene.onnx). The still verifier of "
                   "the `learned` preset is trained with it (docs/learned.md, \"A scene "
                   "encoder for stills\")")
    p.add_argument("--scene-components", type=at_least_one, default=16, metavar="K",
                   help="principal components of the scene vector the trees read (default 16)")
    p.add_argument("--seed", type=int, default=0, help="random state of the trees (default 0)")


def run(args: argparse.Namespace) -> int:
    try:
        from sklearn.ensemble import HistGradientBoostingClassifier
    except ImportError as exc:
        from ..errors import FiresightError

        raise FiresightError("firesight train fire-verifier needs scikit-learn: pip install "
                             f"'firesight[train-ir]' ({exc})") from None

    import numpy as np

    from ..errors import InputError
    from ..ir.verifier import TreeEnsemble
    from ..learned.runtime import SegmentationModel
    from ..learned.verifier import FEATURES, SECOND, FireVerifier, file_sha256
    from .card import source_licence
    from .fire_verifier import (
        CANDIDATE_THRESHOLD,
        HYPER,
        choose_threshold,
        collect,
        fit_scene_projection,
        fit_temperature,
        meets_rule,
        source_scores,
    )

    t0 = time.perf_counter()
    val = [v for v in args.val.split(",") if v]
    train = [t for t in args.train.split(",") if t]
    model = SegmentationModel(args.model)
    cth = CANDIDATE_THRESHOLD if args.candidate_threshold is None else args.candidate_threshold
    if not 0.0 < cth < 1.0:
        raise InputError("--candidate-threshold", f"must be in (0, 1), got {cth}")
    if args.max_side < 0:
        raise InputError("--max-side", f"must be ≥ 0 (0 = own size), got {args.max_side}")
    if args.second_side < 0:
        raise InputError("--second-side", f"must be ≥ 0 (0 = one scale), got {args.second_side}")
    if args.still_side < 0:
        raise InputError("--still-side", f"must be ≥ 0 (0 = one run), got {args.still_side}")
    stills = ({"still_side": args.still_side, "still_combine": args.still_combine}
              if args.still_side else {})
    encoder = None
    if args.scene is not None:
        from ..learned.scene import DEFAULT_SCENE, SceneEncoder

        encoder = SceneEncoder(None if args.scene == "shipped" else args.scene)
    # a validation source is never trained on, whatever --train matches (excluded when read)
    tr = collect(args.data, model, train, frame_step=args.frame_step,
                 split_events=DEFAULT_SPLIT_EVENTS, exclude=val, candidate_threshold=cth,
                 second_side=args.second_side, max_side=args.max_side, scene=encoder, **stills)
    x, y, _, src, _ = tr.arrays()
    use = y >= 0
    if use.sum() == 0 or len(set(y[use])) < 2:
        raise InputError(str(args.data), "no labelled fire and not-fire candidate pieces in "
                         f"the training sources {train}")
    projection = None
    if encoder is not None:
        shipped = encoder.path.resolve() == DEFAULT_SCENE.resolve()
        projection = fit_scene_projection(tr.scene_array()[use], args.scene_components,
                                          "" if shipped else str(encoder.path),
                                          file_sha256(encoder.path))
        x = np.hstack([x, projection.project(tr.scene_array())])
    clf = HistGradientBoostingClassifier(**HYPER, random_state=args.seed).fit(x[use], y[use])
    trees = TreeEnsemble.from_sklearn(clf)
    va = collect(args.data, model, val, frame_step=args.val_frame_step,
                 split_events=DEFAULT_SPLIT_EVENTS, candidate_threshold=cth,
                 second_side=args.second_side, max_side=args.max_side, scene=encoder, **stills)
    xv, yv, _, _, _ = va.arrays()
    if projection is not None:
        xv = np.hstack([xv, projection.project(va.scene_array())])
    pv = trees.predict_proba(xv)
    threshold, scores = choose_threshold(va, pv, args.keep)
    rule_met = meets_rule(scores, args.keep)
    if not rule_met:
        print(f"firesight train fire-verifier: warning: no threshold keeps {args.keep} of every "
              "validation source's fire pixels and found share of the network alone; the "
              f"lowest, {threshold:.2f}, is used (the card records rule_met: false)",
              file=sys.stderr)
    temperature = fit_temperature(pv, yv)
    before = source_scores(va, pv, None)
    train_counts = {}
    for s in sorted(set(src[use])):
        m = use & (src == s)
        train_counts[s] = {"fire": int((y[m] == 1).sum()), "not_fire": int((y[m] == 0).sum())}
    seconds = time.perf_counter() - t0
    meta = {
        "network": model.info.path.name, "command": " ".join(["firesight", *sys.argv[1:]]),
        "seed": args.seed, "hyper": HYPER, "keep": args.keep, "frame_step": args.frame_step,
        "val_frame_step": args.val_frame_step,
        "candidate_threshold": cth, "second_side": args.second_side,
        **({} if rule_met else {"rule_met": False}),
        "max_side": args.max_side,
        **stills,
        **({"scene": {"encoder": encoder.path.name, "components": args.scene_components,
                      "weights": encoder.meta.get("weights", "")}} if encoder else {}),
        "network_threshold": model.info.thresholds["fire"],
        "training": train_counts, "validation": {"before": before, "at_threshold": scores},
        "seconds": round(seconds, 1),
        "machine": f"{platform.machine()}, {platform.python_version()}",
    }
    ver = FireVerifier(trees, FEATURES + (SECOND if args.second_side else ())
                       + (projection.names if projection is not None else ()), float(threshold),
                       file_sha256(model.info.path), meta, str(args.out), temperature, cth,
                       args.second_side, projection)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    ver.save(args.out)
    card = {"meta": meta, "threshold": threshold, "temperature": temperature,
            "candidate_threshold": cth, "licences":
            {s: source_licence(args.data, s.split(":")[0]) for s in [*train_counts, *before]}}
    args.out.with_suffix(".card.json").write_text(json.dumps(card, indent=1) + "\n")
    args.out.with_suffix(".md").write_text(_card_md(ver, card))
    print(f"wrote {args.out} (threshold {threshold:.2f}, {len(use.nonzero()[0])} training "
          f"pieces, {seconds / 60:.1f} min) and its card {args.out.with_suffix('.md')}")
    return 0


def _every(k: int) -> str:
    return "every frame" if k == 1 else f"every {k}-th frame"


def _f(v) -> str:
    return "–" if v is None else f"{v:.3f}"


def _card_md(ver, card: dict) -> str:
    m = card["meta"]
    L = ["# Fire candidate verifier of method `learned` — model card", "",
         f"Gradient-boosted trees (scikit-learn `HistGradientBoostingClassifier`, {m['hyper']}, "
         f"seed {m['seed']}) over {len(ver.features)} features of each candidate piece of the "
         f"network `{m['network']}` (sha256 {ver.network_sha256[:12]}…); runs with NumPy "
         "(`firesight.learned.verifier`). Not in the thesis.", "",
         *([f"Two scales: its last two features ({', '.join(ver.features[-2:])}) are the network's "
            f"fire probability over the piece from a second run on the frame shrunk to a "
            f"{ver.second_side}-px long side (frames not above it: their own map); method "
            "`learned` runs that pass on frames with candidate pieces.", ""]
           if ver.second_side else []),
         *([f"Its pieces are those of the maps method `learned` gives: on still images the "
            f"{m['still_combine']} of the network's run at the image's size and at a "
            f"{m['still_side']}-px long side (`[learned] still_second_side`), on video frames "
            "one run.", ""] if m.get("still_side") else []),
         *([f"Scene features: its last {m['scene']['components']} features are the principal "
            f"components (fitted on its training pieces) of the image's scene vector from "
            f"`{m['scene']['encoder']}` ({m['scene']['weights']}; `firesight train "
            "scene-encoder`).", ""] if m.get("scene") else []),
         f"Command: `{m['command']}` ({m['seconds'] / 60:.1f} min on {m['machine']}).", "",
         "## Protocol", "",
         f"Candidates: the pieces of the network's fire mask at **p ≥ "
         f"{m['candidate_threshold']:g}** (the network's own threshold is "
         f"{m['network_threshold']:g}; method `learned` cuts its candidates at the verifier's "
         "value), after the tail's opening, ≥ `[blobs] min_area` px. Trees fitted on the "
         "candidate pieces of the training sources only (the detector's training sources; "
         "labels: docs/learned.md, \"A candidate verifier\"). The threshold "
         f"**{ver.threshold:.2f}** is the highest of 0.05…0.95 at which every validation source "
         f"with fire keeps ≥ {m['keep']} × the labelled fire pixels and the found share of the "
         "network alone (at its own threshold, no verifier); the scores below are on those "
         "same validation sources (the threshold was chosen on them, the trees never saw "
         "them). A kept piece's score is its P calibrated as "
         f"σ(logit P / T), T = **{ver.temperature:g}** fitted (log-loss) on the labelled "
         "validation pieces.", "",
         "## Training data (pieces) and licences", "",
         "| source | fire pieces | not-fire pieces | licence (provenance) |", "|---|---|---|---|"]
    for s, c in m["training"].items():
        lic = card["licences"].get(s, {})
        L.append(f"| {s} | {c['fire']} | {c['not_fire']} | {lic.get('licence', '?')} "
                 f"({lic.get('provenance', '')}) |")
    L += ["", "## Validation sources: network alone → candidates → with the verifier", "",
          "Found / flagged: share of the fire / fire-free images (frames) with a piece; the "
          "network alone at its own threshold, the candidates without the verifier, the "
          "verified candidates. Fire pixels: labelled fire pixels in the kept pieces / in the "
          "network alone's.", "",
          "| source | found | flagged (fire-free items) | fire pixels | not-fire pieces kept |",
          "|---|---|---|---|---|"]
    b, a = m["validation"]["before"], m["validation"]["at_threshold"]
    for s in a:
        L.append(f"| {s} | {_f(a[s]['network_found'])} → {_f(b[s]['found'])} → "
                 f"{_f(a[s]['found'])} | {_f(a[s]['network_flagged'])} → {_f(b[s]['flagged'])} → "
                 f"{_f(a[s]['flagged'])} | {_f(a[s]['fire_px_vs_network'])} | "
                 f"{_f(a[s]['not_fire_pieces_kept'])} |")
    side = m.get("max_side", 640)
    read = f"with the long side ≤ {side} px" if side else "at their own size"
    L += ["", f"Pieces are on images read {read} "
          f"(video: {_every(m['frame_step'])} of the training sources, "
          f"{_every(m.get('val_frame_step', m['frame_step']))} of the validation sources); the "
          "harness (`firesight eval`) reads full-size images "
          "and merges pieces, so its numbers differ.", ""]
    return "\n".join(L)
