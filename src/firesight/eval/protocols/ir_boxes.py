"""``ir-boxes`` and ``ir-heldout-sites``: thermal detectors on FLAME-T box labels
(``docs/notes/infrared.md``).

Data: ``thermal-boxes/<site>/`` (``images/*.jpeg`` + YOLO ``labels/*.txt``; class 1 = fire,
class 0 = hot non-fire object). Images are grouped into sequences by file-name prefix (camera:
``A35_``, ``Lepton_``, ``Tau_``) and run in natural order through a fresh detector per sequence,
so LK sees consecutive frames of one fixed camera. Labels are snapped to the pixel grid
(:meth:`~firesight.eval.datasets.YoloBox.pixel_grid`). Per image with a fire box, a **fire hit**
is a detection box touching the fire box (:func:`~firesight.eval.metrics.match_boxes`, rule
``overlap``), a **strict hit** one with IoU ≥ 0.1 with it (rule ``iou``: a giant blob covering
half the image "touches" every fire; the strict hit does not count it); a **false box on a hot
object** is a detection box that touches a class-0 box and not the fire box (the matcher's
distractor category); **other false boxes** touch no labelled box. Compared: ``otsu``
(α → opening → blobs, no motion rule) and ``ir`` (full method), with any ``[ir]`` variant given
by ``--rule``, ``--scope`` or ``--set key=value``; ``--methods`` adds any registered method
(e.g. ``ir-plus``), each scored the same way and compared with ``otsu``. The first frame of each
sequence has no flow, so ``ir`` cannot detect there; it counts as a miss.

Prints one JSON line per site × sequence × method, the totals per method, and what each method
keeps of Otsu's fire hits and cuts of its false boxes. ``ir-heldout-sites`` is ``ir-boxes`` on
the sites ``ir-plus`` was not tuned on (``flame-t-point-c``, ``-d``) with
``otsu,ir,ir-otsu,ir-plus``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from ...config import Config
from ...io.sequences import group_by_camera
from ...io.sources import list_frames
from ...ir.thermal import gray_to_rgb, read_thermal
from ...methods.ir import IRDetector
from ...methods.registry import make_detector
from ...types import Frame
from .. import metrics as M
from ..datasets import read_yolo
from . import Protocol
from ._common import add_ir_config_arguments, default_data, ir_config, method_list

__all__ = ["BoxScores", "HIT_IOU", "site_labels", "score_boxes", "evaluate_boxes_site",
           "IR_BOXES", "IR_HELDOUT_SITES"]

HIT_IOU = 0.1
"""IoU of a detection box with the fire box for the strict hit (tiny fire boxes: 0.1, not 0.5)."""

FIRE, HOT = 1, 0
"""FLAME-T classes: fire, hot non-fire object (the distractors)."""

GridBox = tuple[int, int, int, int]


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
    def hit_rate(self) -> float | None:
        return M.ratio(self.fire_hits, self.fire_images)

    @property
    def hit_rate_iou(self) -> float | None:
        return M.ratio(self.fire_hits_iou, self.fire_images)

    @property
    def hot_false_per_frame(self) -> float | None:
        return M.ratio(self.hot_false, self.images)

    @property
    def other_false_per_frame(self) -> float | None:
        return M.ratio(self.other_false, self.images)

    def row(self) -> dict[str, float | None]:
        return {"images": self.images, "fire_images": self.fire_images,
                "fire_hit_rate": M.rounded(self.hit_rate, 4),
                "fire_hit_rate_iou": M.rounded(self.hit_rate_iou, 4),
                "hot_false_per_frame": M.rounded(self.hot_false_per_frame, 3),
                "other_false_per_frame": M.rounded(self.other_false_per_frame, 3)}


def site_labels(site: Path, stem: str, width: int, height: int) -> list[tuple[int, GridBox]]:
    """``[(class, (x, y, w, h))]`` of ``site/labels/<stem>.txt`` on the pixel grid (none when
    the image has no label file)."""
    return [(b.cls, b.pixel_grid(width, height))
            for b in read_yolo(site / "labels" / f"{stem}.txt", missing_ok=True)]


def score_boxes(dets: list[GridBox], labels: list[tuple[int, GridBox]]) -> BoxScores:
    """Score one image's detection boxes against its labels (module docstring)."""
    fire = [b for c, b in labels if c == FIRE]
    hot = [b for c, b in labels if c == HOT]
    touch = M.match_boxes(dets, fire, distractors=hot, rule="overlap")
    strict = M.match_boxes(dets, fire, HIT_IOU, rule="iou")
    return BoxScores(images=1, fire_images=int(bool(fire)), fire_hits=int(touch.hits > 0),
                     fire_hits_iou=int(strict.hits > 0), hot_false=touch.on_distractors,
                     other_false=touch.other_false)


def sequences(site: Path) -> dict[str, list[Path]]:
    """The site's images per camera, in frame order."""
    return group_by_camera(list_frames(site / "images"))


def evaluate_boxes_site(site: Path, config: Config, motion: bool = True,
                        max_frames: int | None = None,
                        method: str | None = None) -> dict[str, BoxScores]:
    """Per-sequence :class:`BoxScores` of one ``thermal-boxes`` site: of ``ir``
    (``motion=False``: the Otsu-only baseline), or of the registered ``method`` when given."""
    out = {}
    for prefix, files in sequences(site).items():
        det = (make_detector(method, config) if method is not None
               else IRDetector(config, motion=motion))
        total = BoxScores()
        for k, path in enumerate(files[:max_frames]):
            raw = read_thermal(path)
            res = det.process(Frame(gray_to_rgb(raw), k, k / 25.0, path.stem, site.name, ir=raw))
            h, w = raw.shape
            total.add(score_boxes([d.bbox for d in res.detections],
                                  site_labels(site, path.stem, w, h)))
        out[prefix] = total
    return out


def _kept_cut(o: BoxScores, r: BoxScores) -> dict[str, float | None]:
    """What ``r`` keeps of the Otsu-only fire hits ``o`` and how much of its false boxes it cuts."""
    def share(a: float | None, b: float | None) -> float | None:
        return None if a is None or b is None else M.rounded(M.ratio(a, b), 4)

    allf_o, allf_r = o.hot_false + o.other_false, r.hot_false + r.other_false
    ho, hr = o.hot_false_per_frame, r.hot_false_per_frame
    cut = share(None if ho is None or hr is None else ho - hr, ho)
    return {"hot_false_cut": cut, "fire_hits_kept": share(r.fire_hits, o.fire_hits),
            "fire_hits_iou_kept": share(r.fire_hits_iou, o.fire_hits_iou),
            "all_false_cut": share(allf_o - allf_r, allf_o)}


def run(args: argparse.Namespace) -> int:
    cfg = ir_config(args)
    methods = method_list(args.methods)
    if "otsu" not in methods:
        methods.insert(0, "otsu")  # the baseline every method is compared with
    sites = args.sites or [str(default_data() / "thermal-boxes" / s) for s in args.default_sites]
    totals = {m: BoxScores() for m in methods}
    for site in sites:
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


def _arguments(default_methods: str, default_sites: tuple[str, ...]):  # noqa: ANN202
    def add(p: argparse.ArgumentParser) -> None:
        p.add_argument("sites", nargs="*" if default_sites else "+",
                       help="thermal-boxes site folders"
                       + (f" (default: ../shared/data/thermal-boxes/{{{','.join(default_sites)}}})"
                          if default_sites else ""))
        p.add_argument("--methods", default=default_methods,
                       help="comma-separated: otsu (α → opening → blobs), ir, or any registered "
                            f"method, e.g. otsu,ir,ir-otsu,ir-plus (default: {default_methods})")
        p.add_argument("--max-frames", type=int)
        add_ir_config_arguments(p, rule_scope=True)
        p.set_defaults(default_sites=default_sites)
    return add


IR_BOXES = Protocol(
    "ir-boxes",
    "FLAME-T thermal-boxes sites: fire hits and false boxes (hot objects / other) of otsu, ir "
    "and any method",
    _arguments("otsu,ir", ()), run, __doc__ or "")

HELDOUT_SITES = ("flame-t-point-c", "flame-t-point-d")
"""The FLAME-T sites ``ir-plus``'s settings were not tuned on (``docs/notes/infrared.md``)."""

IR_HELDOUT_SITES = Protocol(
    "ir-heldout-sites",
    "ir-boxes on the held-out FLAME-T sites c, d (not used to tune ir-plus) for "
    "otsu,ir,ir-otsu,ir-plus",
    _arguments("otsu,ir,ir-otsu,ir-plus", HELDOUT_SITES), run, __doc__ or "")
