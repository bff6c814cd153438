"""The sections of the pipeline tail every mask-producing method shares (spec §4):
``[opening]``, ``[blobs]``, ``[tracker]``, ``[alarm]``. These are the one source of the tail's
defaults (:class:`~firesight.pipeline.tracking.Tracker` and
:class:`~firesight.pipeline.tracking.AlarmLogic` take theirs from here)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from .section import Section

__all__ = ["OpeningConfig", "BlobConfig", "TrackerConfig", "AlarmConfig"]


@dataclass(frozen=True)
class OpeningConfig(Section):
    """Opening (25): structuring element C, ``size``×``size`` px, shape ellipse/rect/cross."""

    SECTION = "opening"
    size: int = 3
    shape: Literal["ellipse", "rect", "cross"] = "ellipse"


@dataclass(frozen=True)
class BlobConfig(Section):
    """Blob counter (§4): components smaller than ``min_area`` pixels are ignored.

    ``merge_gap`` (px, 0 = off, not in the thesis): mask pieces at most this far apart are one
    blob (one detection), so a flame or plume broken into fragments is not counted several
    times.
    """

    SECTION = "blobs"
    min_area: int = 10
    connectivity: Literal[4, 8] = 8
    merge_gap: int = 0

    def check(self) -> None:
        self._require(self.merge_gap >= 0, "merge_gap", f"must be ≥ 0, got {self.merge_gap}")


@dataclass(frozen=True)
class TrackerConfig(Section):
    """Blob association across frames (§4): IoU first, then centroid distance in pixels.

    ``group_gap``: blobs whose boxes are within this many pixels of each other are fragments of
    one fire and share a track (its area is their sum); negative = every blob is its own unit.
    ``follow_camera``: before association, each live track is moved by the camera's motion
    since its last blob (the median shift of tracked corners,
    :class:`~firesight.flow.camera_motion.FrameShift`), so a fire keeps its track while the
    camera pans faster than ``max_distance`` over the frames it is missed; off by default (the
    thesis's tracker compares positions in image coordinates).
    """

    SECTION = "tracker"
    iou_min: float = 0.1
    max_distance: float = 40.0
    max_missed: int = 10
    group_gap: float = 8.0
    follow_camera: bool = False


@dataclass(frozen=True)
class AlarmConfig(Section):
    """Persistence alarm (§4): seen in ``n`` of the last ``m`` frames with area ≥ ``min_area``."""

    SECTION = "alarm"
    n: int = 6
    m: int = 10
    min_area: int = 30
