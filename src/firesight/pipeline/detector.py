"""The detector interface and the post-processing every mask-producing detector shares.

A detector is a small stateful object (it may keep the previous frame, a flow warm start, the
tracker): ``process(frame) -> FrameResult``, ``reset()`` between sources. Compute only — no I/O.

:class:`MaskTracker` is the tail of every pipeline: opening (25) → blob counter → tracker →
alarm logic (§4) → :class:`~firesight.types.Detection` records.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from ..config import Config
from ..flow.camera_motion import FrameShift
from ..types import Blob, Detection, Frame, FrameResult, Kind
from .blobs import label_blobs
from .morphology import opening
from .tracking import AlarmLogic, Tracker

__all__ = ["Detector", "MaskTracker", "Stopwatch"]


class Stopwatch:
    """Collects per-stage wall times (seconds) for :attr:`FrameResult.timings`."""

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, stage: str) -> None:
        """Charge the time since the previous lap to ``stage``."""
        now = time.perf_counter()
        self.timings[stage] = self.timings.get(stage, 0.0) + now - self._t
        self._t = now


class Detector(ABC):
    """A detection method: frames in, :class:`FrameResult` out."""

    #: The method's CLI name (``--method``).
    name: str = ""
    #: What the method reads: ``"visible"`` (RGB frames), ``"thermal"`` (``Frame.ir`` or a
    #: thermal image), ``"fusion"`` (both). The evaluation harness uses it to pick the data.
    modality: str = "visible"
    #: True when the method needs a previous frame (a motion rule): on a single still or on
    #: the first frame of a sequence it detects nothing by construction.
    needs_motion: bool = False

    @abstractmethod
    def process(self, frame: Frame) -> FrameResult:
        """Detect in one frame (frames of one source must come in order)."""

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget all state (call between unrelated sources)."""


class MaskTracker:
    """Opening → blobs → tracking → alarm on a candidate mask (spec §4).

    Parameters
    ----------
    config:
        Uses its ``opening``, ``blobs``, ``tracker`` and ``alarm`` sections.
    kind:
        The detection kind written in the records (``"fire"`` or ``"smoke"``).
    apply_opening:
        False for raw rule methods (``rule:<name>``): the mask is kept as the rule gave it.
    merge_gap_fraction, min_area_fraction:
        Frame-relative blob grouping (0 = off, the default: only ``[blobs]`` applies). Pieces
        at most ``max(merge_gap, round(merge_gap_fraction · long side))`` px apart are one
        blob, and a blob needs ``max(min_area, ⌈min_area_fraction · H · W⌉)`` pixels to become
        a detection. They change the detections (boxes, tracks, alarms), never the mask: the
        learned smoke tail (``[learned] smoke_merge_gap_fraction`` …) groups a plume's
        fragments into one box without losing its faint pixels.
    detected_mask:
        True: the returned mask holds only the pixels of blobs that became detections (pieces
        below the minimum area are dropped from it too), so a frame's mask is empty exactly when
        it has no detection. False (the default, every thesis method): the mask after opening.
    motion:
        With ``[tracker] follow_camera``, the camera-motion estimate the tracker moves its live
        tracks by (:class:`~firesight.flow.camera_motion.FrameShift`): a detector that already
        keeps one gives it here and advances it each frame itself; without it the tail keeps
        its own. The fit runs only on frames with a live track.
    """

    def __init__(self, config: Config, kind: Kind = "fire", apply_opening: bool = True,
                 merge_gap_fraction: float = 0.0, min_area_fraction: float = 0.0,
                 detected_mask: bool = False, motion: FrameShift | None = None):
        if not (0.0 <= merge_gap_fraction <= 1.0 and 0.0 <= min_area_fraction < 1.0):
            raise ValueError(f"merge_gap_fraction must be in [0, 1] and min_area_fraction in "
                             f"[0, 1), got {merge_gap_fraction}, {min_area_fraction}")
        self.config = config
        self.kind: Kind = kind
        self.apply_opening = apply_opening
        self.merge_gap_fraction = merge_gap_fraction
        self.min_area_fraction = min_area_fraction
        self.detected_mask = detected_mask
        self.alarm_logic = AlarmLogic(config.alarm.n, config.alarm.m, config.alarm.min_area)
        self.tracker = Tracker(
            iou_min=config.tracker.iou_min,
            max_distance=config.tracker.max_distance,
            max_missed=config.tracker.max_missed,
            window=config.alarm.m,
            group_gap=config.tracker.group_gap,
        )
        self.motion = (motion or FrameShift()) if config.tracker.follow_camera else None
        self._own_motion = self.motion is not None and motion is None  # it advances its own

    def reset(self) -> None:
        self.tracker.reset()
        if self._own_motion:
            self.motion.reset()  # type: ignore[union-attr]

    def __call__(
        self,
        frame: Frame,
        candidate: np.ndarray,
        stopwatch: Stopwatch,
        stages: dict[str, np.ndarray] | None = None,
        score: np.ndarray | None = None,
        blob_features: Callable[[Blob, np.ndarray], dict[str, float]] | None = None,
    ) -> FrameResult:
        """Finish a frame from its candidate mask.

        ``score`` (optional float H×W in [0, 1]) gives each detection the mean score over its
        blob's pixels; ``blob_features(blob, region)`` adds per-blob descriptors (e.g. OMT f1,
        f2), where ``region`` is the blob's bool mask cropped to its bbox.
        """
        stages = dict(stages or {})
        cfg = self.config
        if self.apply_opening:
            mask = opening(candidate, cfg.opening.size, cfg.opening.shape)  # type: ignore[arg-type]
            stages["opening"] = mask
            stopwatch.lap("opening")
        else:
            mask = candidate
        min_area, gap = cfg.blobs.min_area, cfg.blobs.merge_gap
        if self.merge_gap_fraction or self.min_area_fraction:
            h, w = mask.shape[:2]
            gap = max(gap, round(self.merge_gap_fraction * max(h, w)))
            min_area = max(min_area, math.ceil(self.min_area_fraction * h * w))
        blobs, labels = label_blobs(mask, min_area, cfg.blobs.connectivity, gap)
        if self.detected_mask and sum(b.area for b in blobs) != np.count_nonzero(mask):
            keep = np.zeros(int(labels.max()) + 1, bool)
            keep[[b.label for b in blobs]] = True
            mask = keep[labels]
        stopwatch.lap("blobs")
        detections = []
        alarm = False
        shift = None
        if self.motion is not None:
            if self._own_motion:
                self.motion.advance(frame.image)
            shift = self.motion.get() if self.tracker.tracks else None
        for blob, track in self.tracker.update(blobs, frame.index, shift):
            if self.alarm_logic.check(track):
                track.alarmed = True
                alarm = True
            s = None
            feats: dict[str, float] = dict(blob.features)
            if score is not None or blob_features is not None:
                x, y, w, h = blob.bbox
                box = (slice(y, y + h), slice(x, x + w))
                region = labels[box] == blob.label
                if score is not None:
                    s = float(np.clip(score[box][region].mean(), 0.0, 1.0))
                if blob_features is not None:
                    feats.update(blob_features(blob, region))
            detections.append(
                Detection(self.kind, track.id, blob.bbox, blob.area, s, blob.centroid, feats)
            )
        stopwatch.lap("tracking")
        return FrameResult(frame, mask, tuple(detections), alarm, stages, stopwatch.timings)
