"""Several detectors in one pass: ``--method A+B`` (e.g. ``colour+smoke``, ``visible+smoke``).

Every part detector sees the same frame. Their results merge into one :class:`FrameResult`:
the union of the masks, every detection (track ids renumbered so that ids from different parts
never collide: each ``(part, track id)`` gets its own id on first sight), stage masks and timings
prefixed by the part's name (``smoke/opening``), and the alarm raised if any part raises it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ..errors import MethodError
from ..pipeline.detector import Detector
from ..types import Frame, FrameResult

__all__ = ["CombinedDetector"]


class CombinedDetector(Detector):
    """Run ``parts`` on each frame and merge their results (see module doc)."""

    def __init__(self, parts: Sequence[Detector], name: str | None = None):
        if len(parts) < 2:
            raise MethodError("a combined method needs at least two detectors (A+B)")
        self.parts = list(parts)
        self.labels = self._labels(self.parts)
        self.name = name or "+".join(self.labels)
        self._ids: dict[tuple[int, int], int] = {}

    @staticmethod
    def _labels(parts: Sequence[Detector]) -> list[str]:
        labels: list[str] = []
        for k, p in enumerate(parts):
            base = p.name or f"part{k}"
            labels.append(base if base not in labels else f"{base}#{k}")
        return labels

    def reset(self) -> None:
        for p in self.parts:
            p.reset()
        self._ids.clear()

    def _track_id(self, part: int, track: int) -> int:
        key = (part, track)
        if key not in self._ids:
            self._ids[key] = len(self._ids) + 1
        return self._ids[key]

    def process(self, frame: Frame) -> FrameResult:
        results = [p.process(frame) for p in self.parts]
        mask = np.zeros(frame.shape, dtype=bool)
        detections = []
        stages: dict[str, np.ndarray] = {}
        timings: dict[str, float] = {}
        for k, (label, res) in enumerate(zip(self.labels, results, strict=True)):
            mask |= res.mask
            stages[label] = res.mask
            for stage, m in res.stages.items():
                stages[f"{label}/{stage}"] = m
            for stage, t in res.timings.items():
                timings[f"{label}/{stage}"] = t
            for d in res.detections:
                detections.append(dataclasses.replace(d, track_id=self._track_id(k, d.track_id)))
        alarm = any(r.alarm for r in results)
        return FrameResult(frame, mask, tuple(detections), alarm, stages, timings)
