"""The detection pipeline layer: the :class:`Detector` interface and the tail every mask-producing
method shares — opening (25), blob counter, tracker, alarm logic (spec §4) — and the loop that
runs a detector over a source. Imports only from the algorithm and core layers."""

from .detector import Detector, MaskTracker, Stopwatch

__all__ = ["Detector", "MaskTracker", "Stopwatch"]
