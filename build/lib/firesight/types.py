"""The records every part of firesight speaks: frames in, blobs/detections/results out.

All are frozen dataclasses validated on construction, so a malformed record fails where it is
made, not three modules later.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .errors import InputError

__all__ = ["Frame", "Blob", "Detection", "FrameResult", "Alarm", "AlarmState", "Kind", "BBox"]

Kind = Literal["fire", "smoke"]
BBox = tuple[int, int, int, int]
"""Axis-aligned box ``(x, y, w, h)`` in pixels, x to the right, y down, top-left origin."""


@dataclass(frozen=True, eq=False)
class Frame:
    """One input frame.

    Attributes
    ----------
    image:
        ``uint8`` H×W×3 **RGB** (converted from OpenCV's BGR once, in :mod:`firesight.io`).
    index:
        0-based position in its source.
    t:
        Time stamp in seconds from the start of the source.
    name:
        File stem of the frame (folder sources) or a zero-padded index (videos, streams); used to
        name per-frame outputs such as ``masks/<name>.png``.
    source:
        The source's display name (file or folder name).
    ir:
        Optional paired thermal frame (2-D, any numeric dtype) for IR and fusion methods.
    pose:
        Optional vehicle/camera pose (the simulator fills it; used for geolocation).
    """

    image: np.ndarray
    index: int
    t: float
    name: str
    source: str = ""
    ir: np.ndarray | None = None
    pose: Any = None

    def __post_init__(self) -> None:
        img = self.image
        if not isinstance(img, np.ndarray) or img.ndim != 3 or img.shape[2] != 3:
            shape = getattr(img, "shape", None)
            raise InputError(f"frame {self.name!r}", f"expected H×W×3 RGB, got shape {shape}")
        if img.dtype != np.uint8:
            raise InputError(f"frame {self.name!r}", f"expected uint8, got {img.dtype}")
        if img.shape[0] == 0 or img.shape[1] == 0:
            raise InputError(f"frame {self.name!r}", "empty image")
        if self.index < 0:
            raise InputError(f"frame {self.name!r}", f"negative index {self.index}")

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)`` in pixels."""
        return int(self.image.shape[0]), int(self.image.shape[1])


@dataclass(frozen=True)
class Blob:
    """A connected component of a detection mask (the thesis's blob counter, §4).

    ``features`` holds per-blob descriptors added by later stages (e.g. OMT ``f1``, ``f2``,
    mean ``delta_f``); values are plain floats so records serialise to JSON.
    """

    label: int
    area: int
    bbox: BBox
    centroid: tuple[float, float]
    features: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.area <= 0:
            raise InputError("blob", f"area must be positive, got {self.area}")
        x, y, w, h = self.bbox
        if w <= 0 or h <= 0 or x < 0 or y < 0:
            raise InputError("blob", f"invalid bbox {self.bbox}")


@dataclass(frozen=True)
class Detection:
    """One tracked fire or smoke region in one frame — the record every sink and metric reads.

    ``score`` is the detector's confidence in [0, 1] where it has one, else ``None``.
    ``position`` is the estimated ground position ``(east, north)`` in metres (or lon/lat when a
    geo reference is set) with ``position_sigma`` its 1-σ uncertainty in the same unit, when a pose
    and a camera model are known.
    """

    kind: Kind
    track_id: int
    bbox: BBox
    area: int
    score: float | None = None
    centroid: tuple[float, float] = (0.0, 0.0)
    features: dict[str, float] = field(default_factory=dict)
    position: tuple[float, float] | None = None
    position_sigma: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("fire", "smoke"):
            raise InputError("detection", f"kind must be 'fire' or 'smoke', got {self.kind!r}")
        if self.area <= 0:
            raise InputError("detection", f"area must be positive, got {self.area}")
        if self.score is not None and not (0.0 <= self.score <= 1.0):
            raise InputError("detection", f"score must be in [0, 1], got {self.score}")

    def to_json(self) -> dict[str, Any]:
        """The schema record of ``detections.jsonl`` (see README, *Output schema*)."""
        out: dict[str, Any] = {
            "kind": self.kind,
            "track_id": int(self.track_id),
            "bbox": [int(v) for v in self.bbox],
            "area": int(self.area),
            "score": None if self.score is None else float(self.score),
        }
        if self.features:
            out["features"] = {k: float(v) for k, v in self.features.items()}
        if self.position is not None:
            out["position"] = [float(self.position[0]), float(self.position[1])]
            out["position_sigma"] = (
                None if self.position_sigma is None else float(self.position_sigma)
            )
        return out


@dataclass(frozen=True, eq=False)
class FrameResult:
    """What a detector returns for one frame.

    Attributes
    ----------
    mask:
        Final ``bool`` H×W detection mask (what ``--save-masks`` writes).
    detections:
        Tracked regions in this frame.
    alarm:
        True when at least one track satisfies the alarm logic (N of M frames, minimum area).
    stages:
        Intermediate ``bool`` masks by stage name (e.g. ``"colour"``, ``"motion"``), for figures
        and debugging.
    timings:
        Seconds spent in each stage for this frame.
    """

    frame: Frame
    mask: np.ndarray
    detections: tuple[Detection, ...] = ()
    alarm: bool = False
    stages: dict[str, np.ndarray] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mask.dtype != np.bool_ or self.mask.shape != self.frame.shape:
            raise InputError(
                "result mask",
                f"expected bool {self.frame.shape}, got {self.mask.dtype} {self.mask.shape}",
            )

    def to_json(self) -> dict[str, Any]:
        """One line of ``detections.jsonl``."""
        return {
            "frame": int(self.frame.index),
            "source": self.frame.source,
            "t": float(self.frame.t),
            "detections": [d.to_json() for d in self.detections],
            "alarm": bool(self.alarm),
        }


AlarmState = Literal["candidate", "confirmed", "dismissed"]


@dataclass(frozen=True, eq=False)
class Alarm:
    """A fire (or smoke) alarm raised by a UAV, as sent to the ground station.

    Attributes
    ----------
    alarm_id:
        Unique id assigned on the UAV (e.g. a UUID string): a retried upload with the same id is
        the same alarm, not a new one.
    uav_id:
        Which vehicle raised it.
    t:
        Seconds since the UNIX epoch (real runs) or mission time (simulation) when raised.
    kind:
        ``"fire"`` or ``"smoke"``.
    state:
        ``"candidate"`` (first sighting), ``"confirmed"`` (after the confirmation views) or
        ``"dismissed"`` (by an operator).
    track_id:
        The detector's track id of the fire.
    position, position_sigma:
        Ground position ``(east, north)`` in metres in the local frame (or ``(lon, lat)`` in degrees
        when ``geo`` is True) and its 1-σ uncertainty in metres, when known.
    detections:
        The detections that support the alarm (e.g. one per confirmation view).
    evidence:
        Evidence images as uint8 RGB arrays (encoded by the sender).
    message:
        A short human-readable summary.
    """

    alarm_id: str
    uav_id: str
    t: float
    kind: Kind = "fire"
    state: AlarmState = "candidate"
    track_id: int | None = None
    position: tuple[float, float] | None = None
    position_sigma: float | None = None
    geo: bool = False
    detections: tuple[Detection, ...] = ()
    evidence: tuple[np.ndarray, ...] = ()
    message: str = ""

    def __post_init__(self) -> None:
        if not self.alarm_id or not isinstance(self.alarm_id, str):
            raise InputError("alarm", "alarm_id must be a non-empty string")
        if self.kind not in ("fire", "smoke"):
            raise InputError("alarm", f"kind must be 'fire' or 'smoke', got {self.kind!r}")
        if self.state not in ("candidate", "confirmed", "dismissed"):
            raise InputError("alarm", f"unknown state {self.state!r}")
        for k, img in enumerate(self.evidence):
            if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.ndim != 3:
                raise InputError(f"alarm evidence[{k}]", "expected uint8 H×W×3 RGB")
