"""Score one method on one clip: run the detector item by item and accumulate every metric.

:func:`evaluate_clip` is the unit of work the runner distributes. It returns a plain-JSON dict:
the clip's metrics (see :func:`summarise`), one record per frame, and small JPEG thumbnails for
the report's gallery (best/worst frames with overlays) and the thesis's per-frame panel figure.

Scoring per layout (decided by the labels, in the plane the method reads):

- pixel masks → pixel P/R/F1/IoU/MCC (pooled and per-frame mean) + frame level (+ alarms for
  videos);
- boxes → box hit rate, false boxes per frame, distractor hits + frame level (+ alarms);
- image labels, or labels in another plane than the method's → frame (image) level only.

Frame level (``frame``): a frame is predicted "fire" when the method's final mask
(``FrameResult.mask``, what ``--save-masks`` writes) has any pixel set, and labelled "fire" when
its label has any fire. ``frame_detections`` is the same with "predicted fire" = at least one
detection of the dataset's target kind (after the method's blob/area filtering). Alarm metrics
use ``FrameResult.alarm``.
"""

from __future__ import annotations

import base64
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..config import Config
from ..detect.methods import make_detector
from ..detect.pipeline import Detector
from ..io.draw import annotate
from ..io.sinks import write_png
from ..types import Frame, FrameResult
from . import metrics as M
from .datasets import Clip, Plane, Sample

__all__ = ["MethodProfile", "method_profile", "evaluate_clip", "summarise", "overlay",
           "panel_tiles", "SCORE_BINS", "PANEL_STAGES"]

SCORE_BINS = 100
"""Histogram bins of a per-pixel score map (``stages["score"]``) for pixel-level PR curves."""

PANEL_STAGES = ("colour", "motion")
"""Stage masks shown between the original and the tracking result (thesis Figs. 3.13–3.15)."""

GALLERY_K = 2
PROGRESS_EVERY = 25
THUMB_W = 320


@dataclass(frozen=True)
class MethodProfile:
    """What a method reads and reports: ``modality`` visible|thermal|fusion, ``kind`` fire|smoke."""

    modality: str
    kind: str


def method_profile(method: str, detector: Detector | None = None) -> MethodProfile:
    """A method's modality and detection kind.

    Read from the detector's ``modality`` and ``kind`` attributes when it has them (also
    ``detector.tail.kind``); otherwise guessed from the name: ``ir``/``thermal…`` → thermal,
    ``fusion…`` → fusion (visible image + ``Frame.ir``), ``smoke…`` → smoke.
    """
    det = detector if detector is not None else make_detector(method)
    base = method.split(":", 1)[0].lower()
    modality = getattr(det, "modality", None)
    if modality not in ("visible", "thermal", "fusion"):
        if base in ("ir", "infrared") or base.startswith(("ir-", "ir_", "thermal")):
            modality = "thermal"
        elif base.startswith("fusion"):
            modality = "fusion"
        else:
            modality = "visible"
    kind = getattr(det, "kind", None) or getattr(getattr(det, "tail", None), "kind", None)
    if kind not in ("fire", "smoke"):
        kind = "smoke" if "smoke" in base else "fire"
    return MethodProfile(str(modality), str(kind))


# -------------------------------------------------------------------------------------- drawing


def _thumb(img: np.ndarray, width: int = THUMB_W) -> np.ndarray:
    h, w = img.shape[:2]
    if w <= width:
        return img
    return cv2.resize(img, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA)


def _jpeg_b64(rgb: np.ndarray) -> str:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_JPEG_QUALITY, 80])
    assert ok
    return base64.b64encode(buf.tobytes()).decode("ascii")


def overlay(sample: Sample, result: FrameResult, target: str) -> np.ndarray:
    """Frame with the prediction tinted red, label outline/boxes green, detections orange.

    Distractor boxes (labelled non-target objects) are drawn yellow.
    """
    img = result.frame.image.copy()
    m = result.mask
    if m.any():
        img[m] = (img[m] * 0.5 + np.array([255, 0, 0]) * 0.5).astype(np.uint8)
    lab = sample.label
    same_plane = lab is not None and lab.plane == sample.plane
    t = max(1, round(min(img.shape[:2]) / 200))
    if same_plane and lab is not None:
        if lab.mask is not None:
            cs, _ = cv2.findContours(lab.mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                     cv2.CHAIN_APPROX_SIMPLE)
            cv2.drawContours(img, cs, -1, (0, 255, 0), t)
        for x, y, w, h in lab.boxes or ():
            cv2.rectangle(img, (int(x), int(y)), (int(x + w), int(y + h)), (0, 255, 0), t)
        for x, y, w, h in lab.distractors:
            cv2.rectangle(img, (int(x), int(y)), (int(x + w), int(y + h)), (255, 255, 0), t)
    for d in result.detections:
        if d.kind != target:
            continue
        x, y, w, h = d.bbox
        cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), (255, 140, 0), t)
    return img


def _mask_tile(mask: np.ndarray | None, shape: tuple[int, int], text: str) -> np.ndarray:
    if mask is None or mask.dtype != np.bool_ or mask.shape != shape:
        tile = np.full((*shape, 3), 90, np.uint8)
        cv2.putText(tile, text, (6, shape[0] // 2), cv2.FONT_HERSHEY_SIMPLEX,
                    max(0.35, shape[1] / 900), (230, 230, 230), 1, cv2.LINE_AA)
        return tile
    return np.repeat((mask.astype(np.uint8) * 255)[..., None], 3, axis=2)


def panel_tiles(result: FrameResult) -> list[str]:
    """The thesis panel of one frame: original | colour | motion | tracking (JPEG base64)."""
    shape = result.frame.shape
    tiles = [result.frame.image]
    for st in PANEL_STAGES:
        tiles.append(_mask_tile(result.stages.get(st), shape, f"no {st} stage"))
    tiles.append(annotate(result))
    return [_jpeg_b64(_thumb(t)) for t in tiles]


# -------------------------------------------------------------------------------------- scoring


def _frame_quality(rec: dict[str, Any]) -> float | None:
    """Gallery ranking of one frame: per-frame F1 (pixels), box score, or 1/0 correct."""
    if rec["label"] is None:
        return None
    if "px" in rec:
        return M.f1_score(M.Counts(*rec["px"]))
    if "box" in rec:
        labels, hits, _dets, false = rec["box"]
        if labels == 0 and false == 0:
            return None
        return (hits - false) / max(labels, 1)
    return 1.0 if rec["pred"] == rec["label"] else 0.0


def _frame_for(sample: Sample, clip: Clip) -> Frame:
    return Frame(sample.image, sample.index, sample.t, sample.name, clip.name, sample.ir)


def evaluate_clip(method: str, clip: Clip, config: Config | None = None,
                  plane: Plane = "visible", max_frames: int | None = None,
                  images: bool = True,
                  progress: Callable[[int], None] | None = None,
                  mask_dir: str | Path | None = None) -> dict[str, Any]:
    """Run ``method`` over ``clip`` in ``plane`` and return its scores, frames and thumbnails.

    With ``mask_dir``, every predicted mask is also written as ``<mask_dir>/<item>.png``
    (255 = detected), into ``<mask_dir>.partial`` first and renamed when the clip is done.

    ``progress(n)`` is called with the number of frames done since its previous call (every
    ``PROGRESS_EVERY`` frames), for live progress bars.
    """
    config = config or Config()
    det = make_detector(method, config)
    # fusion reads the visible plane and answers in the thermal plane (spec §6)
    out_plane = "thermal" if getattr(det, "modality", None) == "fusion" else None
    target = clip.target
    frames: list[dict[str, Any]] = []
    hist_pos = np.zeros(SCORE_BINS, np.int64)
    hist_neg = np.zeros(SCORE_BINS, np.int64)
    has_score_map = False
    seconds = 0.0
    n_len = len(clip) if max_frames is None else min(len(clip), max_frames)
    best: list[tuple[float, int, str]] = []
    worst: list[tuple[float, int, str]] = []
    panel: dict[str, Any] | None = None
    panel_from = n_len // 2
    part = None
    if mask_dir is not None:
        part = Path(f"{mask_dir}.partial")
        if part.exists():
            shutil.rmtree(part)
        part.mkdir(parents=True)
    for sample in clip.samples(plane):
        if max_frames is not None and len(frames) >= max_frames:
            break
        if not clip.sequential:
            det.reset()
        frame = _frame_for(sample, clip)
        t0 = time.perf_counter()
        result = det.process(frame)
        seconds += time.perf_counter() - t0
        dets = [d for d in result.detections if d.kind == target]
        if part is not None:
            p = part / f"{sample.name}.png"
            p.parent.mkdir(parents=True, exist_ok=True)
            write_png(p, result.mask.astype(np.uint8) * 255)
        lab = sample.label
        rec: dict[str, Any] = {
            "i": sample.index, "name": sample.name,
            "label": None if lab is None else bool(lab.fire),
            "pred": bool(result.mask.any()), "pred_det": bool(dets),
            "alarm": bool(result.alarm), "n_det": len(dets),
            "max_area": max((d.area for d in dets), default=0),
            "max_score": max((d.score for d in dets if d.score is not None), default=None),
        }
        if lab is not None and lab.plane == (out_plane or sample.plane):
            if lab.mask is not None and lab.mask.shape == result.mask.shape:
                c = M.pixel_counts(result.mask, lab.mask)
                rec["px"] = [c.tp, c.fp, c.fn, c.tn]
                score = result.stages.get("score")
                if score is not None and np.issubdtype(np.asarray(score).dtype, np.floating) \
                        and score.shape == lab.mask.shape:
                    has_score_map = True
                    b = np.clip((np.asarray(score) * SCORE_BINS).astype(np.int64), 0,
                                SCORE_BINS - 1)
                    hist_pos += np.bincount(b[lab.mask], minlength=SCORE_BINS)
                    hist_neg += np.bincount(b[~lab.mask], minlength=SCORE_BINS)
            if lab.boxes is not None:
                bm = M.match_boxes([d.bbox for d in dets], lab.boxes)
                rec["box"] = [bm.labels, bm.hits, bm.detections, bm.false_boxes]
                if lab.distractors:
                    dm = M.match_boxes([d.bbox for d in dets], lab.distractors)
                    rec["distractor"] = [dm.labels, dm.hits]
        frames.append(rec)
        if progress is not None and len(frames) % PROGRESS_EVERY == 0:
            progress(PROGRESS_EVERY)
        if images:
            q = _frame_quality(rec)
            if q is not None:
                to_best = len(best) < GALLERY_K or q > best[-1][0]
                to_worst = len(worst) < GALLERY_K or q < worst[-1][0]
                # one overlay + JPEG per frame, however many galleries it enters
                thumb = (_jpeg_b64(_thumb(overlay(sample, result, target)))
                         if to_best or to_worst else None)
                if to_best:
                    best.append((q, sample.index, thumb))
                    best.sort(key=lambda e: (-e[0], e[1]))
                    del best[GALLERY_K:]
                if to_worst:
                    worst.append((q, sample.index, thumb))
                    worst.sort(key=lambda e: (e[0], e[1]))
                    del worst[GALLERY_K:]
            if panel is None and result.stages and len(frames) - 1 >= panel_from and \
                    (lab is None or lab.fire or len(frames) >= n_len):
                panel = {"i": sample.index, "name": sample.name, "tiles": panel_tiles(result)}
    if part is not None and mask_dir is not None:
        final = Path(mask_dir)
        if final.exists():
            shutil.rmtree(final)
        os.replace(part, final)
    out = summarise(frames, clip.sequential)
    out.update({
        "method": method, "dataset": clip.dataset, "clip": clip.name, "layout": clip.layout,
        "target": target, "plane": plane, "sequential": clip.sequential,
        "camera": getattr(clip, "camera", None) or None,  # per-camera pooling (eval/groups.py)
        "issues": [i.to_json() for i in (*clip.issues, *clip.read_issues)],
        "speed": {"seconds": seconds, "fps": M.frames_per_second(len(frames), seconds)},
        "frames_detail": frames,
    })
    if has_score_map:
        out["score_hist"] = {"pos": hist_pos.tolist(), "neg": hist_neg.tolist()}
    if images:
        out["gallery"] = {
            "best": [{"i": i, "q": q, "jpg": b} for q, i, b in best],
            "worst": [{"i": i, "q": q, "jpg": b} for q, i, b in worst],
        }
        out["panel"] = panel
    return out


def summarise(frames: list[dict[str, Any]], sequential: bool) -> dict[str, Any]:
    """Metrics of a list of per-frame records (one clip, or several pooled).

    Returns ``frames``/``labelled``/``fire_frames`` counts and the sections ``frame`` and
    ``frame_detections`` (always), ``pixel`` and ``box`` (when those labels exist) and
    ``alarm`` (sequential clips).
    """
    labelled = [f for f in frames if f["label"] is not None]

    def frame_level(key: str) -> dict[str, Any]:
        fc = M.Counts(
            sum(1 for f in labelled if f[key] and f["label"]),
            sum(1 for f in labelled if f[key] and not f["label"]),
            sum(1 for f in labelled if not f[key] and f["label"]),
            sum(1 for f in labelled if not f[key] and not f["label"]),
        )
        return {**fc.to_json(), "tpr": M.recall(fc), "fpr": M.fpr(fc),
                "precision": M.precision(fc), "f1": M.f1_score(fc),
                "accuracy": M.ratio(fc.tp + fc.tn, fc.total)}

    out: dict[str, Any] = {
        "frames": len(frames), "labelled": len(labelled),
        "fire_frames": sum(1 for f in labelled if f["label"]),
        "frame": frame_level("pred"),
        "frame_detections": frame_level("pred_det"),
    }
    px = [f["px"] for f in frames if "px" in f]
    if px:
        pooled = M.Counts(*np.asarray(px, dtype=np.int64).sum(axis=0).tolist())
        per = [M.Counts(*p) for p in px]
        mean: dict[str, Any] = {}
        for name, fn in (("precision", M.precision), ("recall", M.recall), ("f1", M.f1_score),
                         ("iou", M.iou), ("mcc", M.mcc)):
            mean[name], mean[f"n_{name}"] = M.mean_defined(fn(c) for c in per)
        out["pixel"] = {"pooled": M.counts_metrics(pooled), "counts": pooled.to_json(),
                        "per_frame_mean": mean, "frames": len(px)}
    bx = [f["box"] for f in frames if "box" in f]
    if bx:
        labels, hits, dets, false = (int(v) for v in np.asarray(bx).sum(axis=0))
        dis = [f["distractor"] for f in frames if "distractor" in f]
        d_lab, d_hit = (int(v) for v in np.asarray(dis).sum(axis=0)) if dis else (0, 0)
        out["box"] = {"labels": labels, "hits": hits, "detections": dets, "false_boxes": false,
                      "hit_rate": M.ratio(hits, labels),
                      "false_boxes_per_frame": M.ratio(false, len(bx)),
                      "distractors": d_lab, "distractor_hits": d_hit,
                      "distractor_hit_rate": M.ratio(d_hit, d_lab), "frames": len(bx)}
    if sequential:
        lab = [f["label"] for f in frames]
        al = [f["alarm"] for f in frames]
        rate, onsets, free = M.false_alarms_per_1000(lab, al)
        has_fire = any(lab)
        latency = M.frames_to_first_alarm(lab, al)
        out["alarm"] = {"frames_to_first_alarm": latency,
                        "missed": bool(has_fire and latency is None),
                        "has_fire": bool(has_fire),
                        "false_alarms_per_1000": rate, "false_alarm_onsets": onsets,
                        "fire_free_frames": free,
                        "alarm_frames": sum(al)}
    return out
