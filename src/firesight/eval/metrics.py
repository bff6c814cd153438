"""Scoring functions of firesight: pixels, frames, boxes, alarms, speed — the only place a
score is computed (the harness of :mod:`.scoring` and every protocol of :mod:`.protocols` use
these).

Every function is pure (arrays or counts in, numbers out).

**Empty denominators.** A value that is undefined — a ratio whose denominator is zero, e.g.
precision of an empty prediction, a hit rate without labelled boxes, a rate per frame over no
frames — is ``None`` (``null`` in JSON), never a silent 0, 1 or NaN, so a table shows "–"
instead of a number that was never measured. Means over items skip the undefined values and say
how many were defined (:func:`mean_defined`). :func:`ratio` is the one division; rounding for
display (:func:`rounded`) keeps ``None``.

Notation: for binary label ``G`` and prediction ``P`` over pixels (or frames),
``TP = |P ∧ G|``, ``FP = |P ∧ ¬G|``, ``FN = |¬P ∧ G|``, ``TN = |¬P ∧ ¬G|``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..pipeline.tracking import bbox_iou

__all__ = [
    "Counts",
    "ratio",
    "rounded",
    "pixel_counts",
    "precision",
    "recall",
    "f1_score",
    "iou",
    "mcc",
    "fpr",
    "counts_metrics",
    "mean_defined",
    "box_iou",
    "box_centre_inside",
    "boxes_overlap",
    "HIT_RULES",
    "BoxMatch",
    "hit_matrix",
    "match_boxes",
    "TrackAlarmReplay",
    "frames_to_first_alarm",
    "false_alarms_per_1000",
    "frames_per_second",
    "pr_curve",
    "ROC_FPRS",
    "tpr_at_fpr",
]

BoxT = tuple[float, float, float, float]
"""``(x, y, w, h)`` with top-left origin, pixels."""


def ratio(num: float, den: float) -> float | None:
    """``num / den``, or ``None`` when ``den == 0`` (undefined; module doc)."""
    return None if den == 0 else float(num) / float(den)


def rounded(value: float | None, digits: int) -> float | None:
    """``round(value, digits)`` for display; ``None`` (undefined) stays ``None``."""
    return None if value is None else round(value, digits)


@dataclass(frozen=True)
class Counts:
    """Confusion counts of a binary decision (pixels or frames)."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    tn: int = 0

    def __add__(self, other: Counts) -> Counts:
        return Counts(self.tp + other.tp, self.fp + other.fp, self.fn + other.fn,
                      self.tn + other.tn)

    @property
    def total(self) -> int:
        return self.tp + self.fp + self.fn + self.tn

    def to_json(self) -> dict[str, int]:
        return {"tp": self.tp, "fp": self.fp, "fn": self.fn, "tn": self.tn}


def pixel_counts(pred: np.ndarray, label: np.ndarray) -> Counts:
    """Pixel confusion counts of a bool prediction against a bool label of the same shape.

    ``TP = Σ P·G``, ``FP = Σ P·(1−G)``, ``FN = Σ (1−P)·G``, ``TN = N − TP − FP − FN``.
    """
    if pred.shape != label.shape:
        raise InputError("prediction", f"shape {pred.shape} differs from label {label.shape}")
    p = np.asarray(pred, dtype=bool)
    g = np.asarray(label, dtype=bool)
    tp = int(np.count_nonzero(p & g))
    np_ = int(np.count_nonzero(p))
    ng = int(np.count_nonzero(g))
    fp = np_ - tp
    fn = ng - tp
    return Counts(tp, fp, fn, int(p.size) - tp - fp - fn)


def precision(c: Counts) -> float | None:
    """Precision ``TP / (TP + FP)``; undefined (None) for an empty prediction."""
    return ratio(c.tp, c.tp + c.fp)


def recall(c: Counts) -> float | None:
    """Recall (= TPR, hit rate) ``TP / (TP + FN)``; undefined (None) for an empty label."""
    return ratio(c.tp, c.tp + c.fn)


def f1_score(c: Counts) -> float | None:
    """F1 ``2·TP / (2·TP + FP + FN)`` (harmonic mean of precision and recall).

    Undefined (None) when label and prediction are both empty.
    """
    return ratio(2 * c.tp, 2 * c.tp + c.fp + c.fn)


def iou(c: Counts) -> float | None:
    """Intersection over union (Jaccard) ``TP / (TP + FP + FN)``; None when both are empty."""
    return ratio(c.tp, c.tp + c.fp + c.fn)


def fpr(c: Counts) -> float | None:
    """False-positive rate ``FP / (FP + TN)``; None when there are no negatives."""
    return ratio(c.fp, c.fp + c.tn)


def mcc(c: Counts) -> float | None:
    """Matthews correlation coefficient.

    ``MCC = (TP·TN − FP·FN) / √((TP+FP)(TP+FN)(TN+FP)(TN+FN))`` in [−1, 1]; None when any of
    the four sums is zero (e.g. an empty prediction, or a label without negatives).
    """
    den = (c.tp + c.fp) * (c.tp + c.fn) * (c.tn + c.fp) * (c.tn + c.fn)
    if den == 0:
        return None
    return (c.tp * c.tn - c.fp * c.fn) / math.sqrt(float(den))


def counts_metrics(c: Counts) -> dict[str, float | None]:
    """Precision, recall, F1, IoU, MCC and FPR of one set of counts."""
    return {"precision": precision(c), "recall": recall(c), "f1": f1_score(c), "iou": iou(c),
            "mcc": mcc(c), "fpr": fpr(c)}


def mean_defined(values: Iterable[float | None]) -> tuple[float | None, int]:
    """Mean of the defined (non-None) values and how many there were: ``(Σ v / n, n)``.

    The per-frame mean of a metric is taken over the frames where it is defined, e.g. the mean
    per-frame F1 skips frames whose label and prediction are both empty.
    """
    vals = [v for v in values if v is not None]
    return (float(np.mean(vals)) if vals else None), len(vals)


# ----------------------------------------------------------------------------------------- boxes


def box_iou(a: BoxT, b: BoxT) -> float:
    """IoU of two ``(x, y, w, h)`` boxes: ``|A ∩ B| / (|A| + |B| − |A ∩ B|)`` (0 if disjoint)."""
    return bbox_iou(a, b)


def box_centre_inside(det: BoxT, label: BoxT) -> bool:
    """True when the centre ``(x + w/2, y + h/2)`` of ``det`` lies inside ``label``."""
    cx, cy = det[0] + det[2] / 2.0, det[1] + det[3] / 2.0
    x, y, w, h = label
    return x <= cx <= x + w and y <= cy <= y + h


def boxes_overlap(a: BoxT, b: BoxT) -> bool:
    """True when two ``(x, y, w, h)`` boxes share an area > 0 (touching edges do not count)."""
    return (min(a[0] + a[2], b[0] + b[2]) > max(a[0], b[0])
            and min(a[1] + a[3], b[1] + b[3]) > max(a[1], b[1]))


HIT_RULES = ("iou-or-centre", "iou", "overlap")
"""When a detection *hits* a labelled box: ``iou-or-centre`` — ``IoU ≥ iou_min`` or the
detection's centre inside the box (the harness); ``iou`` — ``IoU ≥ iou_min`` only (the strict hit
of the IR protocols); ``overlap`` — any shared area (the IR protocols' "touches")."""


@dataclass(frozen=True)
class BoxMatch:
    """Box scoring of one frame.

    ``hits`` labelled target boxes hit by at least one detection, out of ``labels``;
    ``false_boxes`` detections that hit no target box, out of ``detections``. Labelled
    distractors (non-target objects, e.g. class 0 "hot non-fire object" of the thermal sets) are
    their own category: ``distractor_hits`` of the ``distractors`` are hit by some detection, and
    ``on_distractors`` of the false boxes hit a distractor (so ``false_boxes − on_distractors``
    hit no labelled object at all).
    """

    labels: int
    hits: int
    detections: int
    false_boxes: int
    distractors: int = 0
    distractor_hits: int = 0
    on_distractors: int = 0

    @property
    def other_false(self) -> int:
        """False boxes on no labelled object (neither target nor distractor)."""
        return self.false_boxes - self.on_distractors


def hit_matrix(dets: Sequence[BoxT], labels: Sequence[BoxT], iou_min: float,
                rule: str) -> np.ndarray:
    """``hit[i, j]``: detection ``i`` hits labelled box ``j`` under ``rule`` (:data:`HIT_RULES`)."""
    if rule not in HIT_RULES:
        raise InputError("box hit rule", f"unknown {rule!r} (known: {', '.join(HIT_RULES)})")
    out = np.zeros((len(dets), len(labels)), bool)
    for i, d in enumerate(dets):
        for j, lab in enumerate(labels):
            if rule == "overlap":
                out[i, j] = boxes_overlap(d, lab)
            elif rule == "iou":
                out[i, j] = box_iou(d, lab) >= iou_min
            else:
                out[i, j] = box_iou(d, lab) >= iou_min or box_centre_inside(d, lab)
    return out


def match_boxes(dets: Sequence[BoxT], labels: Sequence[BoxT], iou_min: float = 0.1,
                distractors: Sequence[BoxT] = (), rule: str = "iou-or-centre") -> BoxMatch:
    """Score detections against the labelled target boxes (and distractors) of one frame.

    By default a detection *hits* a labelled box when ``IoU ≥ iou_min`` (0.1) or when the
    detection's centre falls inside the labelled box (other rules: :data:`HIT_RULES`).
    ``hits = #{target boxes hit by ≥ 1 detection}``, ``false_boxes = #{detections hitting no
    target box}``, ``distractor_hits = #{distractor boxes hit by ≥ 1 detection}``,
    ``on_distractors = #{false boxes hitting ≥ 1 distractor}``. Hit rate = Σ hits / Σ labels and
    false boxes per frame = Σ false_boxes / frames are formed over a clip.
    """
    ht = hit_matrix(dets, labels, iou_min, rule)
    hd = hit_matrix(dets, distractors, iou_min, rule)
    false = ~ht.any(axis=1)
    return BoxMatch(len(labels), int(ht.any(axis=0).sum()), len(dets), int(false.sum()),
                    len(distractors), int(hd.any(axis=0).sum()),
                    int((false & hd.any(axis=1)).sum()))


# ---------------------------------------------------------------------------------------- alarms


def frames_to_first_alarm(label_fire: Sequence[bool | None], alarm: Sequence[bool]) -> int | None:
    """Frames from the first labelled fire frame ``f0`` to the first alarm at or after it.

    ``latency = min{k ≥ f0 : alarm[k]} − f0`` (0 = alarm on the first fire frame). None when the
    clip has no fire frame or no alarm after ``f0`` (a missed fire; count those separately).
    Unlabelled frames (None) are neither fire nor fire-free.
    """
    f0 = next((k for k, f in enumerate(label_fire) if f), None)
    if f0 is None:
        return None
    a = next((k for k in range(f0, len(alarm)) if alarm[k]), None)
    return None if a is None else a - f0


def false_alarms_per_1000(label_fire: Sequence[bool | None],
                          alarm: Sequence[bool]) -> tuple[float | None, int, int]:
    """False alarms per 1000 fire-free frames: ``1000 · A / F``.

    ``A`` counts alarm *onsets* (frames where the alarm turns on: ``alarm[k] ∧ ¬alarm[k−1]``) on
    frames labelled fire-free, ``F`` the frames labelled fire-free. Returns ``(rate, A, F)``;
    rate is None when ``F = 0``.
    """
    onsets = 0
    free = 0
    prev = False
    for f, a in zip(label_fire, alarm, strict=True):
        if f is False:
            free += 1
            if a and not prev:
                onsets += 1
        prev = a
    r = ratio(1000 * onsets, free)
    return r, onsets, free


class TrackAlarmReplay:
    """The N-of-M alarm condition replayed per track on a method's detections, to say *which*
    track an alarm is on (a :class:`~firesight.types.FrameResult` only says that one is).

    A detection makes its track *alarm-worthy* at frame ``k`` when the track had area
    ``≥ min_area`` in at least ``n`` of the frames ``k − m + 1 … k``. (The pipeline's own alarm
    counts the frames a track was seen at any area and asks for ``≥ min_area`` only now; the
    replay is the stricter reading, used by the ``smoke-video`` protocol.) Also remembers the
    frame each track was first seen (:meth:`born`).
    """

    def __init__(self, n: int, m: int, min_area: int):
        self.n, self.m, self.min_area = n, m, min_area
        self._born: dict[int, int] = {}
        self._seen: dict[int, list[int]] = {}

    def update(self, index: int, track_id: int, area: int) -> bool:
        """Record a detection of ``track_id`` at frame ``index``; True when alarm-worthy."""
        self._born.setdefault(track_id, index)
        if area >= self.min_area:
            self._seen.setdefault(track_id, []).append(index)
        hits = [f for f in self._seen.get(track_id, []) if f > index - self.m]
        return len(hits) >= self.n

    def born(self, track_id: int) -> int:
        """The first frame ``track_id`` was recorded in."""
        return self._born[track_id]


def frames_per_second(frames: int, seconds: float) -> float | None:
    """Throughput ``frames / seconds`` of a detector's ``process`` calls (None if no time)."""
    return ratio(frames, seconds) if seconds > 0 else None


def _threshold_sweep(scores: Sequence[float | None], positive: Sequence[bool]
                     ) -> list[tuple[float, int, int]]:
    """``(τ, TP(τ), FP(τ))`` for every distinct score ``τ``, descending, where an item counts
    when its score ``≥ τ`` (``None`` = never): the one sweep behind :func:`pr_curve` and
    :func:`tpr_at_fpr`."""
    pairs = sorted(((float(s), bool(p)) for s, p in zip(scores, positive, strict=True)
                    if s is not None), key=lambda x: -x[0])
    out: list[tuple[float, int, int]] = []
    tp = fp = 0
    i = 0
    while i < len(pairs):
        s = pairs[i][0]
        while i < len(pairs) and pairs[i][0] == s:
            tp += pairs[i][1]
            fp += not pairs[i][1]
            i += 1
        out.append((s, tp, fp))
    return out


def pr_curve(scores: Sequence[float | None], positive: Sequence[bool],
             ) -> tuple[list[float], list[float], list[float]]:
    """Precision–recall points from sweeping a threshold ``τ`` over per-item scores.

    An item is predicted positive when its score ``≥ τ`` (``None`` = never positive). For each
    distinct score ``τ`` (descending): ``P(τ) = TP(τ) / (TP(τ) + FP(τ))``,
    ``R(τ) = TP(τ) / #positives``. Returns ``(thresholds, precision, recall)``.
    """
    pos_total = int(sum(bool(p) for p in positive))
    sweep = _threshold_sweep(scores, positive)
    if not sweep or pos_total == 0:
        return [], [], []
    return ([s for s, _, _ in sweep], [tp / (tp + fp) for _, tp, fp in sweep],
            [tp / pos_total for _, tp, _ in sweep])


ROC_FPRS = (0.01, 0.02, 0.05, 0.10)
"""False-positive rates at which :func:`tpr_at_fpr` reports the image-level TPR."""


def tpr_at_fpr(scores: Sequence[float | None], positive: Sequence[bool],
               fprs: Sequence[float] = ROC_FPRS) -> list[dict[str, float | None]]:
    """Image-level ROC points: for each target rate ``α``, the largest ``TPR(τ)`` over
    thresholds ``τ`` with ``FPR(τ) = FP(τ) / #negatives ≤ α``.

    An item is flagged when its score ``≥ τ`` (``None`` = never flagged, so such positives are
    never found). ``TPR(τ) = TP(τ) / #positives``. Thresholds run over the distinct scores plus
    ``+∞`` (nothing flagged: TPR 0, FPR 0). Returns ``[{"fpr_max", "tpr", "fpr", "threshold"}]``;
    every value is ``None`` when there are no positives or no negatives.
    """
    pos_total = int(sum(bool(p) for p in positive))
    neg_total = len(positive) - pos_total
    if pos_total == 0 or neg_total == 0:
        return [{"fpr_max": float(a), "tpr": None, "fpr": None, "threshold": None} for a in fprs]
    pts = [(float("inf"), 0.0, 0.0)]  # (threshold, tpr, fpr)
    pts += [(s, tp / pos_total, fp / neg_total) for s, tp, fp in _threshold_sweep(scores, positive)]
    out: list[dict[str, float | None]] = []
    for a in fprs:
        ok = [p for p in pts if p[2] <= a + 1e-12]
        thr, tpr, f = max(ok, key=lambda p: (p[1], -p[2]))
        out.append({"fpr_max": float(a), "tpr": tpr, "fpr": f,
                    "threshold": None if thr == float("inf") else thr})
    return out
