"""Score one method on one clip: run the detector item by item and accumulate every metric.

:func:`evaluate_clip` is the unit of work the runner distributes. It returns a
:class:`~.results.ClipResult`: the clip's metrics (see :func:`summarise`), one
:class:`~.results.FrameScore` per frame, and small JPEG thumbnails for the report's gallery
(best/worst frames with overlays) and the thesis's per-frame panel figure.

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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..config import Config
from ..io.draw import annotate
from ..io.sinks import write_png
from ..methods.registry import make_detector
from ..pipeline.detector import Detector
from ..types import Frame, FrameResult
from . import metrics as M
from .datasets import Clip, Plane, Sample
from .results import (
    AlarmSummary,
    BoxSummary,
    ClipResult,
    ClipScores,
    FrameLevel,
    FrameScore,
    GalleryItem,
    Panel,
    PixelSummary,
    Speed,
)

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


def _frame_quality(rec: FrameScore) -> float | None:
    """Gallery ranking of one frame: per-frame F1 (pixels), box score, or 1/0 correct."""
    if rec.label is None:
        return None
    if rec.px is not None:
        return M.f1_score(rec.px)
    if rec.box is not None:
        labels, hits, _dets, false = rec.box
        if labels == 0 and false == 0:
            return None
        return (hits - false) / max(labels, 1)
    return 1.0 if rec.pred == rec.label else 0.0


def _frame_for(sample: Sample, clip: Clip) -> Frame:
    return Frame(sample.image, sample.index, sample.t, sample.name, clip.name, sample.ir)


def evaluate_clip(method: str, clip: Clip, config: Config | None = None,
                  plane: Plane = "visible", max_frames: int | None = None,
                  images: bool = True,
                  progress: Callable[[int], None] | None = None,
                  mask_dir: str | Path | None = None) -> ClipResult:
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
    frames: list[FrameScore] = []
    hist_pos = np.zeros(SCORE_BINS, np.int64)
    hist_neg = np.zeros(SCORE_BINS, np.int64)
    has_score_map = False
    seconds = 0.0
    n_len = len(clip) if max_frames is None else min(len(clip), max_frames)
    best: list[tuple[float, int, str]] = []
    worst: list[tuple[float, int, str]] = []
    panel: Panel | None = None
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
        px = box = distractor = None
        if lab is not None and lab.plane == (out_plane or sample.plane):
            if lab.mask is not None and lab.mask.shape == result.mask.shape:
                px = M.pixel_counts(result.mask, lab.mask)
                score = result.stages.get("score")
                if score is not None and np.issubdtype(np.asarray(score).dtype, np.floating) \
                        and score.shape == lab.mask.shape:
                    has_score_map = True
                    b = np.clip((np.asarray(score) * SCORE_BINS).astype(np.int64), 0,
                                SCORE_BINS - 1)
                    hist_pos += np.bincount(b[lab.mask], minlength=SCORE_BINS)
                    hist_neg += np.bincount(b[~lab.mask], minlength=SCORE_BINS)
            if lab.boxes is not None:
                bm = M.match_boxes([d.bbox for d in dets], lab.boxes,
                                   distractors=lab.distractors)
                box = (bm.labels, bm.hits, bm.detections, bm.false_boxes)
                if lab.distractors:
                    distractor = (bm.distractors, bm.distractor_hits)
        rec = FrameScore(
            sample.index, sample.name, None if lab is None else bool(lab.fire),
            bool(result.mask.any()), bool(dets), bool(result.alarm), len(dets),
            max((d.area for d in dets), default=0),
            max((d.score for d in dets if d.score is not None), default=None),
            px, box, distractor)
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
                panel = Panel(sample.index, sample.name, tuple(panel_tiles(result)))
    if part is not None and mask_dir is not None:
        final = Path(mask_dir)
        if final.exists():
            shutil.rmtree(final)
        os.replace(part, final)
    return ClipResult(
        method, clip.dataset, clip.name, clip.layout, target, plane, clip.sequential,
        summarise(frames, clip.sequential),
        Speed(seconds, M.frames_per_second(len(frames), seconds)), tuple(frames),
        (*clip.issues, *clip.read_issues),
        (tuple(hist_pos.tolist()), tuple(hist_neg.tolist())) if has_score_map else None,
        (tuple(GalleryItem(i, q, b) for q, i, b in best),
         tuple(GalleryItem(i, q, b) for q, i, b in worst)) if images else None,
        panel if images else None,
        camera=getattr(clip, "camera", None) or None)


def summarise(frames: Sequence[FrameScore], sequential: bool) -> ClipScores:
    """Metrics of a list of per-frame scores (one clip, or several pooled).

    ``frames``/``labelled``/``fire_frames`` counts and the sections ``frame`` and
    ``frame_detections`` (always), ``pixel`` and ``box`` (when those labels exist) and
    ``alarm`` (sequential clips).
    """
    labelled = [f for f in frames if f.label is not None]

    def frame_level(detected: Callable[[FrameScore], bool]) -> FrameLevel:
        return FrameLevel.of(M.Counts(
            sum(1 for f in labelled if detected(f) and f.label),
            sum(1 for f in labelled if detected(f) and not f.label),
            sum(1 for f in labelled if not detected(f) and f.label),
            sum(1 for f in labelled if not detected(f) and not f.label),
        ))

    pixel = box = alarm = None
    px = [f.px for f in frames if f.px is not None]
    if px:
        pooled = sum(px, M.Counts())
        mean: dict[str, float | int | None] = {}
        for name, fn in (("precision", M.precision), ("recall", M.recall), ("f1", M.f1_score),
                         ("iou", M.iou), ("mcc", M.mcc)):
            mean[name], mean[f"n_{name}"] = M.mean_defined(fn(c) for c in px)
        pixel = PixelSummary(M.counts_metrics(pooled), pooled, mean, len(px))
    bx = [f.box for f in frames if f.box is not None]
    if bx:
        labels, hits, dets, false = (int(v) for v in np.asarray(bx).sum(axis=0))
        dis = [f.distractor for f in frames if f.distractor is not None]
        d_lab, d_hit = (int(v) for v in np.asarray(dis).sum(axis=0)) if dis else (0, 0)
        box = BoxSummary(labels, hits, dets, false, M.ratio(hits, labels),
                         M.ratio(false, len(bx)), d_lab, d_hit, M.ratio(d_hit, d_lab), len(bx))
    if sequential:
        lab = [f.label for f in frames]
        al = [f.alarm for f in frames]
        rate, onsets, free = M.false_alarms_per_1000(lab, al)
        has_fire = any(lab)
        latency = M.frames_to_first_alarm(lab, al)
        alarm = AlarmSummary(latency, bool(has_fire and latency is None), bool(has_fire), rate,
                             onsets, free, sum(al))
    image_roc = None
    scored = [f for f in labelled if f.px is None and f.box is None]
    if scored and any(f.label for f in scored) and not all(f.label for f in scored):
        # image-level ROC points (image-label sets): score = largest detection score, frames
        # without a scored detection are never flagged
        image_roc = M.tpr_at_fpr([f.max_score for f in scored], [bool(f.label) for f in scored])
    return ClipScores(len(frames), len(labelled), sum(1 for f in labelled if f.label),
                      frame_level(lambda f: f.pred), frame_level(lambda f: f.pred_det),
                      pixel, box, alarm, image_roc)
