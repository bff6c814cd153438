"""Evaluation of the smoke methods on the real data (issue 6; numbers in ``docs/smoke.md``).

``python -m firesight.smoke.evaluate --data ../shared/data --out smoke-eval`` runs everything:

1. ``smoke-masks/``: supervised EKF tuning on split ``half`` (sorted positions 0, 2, 4, …) for
   both rule tables; pixel precision / recall / F1 of every method on split ``other-half``
   (positions 1, 3, 5, …) — never on a tuning image. The detectors run over the held-out images
   in sorted order as one source, as ``firesight detect FOLDER`` would.
2. ``smoke-polygons/``: region hit rate — an image is a hit when at least one detected blob has
   at least half of its area inside the (coarse) smoke polygon; also the share of detected
   pixels inside the polygons.
3. ``smoke-video/``: frames until the first smoke alarm, frames 0–81 only.
4. ``image-labels/*/nofire|normal``: false smoke alarms per image — an image counts when the
   detector (fresh for each image) reports a smoke region of at least ``alarm.min_area`` pixels.

Writes ``results.json``, ``results.md``, the membership-function figures (Figs. 5.4/5.6) and the
comparison figure (Fig. 5.5).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import Config
from ..errors import SourceError
from ..io.sources import VideoSource, read_image
from ..methods.registry import make_detector
from ..pipeline.detector import Detector
from ..types import Frame
from .data import find_mask_pairs, find_polygon_images, load_pair, split_pairs
from .ekf import TrainingPool, train_supervised
from .fuzzy import RULE_TABLES
from .params import SmokeModel, initial_params, save_model

__all__ = ["PixelScore", "Variant", "score_masks", "evaluate", "main"]


@dataclass
class PixelScore:
    """Pixel counts summed over images, plus the mean of per-image F1."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    per_image_f1: list[float] = dataclasses.field(default_factory=list)

    def add(self, pred: np.ndarray, truth: np.ndarray) -> None:
        tp = int((pred & truth).sum())
        fp = int((pred & ~truth).sum())
        fn = int((~pred & truth).sum())
        self.tp += tp
        self.fp += fp
        self.fn += fn
        self.per_image_f1.append(2 * tp / max(2 * tp + fp + fn, 1))

    @property
    def precision(self) -> float:
        return self.tp / max(self.tp + self.fp, 1)

    @property
    def recall(self) -> float:
        return self.tp / max(self.tp + self.fn, 1)

    @property
    def f1(self) -> float:
        return 2 * self.tp / max(2 * self.tp + self.fp + self.fn, 1)

    def row(self) -> dict[str, float]:
        return {"precision": self.precision, "recall": self.recall, "f1": self.f1,
                "mean_image_f1": float(np.mean(self.per_image_f1)) if self.per_image_f1 else 0.0}


@dataclass(frozen=True)
class Variant:
    """One evaluated configuration: a method and its ``[smoke]`` settings."""

    label: str
    method: str
    params: str = "learned"
    rules: str = "table-5.1"

    def config(self) -> Config:
        c = Config()
        return dataclasses.replace(c, smoke=dataclasses.replace(c.smoke, params=self.params,
                                                                 rules=self.rules))

    def detector(self) -> Detector:
        return make_detector(self.method, self.config())


def _frames(images: Iterable[tuple[str, np.ndarray]], source: str) -> Iterable[Frame]:
    for k, (name, img) in enumerate(images):
        yield Frame(img, k, float(k), name, source)


def score_masks(variant: Variant, data: list[tuple[str, np.ndarray, np.ndarray]]) -> PixelScore:
    """Run ``variant`` over ``data`` (name, image, truth) in order as one source; score masks."""
    det = variant.detector()
    sc = PixelScore()
    for frame, (_, _, truth) in zip(_frames(((n, i) for n, i, _ in data), "eval"), data,
                                    strict=True):
        sc.add(det.process(frame).mask, truth)
    return sc


def _train(pool: TrainingPool, rules: str, files: list[str], out: Path) -> Path:
    res = train_supervised(pool, initial_params(), RULE_TABLES[rules])
    meta = {"source": "firesight.smoke.evaluate", "split": "half", "files": files,
            "error_before": res.errors[0], "error_after": res.errors[-1]}
    return save_model(out, SmokeModel(res.params, RULE_TABLES[rules], meta))


def _variants(models: dict[str, Path]) -> list[Variant]:
    out = [Variant("smoke-otsu", "smoke-otsu"), Variant("smoke (default config)", "smoke")]
    for rules in ("table-5.1", "corrected"):
        out.append(Variant(f"smoke-fixed, initial, {rules}", "smoke-fixed", "initial", rules))
        out.append(Variant(f"smoke, initial, {rules}", "smoke", "initial", rules))
        out.append(Variant(f"smoke-fixed, tuned, {rules}", "smoke-fixed", str(models[rules])))
        out.append(Variant(f"smoke, tuned, {rules}", "smoke", str(models[rules])))
    return out


def _polygons(variant: Variant, root: Path) -> dict[str, float]:
    det = variant.detector()
    hits = 0
    inside = total = 0
    n = 0
    for k, item in enumerate(find_polygon_images(root)):
        img = read_image(item.image)
        truth = item.mask(img.shape[:2])
        det.reset()  # unrelated photographs: a fresh start for each
        res = det.process(Frame(img, k, float(k), item.image.stem, "polygons"))
        n += 1
        inside += int((res.mask & truth).sum())
        total += int(res.mask.sum())
        for d in res.detections:
            x, y, w, h = d.bbox
            blob = res.mask[y:y + h, x:x + w]
            if (blob & truth[y:y + h, x:x + w]).sum() >= 0.5 * blob.sum():
                hits += 1
                break
    return {"images": n, "hit_rate": hits / max(n, 1),
            "detected_inside_polygon": inside / max(total, 1)}


PLUME_ZONE = (148, 323, 122, 37)
"""``(x, y, w, h)`` of the smoke plume in ``hpwren-timelapse.mp4``, read off the green boxes
burned into frames ≥ 82 by someone else's detector (frame 120); approximate, used only to say
whether an alarm in frames 0–81 is on the plume's place."""


def _video(variant: Variant, path: Path, last: int = 81, settle: int = 10,
           zone: tuple[int, int, int, int] = PLUME_ZONE) -> dict[str, object]:
    """First alarm; first alarm-worthy track *born after* frame ``settle`` (a region that
    appears, rather than the static scene); first alarm-worthy track overlapping the plume
    zone (box IoU ≥ 0.1, so the whole-width horizon band does not count). The alarm rule (N of
    M frames with area ≥ min_area) is replayed per track."""
    from ..pipeline.tracking import bbox_iou

    zone_first = zone_bbox = None
    cfg = variant.config()
    det = variant.detector()
    first = bbox = None
    new_first = new_bbox = None
    born: dict[int, int] = {}
    seen: dict[int, list[int]] = {}
    n = 0
    with VideoSource(path) as src:
        for frame in src:
            if frame.index > last:
                break
            n += 1
            res = det.process(frame)
            if res.alarm and first is None:
                first = frame.index
                bbox = list(max(res.detections, key=lambda d: d.area).bbox)
            for d in res.detections:
                born.setdefault(d.track_id, frame.index)
                if d.area >= cfg.alarm.min_area:
                    seen.setdefault(d.track_id, []).append(frame.index)
                hits = [f for f in seen.get(d.track_id, []) if f > frame.index - cfg.alarm.m]
                if len(hits) < cfg.alarm.n:
                    continue
                if new_first is None and born[d.track_id] > settle:
                    new_first, new_bbox = frame.index, list(d.bbox)
                if zone_first is None and bbox_iou(d.bbox, zone) >= 0.1:
                    zone_first, zone_bbox = frame.index, list(d.bbox)
    return {"frames": n, "first_alarm_frame": first, "alarm_bbox": bbox,
            "first_new_track_alarm_frame": new_first, "new_track_bbox": new_bbox,
            "first_plume_zone_alarm_frame": zone_first, "plume_zone_bbox": zone_bbox}


def _negatives(variant: Variant, root: Path) -> dict[str, object]:
    det = variant.detector()
    min_area = variant.config().alarm.min_area
    per_set: dict[str, list[int]] = {}
    for folder in sorted(root.glob("*/*")):
        if folder.name not in ("nofire", "normal"):
            continue
        flags = per_set.setdefault(f"{folder.parent.name}/{folder.name}", [])
        for k, p in enumerate(sorted(folder.iterdir())):
            try:
                img = read_image(p)
            except SourceError:  # not an image (or unreadable): skipped, counted nowhere
                continue
            det.reset()
            res = det.process(Frame(img, k, 0.0, p.stem, folder.name))
            flags.append(int(any(d.area >= min_area for d in res.detections)))
    out: dict[str, object] = {k: {"images": len(v), "false_alarm_rate": float(np.mean(v))}
                              for k, v in per_set.items()}
    allv = [x for v in per_set.values() for x in v]
    out["all"] = {"images": len(allv), "false_alarm_rate": float(np.mean(allv)) if allv else 0.0}
    return out


def _figures(out: Path, models: dict[str, Path], test: list[tuple[str, np.ndarray, np.ndarray]],
             best: Variant) -> None:
    from .params import load_model
    from .plots import plot_comparison, plot_memberships

    for rules, path in models.items():
        plot_memberships(initial_params(), load_model(path).params,
                         out / f"memberships-{rules}.png",
                         f"Membership functions, rules {rules}:\ninitial (dashed, Fig. 5.4) "
                         f"and EKF-tuned on smoke-masks half (solid, Fig. 5.6)")
    otsu = Variant("smoke-otsu", "smoke-otsu").detector()
    prop = best.detector()
    rows, names, truths = [], [], []
    for k, (name, img, truth) in enumerate(test):
        f = Frame(img, k, float(k), name, "fig")
        o, p = otsu.process(f).mask, prop.process(f).mask
        if k % 3 == 0 and len(rows) < 4:
            rows.append((img, o, p))
            names.append(name)
            truths.append(truth)
    plot_comparison(rows, out / "comparison-fig5.5.png", names, truths)


def evaluate(data: Path, out: Path, log: Callable[[str], None] = print) -> dict[str, object]:
    """Run the whole evaluation (module doc); returns and writes the results."""
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    pairs = find_mask_pairs(data / "smoke-masks")
    tune, held = split_pairs(pairs, "half"), split_pairs(pairs, "other-half")
    tune_data = [load_pair(p) for p in tune]
    pool = TrainingPool.from_images([a for a, _ in tune_data], [b for _, b in tune_data])
    models = {r: _train(pool, r, [p.name for p in tune], out / f"tuned-{r}.toml")
              for r in ("table-5.1", "corrected")}
    test = [(p.name, *load_pair(p)) for p in held]
    results: dict[str, object] = {
        "tuning_files": [p.name for p in tune],
        "scoring_files": [p.name for p in held],
    }
    variants = _variants(models)
    masks = {}
    for v in variants:
        masks[v.label] = score_masks(v, test).row()
        log(f"smoke-masks  {v.label:<32} " + "  ".join(f"{k} {x:.4f}"
                                                       for k, x in masks[v.label].items()))
    results["smoke_masks"] = masks
    main_variants = [v for v in variants if v.params != "initial" or v.method == "smoke-otsu"]
    main_variants += [v for v in variants if v.label == "smoke-fixed, initial, table-5.1"]
    for key, fn, sub in (("smoke_polygons", _polygons, "smoke-polygons"),
                         ("smoke_video", _video, "smoke-video/hpwren-timelapse.mp4"),
                         ("negatives", _negatives, "image-labels")):
        path = data / sub
        if not path.exists():
            log(f"skipping {key}: {path} absent")
            continue
        res = {}
        for v in main_variants:
            res[v.label] = fn(v, path)
            log(f"{key:<13}{v.label:<32} {res[v.label]}")
        results[key] = res
    best = max((v for v in variants if v.method != "smoke-otsu"),
               key=lambda v: masks[v.label]["f1"] if v.params != "initial" else -1.0)
    results["best_tuned_on_heldout"] = best.label
    _figures(out, models, test, best)
    results["seconds"] = time.perf_counter() - t0
    (out / "results.json").write_text(json.dumps(results, indent=2), encoding="utf-8")
    (out / "results.md").write_text(to_markdown(results), encoding="utf-8")
    return results


def to_markdown(results: dict[str, object]) -> str:
    """The results as Markdown tables."""
    lines = ["| method | precision | recall | F1 | mean per-image F1 |", "|---|---|---|---|---|"]
    for k, r in results["smoke_masks"].items():  # type: ignore[union-attr]
        lines.append(f"| {k} | {r['precision']:.4f} | {r['recall']:.4f} | {r['f1']:.4f} | "
                     f"{r['mean_image_f1']:.4f} |")
    video_cols = ("first_alarm_frame", "alarm_bbox", "first_new_track_alarm_frame",
                  "new_track_bbox", "first_plume_zone_alarm_frame", "plume_zone_bbox")
    for key, cols in (("smoke_polygons", ("hit_rate", "detected_inside_polygon")),
                      ("smoke_video", video_cols)):
        if key not in results:
            continue
        lines += ["", f"| {key} method | " + " | ".join(cols) + " |",
                  "|---|" + "---|" * len(cols)]
        for k, r in results[key].items():  # type: ignore[union-attr]
            vals = [f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]) for c in cols]
            lines.append(f"| {k} | " + " | ".join(vals) + " |")
    if "negatives" in results:
        sets = None
        for k, r in results["negatives"].items():  # type: ignore[union-attr]
            if sets is None:
                sets = list(r)
                lines += ["", "| negatives: false smoke alarms per image | " + " | ".join(
                    f"{s} ({r[s]['images']})" for s in sets) + " |",
                    "|---|" + "---|" * len(sets)]
            lines.append(f"| {k} | " + " | ".join(f"{r[s]['false_alarm_rate']:.3f}"
                                                   for s in sets) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Evaluate the smoke methods on the real data.")
    ap.add_argument("--data", type=Path, default=Path("../shared/data"))
    ap.add_argument("--out", type=Path, default=Path("smoke-eval"))
    args = ap.parse_args(argv)
    evaluate(args.data, args.out)
    print((args.out / "results.md").read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

