"""Evaluation of the IR detector and the registration on the real-data layouts.

Run ``python -m firesight.ir.evaluate {boxes,uav,registration} DATA…`` (``--help`` for options).

``boxes`` — ``thermal-boxes/<site>/`` (``images/*.jpeg`` + YOLO ``labels/*.txt``; class 1 = fire,
class 0 = hot non-fire object). Images are grouped into sequences by file-name prefix (camera:
``A35_``, ``Lepton_``, ``Tau_``) and run in natural order through a fresh detector per sequence,
so LK sees consecutive frames of one fixed camera. Per image with a fire box, a **fire hit** is a
detection box intersecting the fire box, a **strict hit** one with IoU ≥ 0.1 with it (a giant
blob covering half the image "touches" every fire; the strict hit does not count it); a **false
box on a hot object** is a detection box that intersects a class-0 box and not the fire box;
**other false boxes** intersect no labelled box. Compared: ``otsu`` (α → opening → blobs, no
motion rule) and ``ir`` (full method), with any ``[ir]`` variant given by ``--rule``,
``--scope`` or ``--set key=value``; ``--methods`` adds any registered method (e.g.
``ir-plus``), each scored the same way and compared with ``otsu``. The first frame of each
sequence has no flow, so ``ir`` cannot detect there; it counts as a miss.

``uav`` — ``uav-rgb-thermal/<id>/`` (``temperature_c.tiff`` + ``thermal_mask.png``): pixel
precision, recall, F1 and IoU of the Otsu hot mask α (single stills: no previous frame, so no
motion rule) with and without a °C floor; ``--methods`` also scores the final mask of registered
methods (e.g. ``ir-otsu,ir-plus``) on the same still.

``registration`` — ``registration/<pair>/correspondences.json``: H (visible → thermal) fitted by
normalised DLT on all 54 corners; mean and max transfer error in the thermal plane (px) and
back-projected into the visible plane through H⁻¹ (px); k-fold cross-validation (fit on the
other folds, score the held-out corners) against the all-corner fit.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..config import Config
from ..io.sequences import group_by_camera
from ..io.sources import list_frames
from ..methods.ir import IRDetector
from ..methods.registry import make_detector
from ..pipeline.tracking import bbox_iou
from ..types import Frame
from .motion_rule import motion_rule
from .thermal import gray_to_rgb, read_thermal

__all__ = [
    "BoxScores",
    "read_yolo",
    "score_boxes",
    "evaluate_boxes_site",
    "evaluate_uav",
    "evaluate_registration",
    "main",
]


def read_yolo(path: Path, width: int, height: int) -> list[tuple[int, tuple[int, int, int, int]]]:
    """YOLO ``cls xc yc w h`` (normalised) → ``[(cls, (x, y, w, h) px)]``."""
    out = []
    if not path.is_file():
        return out
    for line in path.read_text().split("\n"):
        parts = line.split()
        if len(parts) != 5:
            continue
        c, xc, yc, w, h = int(parts[0]), *(float(v) for v in parts[1:])
        bw, bh = max(1, round(w * width)), max(1, round(h * height))
        x, y = round(xc * width - bw / 2), round(yc * height - bh / 2)
        out.append((c, (x, y, bw, bh)))
    return out


def _intersects(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return (min(a[0] + a[2], b[0] + b[2]) > max(a[0], b[0])
            and min(a[1] + a[3], b[1] + b[3]) > max(a[1], b[1]))


@dataclass
class BoxScores:
    """Counts over images: fire images, fire hits, false boxes on hot objects, other false."""

    images: int = 0
    fire_images: int = 0
    fire_hits: int = 0
    fire_hits_iou: int = 0
    hot_false: int = 0
    other_false: int = 0

    def add(self, other: BoxScores) -> None:
        for f in dataclasses.fields(self):
            setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))

    @property
    def hit_rate(self) -> float:
        return self.fire_hits / self.fire_images if self.fire_images else float("nan")

    @property
    def hit_rate_iou(self) -> float:
        return self.fire_hits_iou / self.fire_images if self.fire_images else float("nan")

    @property
    def hot_false_per_frame(self) -> float:
        return self.hot_false / self.images if self.images else float("nan")

    @property
    def other_false_per_frame(self) -> float:
        return self.other_false / self.images if self.images else float("nan")

    def row(self) -> dict[str, float]:
        return {"images": self.images, "fire_images": self.fire_images,
                "fire_hit_rate": round(self.hit_rate, 4),
                "fire_hit_rate_iou": round(self.hit_rate_iou, 4),
                "hot_false_per_frame": round(self.hot_false_per_frame, 3),
                "other_false_per_frame": round(self.other_false_per_frame, 3)}


def score_boxes(dets: list[tuple[int, int, int, int]],
                labels: list[tuple[int, tuple[int, int, int, int]]]) -> BoxScores:
    """Score one image's detection boxes against its labels (module docstring)."""
    s = BoxScores(images=1)
    fire = [b for c, b in labels if c == 1]
    hot = [b for c, b in labels if c == 0]
    if fire:
        s.fire_images = 1
        s.fire_hits = int(any(_intersects(d, f) for d in dets for f in fire))
        s.fire_hits_iou = int(any(bbox_iou(d, f) >= HIT_IOU for d in dets for f in fire))
    for d in dets:
        if any(_intersects(d, f) for f in fire):
            continue
        if any(_intersects(d, h) for h in hot):
            s.hot_false += 1
        else:
            s.other_false += 1
    return s


HIT_IOU = 0.1
"""IoU of a detection box with the fire box for the strict hit (tiny fire boxes: 0.1, not 0.5)."""


def _sequences(site: Path) -> dict[str, list[Path]]:
    return group_by_camera(list_frames(site / "images"))


def evaluate_boxes_site(site: Path, config: Config, motion: bool = True,
                        max_frames: int | None = None,
                        method: str | None = None) -> dict[str, BoxScores]:
    """Per-sequence :class:`BoxScores` of one ``thermal-boxes`` site: of ``ir``
    (``motion=False``: the Otsu-only baseline), or of the registered ``method`` when given."""
    out = {}
    for prefix, files in _sequences(site).items():
        det = (make_detector(method, config) if method is not None
               else IRDetector(config, motion=motion))
        total = BoxScores()
        for k, path in enumerate(files[:max_frames]):
            raw = read_thermal(path)
            res = det.process(Frame(gray_to_rgb(raw), k, k / 25.0, path.stem, site.name, ir=raw))
            h, w = raw.shape
            labels = read_yolo(site / "labels" / f"{path.stem}.txt", w, h)
            total.add(score_boxes([d.bbox for d in res.detections], labels))
        out[prefix] = total
    return out


def blob_flow_statistics(site: Path, config: Config, max_frames: int | None = None
                         ) -> list[tuple[int, float, float, float]]:
    """Per labelled box and frame: ``(class, c_k, b_k, e_k)`` of the hot blob under the box —
    the per-blob circular statistics (51), (53) of its LK flow (blobs more than 20× the box's
    area, i.e. merged with terrain, are skipped). Shows whether fire blobs move more
    incoherently than hot non-fire objects, the premise of the motion rule."""
    from ..methods.ir import IRCore
    from ..pipeline.detector import Stopwatch

    rows = []
    for files in _sequences(site).values():
        core = IRCore(config.ir)
        for k, path in enumerate(files[:max_frames]):
            raw = read_thermal(path)
            st = core(Frame(gray_to_rgb(raw), k, k / 25.0, path.stem, site.name, ir=raw),
                      Stopwatch())
            if st.flow is None:
                continue
            res = motion_rule(st.hot.alpha, st.flow, "circular", "blob")
            h, w = raw.shape
            for cls, (x, y, bw, bh) in read_yolo(site / "labels" / f"{path.stem}.txt", w, h):
                under = res.labels[max(y, 0):y + bh, max(x, 0):x + bw]
                under = under[under > 0]
                if under.size == 0:
                    continue
                lab = int(np.bincount(under).argmax())
                if res.stats.k[lab] < 2 or (res.labels == lab).sum() > 20 * bw * bh:
                    continue
                rows.append((cls, float(res.stats.c_k[lab]), float(res.stats.b_k[lab]),
                             float(res.stats.e_k[lab])))
    return rows


def _pixel_scores(pred: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    tp = float((pred & truth).sum())
    fp = float((pred & ~truth).sum())
    fn = float((~pred & truth).sum())
    prec = tp / (tp + fp) if tp + fp else float("nan")
    rec = tp / (tp + fn) if tp + fn else float("nan")
    f1 = 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else float("nan")
    iou = tp / (tp + fp + fn) if tp + fp + fn else float("nan")
    return {"precision": round(prec, 4), "recall": round(rec, 4), "f1": round(f1, 4),
            "iou": round(iou, 4)}


def evaluate_uav(folder: Path, config: Config, methods: Sequence[str] = ()
                 ) -> dict[str, dict[str, float]] | None:
    """Pixel scores of α against ``thermal_mask.png`` (None when the folder has no mask): from
    the radiometric TIFF, and from the colour-mapped ``thermal.jpg`` inverted by palette; and of
    the final mask of each registered method in ``methods`` (e.g. ``ir-plus``) on the TIFF."""
    mask_path = folder / "thermal_mask.png"
    if not mask_path.is_file():
        return None
    truth = cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE) > 127
    raw = read_thermal(folder / "temperature_c.tiff")
    det = IRDetector(config, motion=False)
    res = det.process(Frame(gray_to_rgb(np.zeros(raw.shape, np.uint8)), 0, 0.0, folder.name,
                            folder.name, ir=raw))
    out = {"alpha": _pixel_scores(res.stages["hot"], truth),
           "alpha+opening": _pixel_scores(res.mask, truth),
           }
    jpg = folder / "thermal.jpg"
    if jpg.is_file():  # the colour-mapped JPEG, inverted by palette (no temperatures)
        cm = read_thermal(jpg, config.ir.palette)
        r2 = IRDetector(config, motion=False).process(
            Frame(gray_to_rgb(cm), 0, 0.0, folder.name, folder.name, ir=cm))
        out["alpha_from_thermal_jpg"] = _pixel_scores(r2.stages["hot"], truth)
    for name in methods:
        r3 = make_detector(name, config).process(
            Frame(gray_to_rgb(np.zeros(raw.shape, np.uint8)), 0, 0.0, folder.name, folder.name,
                  ir=raw))
        out[name] = _pixel_scores(r3.mask, truth)
    return out


def evaluate_registration(pair: Path, folds: int = 6, seed: int = 0,
                          split: str = "random", row_length: int = 9) -> dict[str, float]:
    """All-corner and cross-validated DLT errors of one registration pair (module docstring).

    ``split="random"``: ``folds`` shuffled folds (interpolation: held-out corners lie between
    training corners). ``split="rows"``: each fold is one board row of ``row_length`` corners
    (the file's order), so the held-out corners lie outside or at the edge of the training set
    (extrapolation, harder).
    """
    from ..register.homography import fit_homography_dlt, transfer_errors

    data = json.loads((pair / "correspondences.json").read_text())
    vis = np.asarray(data["visible_px"], np.float64)
    ir = np.asarray(data["thermal_px"], np.float64)
    h_all = fit_homography_dlt(vis, ir)
    e_ir = transfer_errors(h_all, vis, ir)
    e_vis = transfer_errors(np.linalg.inv(h_all), ir, vis)
    order = np.random.default_rng(seed).permutation(len(vis))
    if split == "rows":
        groups = [np.arange(i, min(i + row_length, len(vis)))
                  for i in range(0, len(vis), row_length)]
    elif split == "random":
        groups = [order[f::folds] for f in range(folds)]
    else:
        raise ValueError(f"split must be 'random' or 'rows', got {split!r}")
    cv_ir, cv_vis = np.empty(len(vis)), np.empty(len(vis))
    for test in groups:
        train = np.setdiff1d(order, test)
        h = fit_homography_dlt(vis[train], ir[train])
        cv_ir[test] = transfer_errors(h, vis[test], ir[test])
        cv_vis[test] = transfer_errors(np.linalg.inv(h), ir[test], vis[test])
    return {"points": len(vis),
            "all_mean_vis_px": float(e_vis.mean()), "all_max_vis_px": float(e_vis.max()),
            "all_mean_ir_px": float(e_ir.mean()), "all_max_ir_px": float(e_ir.max()),
            "cv_mean_vis_px": float(cv_vis.mean()), "cv_max_vis_px": float(cv_vis.max()),
            "cv_mean_ir_px": float(cv_ir.mean()), "cv_max_ir_px": float(cv_ir.max()),
            "cv_ratio": float(cv_vis.mean() / e_vis.mean())}


def _config(args: argparse.Namespace) -> Config:
    from ..config import load_config

    cfg = load_config(getattr(args, "config", None))
    changes: dict[str, object] = {k: getattr(args, k) for k in ("rule", "scope")
                                  if getattr(args, k, None)}
    for item in getattr(args, "set", None) or []:
        key, _, value = item.partition("=")
        if not hasattr(cfg.ir, key):
            raise SystemExit(f"unknown [ir] key {key!r}")
        cur = getattr(cfg.ir, key)
        if isinstance(cur, tuple):  # a list: comma-separated numbers
            changes[key] = tuple(type(cur[0] if cur else 0.0)(v) for v in value.split(",") if v)
        else:
            changes[key] = type(cur)(value) if not isinstance(cur, str) else value
    if changes:
        cfg = dataclasses.replace(cfg, ir=dataclasses.replace(cfg.ir, **changes))
    return cfg


def _kept_cut(o: BoxScores, r: BoxScores) -> dict[str, float | None]:
    """What ``r`` keeps of the Otsu-only fire hits ``o`` and how much of its false boxes it cuts."""
    def ratio(a: float, b: float) -> float | None:
        return round(a / b, 4) if b else None

    allf_o, allf_r = o.hot_false + o.other_false, r.hot_false + r.other_false
    cut = ratio(o.hot_false_per_frame - r.hot_false_per_frame, o.hot_false_per_frame)
    all_cut = ratio(allf_o - allf_r, allf_o)
    return {"hot_false_cut": cut, "fire_hits_kept": ratio(r.fire_hits, o.fire_hits),
            "fire_hits_iou_kept": ratio(r.fire_hits_iou, o.fire_hits_iou),
            "all_false_cut": all_cut}


def _cmd_boxes(args: argparse.Namespace) -> int:
    cfg = _config(args)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    if "otsu" not in methods:
        methods.insert(0, "otsu")  # the baseline every method is compared with
    totals = {m: BoxScores() for m in methods}
    for site in args.sites:
        for name in methods:
            if name in ("otsu", "ir"):
                per_seq = evaluate_boxes_site(Path(site), cfg, name == "ir", args.max_frames)
            else:
                per_seq = evaluate_boxes_site(Path(site), cfg, max_frames=args.max_frames,
                                              method=name)
            for seq, sc in per_seq.items():
                print(json.dumps({"site": Path(site).name, "sequence": seq, "method": name,
                                  **sc.row()}))
                totals[name].add(sc)
    for name in methods:
        print(json.dumps({"site": "ALL", "method": name, **totals[name].row()}))
    o = totals["otsu"]
    if "ir" in totals:
        print(json.dumps({**_kept_cut(o, totals["ir"]),
                          "ir": {k: getattr(cfg.ir, k) for k in ("rule", "scope", "decision",
                                                                 "otsu_passes", "flow_input")}}))
    for name in methods:
        if name not in ("otsu", "ir"):
            print(json.dumps({"method": name, **_kept_cut(o, totals[name])}))
    return 0


def _cmd_blobstats(args: argparse.Namespace) -> int:
    cfg = _config(args)
    rows = []
    for site in args.sites:
        rows += blob_flow_statistics(Path(site), cfg, args.max_frames)
    arr = np.asarray(rows, np.float64).reshape(-1, 4)
    for cls, name in ((1, "fire"), (0, "hot non-fire")):
        a = arr[arr[:, 0] == cls]
        if not len(a):
            continue
        print(json.dumps({"class": cls, "name": name, "blobs": len(a),
                          "median_speed_c_k": round(float(np.median(a[:, 1])), 3),
                          "median_dir_var_b_k": round(float(np.median(a[:, 2])), 3),
                          "median_speed_var_e_k": round(float(np.median(a[:, 3])), 3),
                          "frac_dir_var_ge_1": round(float((a[:, 2] >= 1).mean()), 3),
                          "frac_speed_ge_0.2": round(float((a[:, 1] >= 0.2).mean()), 3)}))
    return 0


def _cmd_uav(args: argparse.Namespace) -> int:
    cfg = _config(args)
    methods = [m.strip() for m in (args.methods or "").split(",") if m.strip()]
    floors = [float("-inf")] + [float(v) for v in args.floors]
    for folder in args.folders:
        for floor in floors:
            c = dataclasses.replace(cfg, ir=dataclasses.replace(cfg.ir, min_temperature_c=floor))
            res = evaluate_uav(Path(folder), c, methods)
            if res is None:
                print(json.dumps({"id": Path(folder).name, "skipped": "no thermal_mask.png"}))
                break
            print(json.dumps({"id": Path(folder).name, "floor_c": floor, **res}))
    return 0


def _cmd_registration(args: argparse.Namespace) -> int:
    ratios = []
    for pair in args.pairs:
        r = evaluate_registration(Path(pair), args.folds, split=args.split)
        ratios.append(r["cv_ratio"])
        print(json.dumps({"pair": Path(pair).name, **{k: round(v, 3) if isinstance(v, float)
                                                      else v for k, v in r.items()}}))
    print(json.dumps({"pairs": len(ratios), "split": args.split,
                      "mean_cv_ratio": round(float(np.mean(ratios)), 3),
                      "max_cv_ratio": round(float(np.max(ratios)), 3)}))
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m firesight.ir.evaluate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("boxes", help="thermal-boxes sites: Otsu-only vs ir (and other methods)")
    b.add_argument("sites", nargs="+")
    b.add_argument("--methods", default="otsu,ir",
                   help="comma-separated: otsu (α → opening → blobs), ir, or any registered "
                        "method, e.g. otsu,ir,ir-otsu,ir-plus (default: otsu,ir)")
    b.add_argument("--config", type=Path)
    b.add_argument("--rule", choices=["literal", "circular"])
    b.add_argument("--scope", choices=["frame", "blob"])
    b.add_argument("--max-frames", type=int)
    b.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override an [ir] setting (repeatable), e.g. --set decision=blob")
    b.set_defaults(func=_cmd_boxes)
    s2 = sub.add_parser("blobstats", help="thermal-boxes: LK statistics of fire vs hot blobs")
    s2.add_argument("sites", nargs="+")
    s2.add_argument("--config", type=Path)
    s2.add_argument("--set", action="append", metavar="KEY=VALUE")
    s2.add_argument("--max-frames", type=int)
    s2.set_defaults(func=_cmd_blobstats)
    u = sub.add_parser("uav", help="uav-rgb-thermal: alpha pixel scores vs thermal_mask.png")
    u.add_argument("folders", nargs="+")
    u.add_argument("--config", type=Path)
    u.add_argument("--set", action="append", metavar="KEY=VALUE")
    u.add_argument("--floors", nargs="*", default=["100"], help="°C floors to compare")
    u.add_argument("--methods", default="",
                   help="also score the final mask of these registered methods, e.g. ir-plus "
                        "(comma-separated; default: none, α only)")
    u.set_defaults(func=_cmd_uav)
    r = sub.add_parser("registration", help="registration pairs: all-corner vs cross-validated")
    r.add_argument("pairs", nargs="+")
    r.add_argument("--folds", type=int, default=6)
    r.add_argument("--split", choices=["random", "rows"], default="random",
                   help="random folds, or one board row (9 corners) per fold")
    r.set_defaults(func=_cmd_registration)
    args = p.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
