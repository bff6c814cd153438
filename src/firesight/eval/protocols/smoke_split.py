"""``smoke-split``: the smoke methods on the real data, tuned and scored on disjoint halves
(issue 6; numbers in ``docs/notes/smoke.md``).

``firesight eval --protocol smoke-split --data ../shared/data --out smoke-eval`` runs:

1. ``smoke-masks/``: supervised EKF tuning on split ``half`` (sorted positions 0, 2, 4, …) for
   both rule tables; pixel precision / recall / F1 of every method on split ``other-half``
   (positions 1, 3, 5, …) — never on a tuning image. The detectors run over the held-out images
   in sorted order as one source, as ``firesight detect FOLDER`` would.
2. ``smoke-polygons/``: region hit rate — an image is a hit when at least one detected blob has
   at least half of its area inside the (coarse) smoke polygon; also the share of detected
   pixels inside the polygons.
3. ``smoke-video/``: frames until the first smoke alarm, up to the video's ``last_frame``, and
   the first alarm on a track overlapping the plume zone; both from
   ``smoke_video_zones.toml`` (package data), not code.
4. ``image-labels/*/nofire|normal``: false smoke alarms per image — an image counts when the
   detector (fresh for each image) reports a smoke region of at least ``alarm.min_area`` pixels.

Scores come from :mod:`firesight.eval.metrics`; an undefined ratio (e.g. precision of a method
that marks no pixel) is ``null`` in ``results.json`` and ``–`` in ``results.md``. Writes
``results.json``, ``results.md``, the tuned models ``tuned-<rules>.toml``, the
membership-function figures (Figs. 5.4/5.6) and the comparison figure (Fig. 5.5).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import tomllib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ...config import Config
from ...errors import InputError, SourceError
from ...io.sources import VideoSource, read_image
from ...methods.registry import make_detector
from ...pipeline.detector import Detector
from ...smoke.ekf import TrainingPool, train_supervised
from ...smoke.fuzzy import RULE_TABLES
from ...smoke.params import SmokeModel, initial_params, save_model
from ...types import Frame
from .. import metrics as M
from ..datasets.smoke_sets import find_mask_pairs, find_polygon_images, load_pair, split_pairs
from . import Protocol
from ._common import default_data, fmt

__all__ = ["PixelScore", "Variant", "VideoZone", "video_zones", "score_masks", "evaluate",
           "to_markdown", "PROTOCOL"]


@dataclass
class PixelScore:
    """Pixel counts summed over images, plus the per-image F1 (None where undefined)."""

    counts: M.Counts = field(default_factory=M.Counts)
    per_image_f1: list[float | None] = field(default_factory=list)

    def add(self, pred: np.ndarray, truth: np.ndarray) -> None:
        c = M.pixel_counts(pred, truth)
        self.counts = self.counts + c
        self.per_image_f1.append(M.f1_score(c))

    @property
    def precision(self) -> float | None:
        return M.precision(self.counts)

    @property
    def recall(self) -> float | None:
        return M.recall(self.counts)

    @property
    def f1(self) -> float | None:
        return M.f1_score(self.counts)

    def row(self) -> dict[str, float | None]:
        """Pooled precision, recall, F1 and the mean per-image F1 over the images where it is
        defined."""
        return {"precision": self.precision, "recall": self.recall, "f1": self.f1,
                "mean_image_f1": M.mean_defined(self.per_image_f1)[0]}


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


@dataclass(frozen=True)
class VideoZone:
    """The hand-read annotation of one smoke video (``smoke_video_zones.toml``)."""

    video: str
    zone: tuple[int, int, int, int]
    last_frame: int
    note: str = ""


def video_zones(path: Path | None = None) -> dict[str, VideoZone]:
    """The smoke-video annotations: ``path``, or the shipped ``smoke_video_zones.toml``."""
    if path is None:
        text = resources.files(__package__).joinpath("smoke_video_zones.toml").read_text(
            encoding="utf-8")
        where = "smoke_video_zones.toml"
    else:
        text, where = Path(path).read_text(encoding="utf-8"), str(path)
    try:
        data = tomllib.loads(text)
        return {k: VideoZone(k, tuple(int(v) for v in d["zone"]), int(d["last_frame"]),  # type: ignore[arg-type]
                             str(d.get("note", ""))) for k, d in data.items()}
    except (tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as exc:
        raise InputError(where, f"not a smoke-video zone file ({exc})") from None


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
    meta = {"source": "firesight eval --protocol smoke-split", "split": "half", "files": files,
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


def _polygons(variant: Variant, root: Path) -> dict[str, float | None]:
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
    return {"images": n, "hit_rate": M.ratio(hits, n),
            "detected_inside_polygon": M.ratio(inside, total)}


def _video(variant: Variant, path: Path, zone: VideoZone, settle: int = 10
           ) -> dict[str, object]:
    """First alarm; first alarm-worthy track *born after* frame ``settle`` (a region that
    appears, rather than the static scene); first alarm-worthy track overlapping the plume
    zone (box IoU ≥ 0.1, so the whole-width horizon band does not count). Alarm-worthiness is
    :class:`~firesight.eval.metrics.TrackAlarmReplay` with the ``[alarm]`` settings."""
    cfg = variant.config()
    det = variant.detector()
    replay = M.TrackAlarmReplay(cfg.alarm.n, cfg.alarm.m, cfg.alarm.min_area)
    first = bbox = None
    new_first = new_bbox = None
    zone_first = zone_bbox = None
    n = 0
    with VideoSource(path) as src:
        for frame in src:
            if frame.index > zone.last_frame:
                break
            n += 1
            res = det.process(frame)
            if res.alarm and first is None:
                first = frame.index
                bbox = list(max(res.detections, key=lambda d: d.area).bbox)
            for d in res.detections:
                if not replay.update(frame.index, d.track_id, d.area):
                    continue
                if new_first is None and replay.born(d.track_id) > settle:
                    new_first, new_bbox = frame.index, list(d.bbox)
                if zone_first is None and M.box_iou(d.bbox, zone.zone) >= 0.1:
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
    out: dict[str, object] = {k: {"images": len(v), "false_alarm_rate": M.ratio(sum(v), len(v))}
                              for k, v in per_set.items()}
    allv = [x for v in per_set.values() for x in v]
    out["all"] = {"images": len(allv), "false_alarm_rate": M.ratio(sum(allv), len(allv))}
    return out


def _figures(out: Path, models: dict[str, Path], test: list[tuple[str, np.ndarray, np.ndarray]],
             best: Variant) -> None:
    from ...smoke.params import load_model
    from ...smoke.plots import plot_comparison, plot_memberships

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


VIDEO = "smoke-video/hpwren-timelapse.mp4"
"""The smoke video scored in part 3 (its zone: :func:`video_zones`)."""


def evaluate(data: Path, out: Path, log: Callable[[str], None] = print,
             zones: dict[str, VideoZone] | None = None) -> dict[str, object]:
    """Run the whole protocol (module doc); returns and writes the results."""
    zones = video_zones() if zones is None else zones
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
        log(f"smoke-masks  {v.label:<32} " + "  ".join(f"{k} {fmt(x, 4)}"
                                                       for k, x in masks[v.label].items()))
    results["smoke_masks"] = masks
    main_variants = [v for v in variants if v.params != "initial" or v.method == "smoke-otsu"]
    main_variants += [v for v in variants if v.label == "smoke-fixed, initial, table-5.1"]
    parts: list[tuple[str, Callable[[Variant, Path], dict], str]] = [
        ("smoke_polygons", _polygons, "smoke-polygons"),
        ("smoke_video", lambda v, p: _video(v, p, zones[VIDEO]), VIDEO),
        ("negatives", _negatives, "image-labels")]
    for key, fn, sub in parts:
        path = data / sub
        if not path.exists():
            log(f"skipping {key}: {path} absent")
            continue
        res = {}
        for v in main_variants:
            res[v.label] = fn(v, path)
            log(f"{key:<13}{v.label:<32} {res[v.label]}")
        results[key] = res

    def tuned_f1(v: Variant) -> float:
        f1 = masks[v.label]["f1"]
        return -1.0 if v.params == "initial" or f1 is None else f1

    best = max((v for v in variants if v.method != "smoke-otsu"), key=tuned_f1)
    results["best_tuned_on_heldout"] = best.label
    _figures(out, models, test, best)
    results["seconds"] = time.perf_counter() - t0
    (out / "results.json").write_text(json.dumps(results, indent=2), encoding="utf-8")
    (out / "results.md").write_text(to_markdown(results), encoding="utf-8")
    return results


def to_markdown(results: dict[str, object]) -> str:
    """The results as Markdown tables (``–`` for undefined values)."""
    lines = ["| method | precision | recall | F1 | mean per-image F1 |", "|---|---|---|---|---|"]
    for k, r in results["smoke_masks"].items():  # type: ignore[attr-defined]
        lines.append(f"| {k} | {fmt(r['precision'], 4)} | {fmt(r['recall'], 4)} | "
                     f"{fmt(r['f1'], 4)} | {fmt(r['mean_image_f1'], 4)} |")
    video_cols = ("first_alarm_frame", "alarm_bbox", "first_new_track_alarm_frame",
                  "new_track_bbox", "first_plume_zone_alarm_frame", "plume_zone_bbox")
    for key, cols in (("smoke_polygons", ("hit_rate", "detected_inside_polygon")),
                      ("smoke_video", video_cols)):
        if key not in results:
            continue
        lines += ["", f"| {key} method | " + " | ".join(cols) + " |",
                  "|---|" + "---|" * len(cols)]
        for k, r in results[key].items():  # type: ignore[attr-defined]
            vals = [f"{r[c]:.3f}" if isinstance(r[c], float) else
                    ("–" if r[c] is None and key == "smoke_polygons" else str(r[c]))
                    for c in cols]
            lines.append(f"| {k} | " + " | ".join(vals) + " |")
    if "negatives" in results:
        sets = None
        for k, r in results["negatives"].items():  # type: ignore[attr-defined]
            if sets is None:
                sets = list(r)
                lines += ["", "| negatives: false smoke alarms per image | " + " | ".join(
                    f"{s} ({r[s]['images']})" for s in sets) + " |",
                    "|---|" + "---|" * len(sets)]
            lines.append(f"| {k} | " + " | ".join(fmt(r[s]["false_alarm_rate"])
                                                   for s in sets) + " |")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    zones = video_zones(args.zones) if args.zones else None
    evaluate(args.data, args.out, zones=zones)
    print((args.out / "results.md").read_text(encoding="utf-8"))
    return 0


def _add(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", type=Path, default=default_data(),
                   help="the data folder (default ../shared/data)")
    p.add_argument("--out", type=Path, default=Path("smoke-eval"),
                   help="output folder (default smoke-eval)")
    p.add_argument("--zones", type=Path,
                   help="smoke-video zone file (default: the shipped smoke_video_zones.toml)")


PROTOCOL = Protocol("smoke-split",
                    "smoke methods: EKF-tuned on smoke-masks half, scored on the other half; "
                    "polygons, video alarm, negatives", _add, run, __doc__ or "")
