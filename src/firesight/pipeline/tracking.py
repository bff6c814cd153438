"""Tracking blobs across frames and the persistence alarm (spec §4).

:class:`Tracker` gives each fire a stable id: a blob continues the live track it overlaps most
(IoU ≥ ``iou_min``), or failing that the one whose last centroid is nearest within
``max_distance`` pixels; otherwise it starts a new track. Blobs within ``group_gap`` pixels of
each other are first grouped as fragments of one fire (a flickering flame breaks into pieces) and
tracked as one unit, so one fire keeps one id. A track unseen for more than
``max_missed`` frames ends. Given the camera's motion each frame (``[tracker] follow_camera``),
a live track is compared at where its last blob has moved to since. :class:`AlarmLogic` raises
the alarm for a track seen in at least ``n`` of the last ``m`` frames with an area of at least
``min_area`` pixels.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..config.pipeline import AlarmConfig, TrackerConfig
from ..errors import InputError
from ..types import BBox, Blob

__all__ = ["Track", "Tracker", "AlarmLogic", "bbox_iou", "group_blobs"]


def bbox_iou(a: BBox, b: BBox) -> float:
    """Intersection over union of two ``(x, y, w, h)`` boxes (0 when disjoint)."""
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    iw = min(ax + aw, bx + bw) - max(ax, bx)
    ih = min(ay + ah, by + bh) - max(ay, by)
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    union = aw * ah + bw * bh - inter
    return float(inter / union) if union > 0 else 0.0


@dataclass
class Track:
    """One fire followed across frames.

    ``seen`` holds, for each of the last ``m`` processed frames, whether the track had a blob.
    ``path`` is the centroid history ``(frame index, x, y)``. ``offset`` is the camera's motion
    (px) since the frame of ``blob``: where the tracker expects the fire now, relative to it.
    """

    id: int
    blob: Blob
    first_frame: int
    last_frame: int
    seen: deque[bool]
    path: list[tuple[int, float, float]] = field(default_factory=list)
    alarmed: bool = False
    offset: tuple[float, float] = (0.0, 0.0)

    @property
    def hits(self) -> int:
        """Frames among the last ``m`` in which this track was seen."""
        return sum(self.seen)


_TRACKER, _ALARM = TrackerConfig(), AlarmConfig()  # the one source of the defaults


class Tracker:
    """Greedy IoU-then-distance association of blobs to tracks (stable ids, see module doc)."""

    def __init__(
        self,
        iou_min: float = _TRACKER.iou_min,
        max_distance: float = _TRACKER.max_distance,
        max_missed: int = _TRACKER.max_missed,
        window: int = _ALARM.m,
        group_gap: float = _TRACKER.group_gap,
    ):
        if not 0.0 <= iou_min <= 1.0:
            raise InputError("tracker iou_min", f"must be in [0, 1], got {iou_min}")
        if max_distance < 0 or max_missed < 0 or window < 1:
            raise InputError("tracker", "max_distance, max_missed must be ≥ 0 and window ≥ 1")
        self.group_gap = group_gap
        self.iou_min = iou_min
        self.max_distance = max_distance
        self.max_missed = max_missed
        self.window = window
        self.tracks: dict[int, Track] = {}
        self._next_id = 1

    def reset(self) -> None:
        """Forget every track; ids keep counting, so an id is never reused by one tracker."""
        self.tracks.clear()

    def update(self, blobs: Sequence[Blob], frame_index: int,
               shift: tuple[float, float] | None = None) -> list[tuple[Blob, Track]]:
        """Associate this frame's blobs with tracks; ``(blob, track)`` pairs in blob order.

        With ``group_gap`` ≥ 0, blobs whose boxes lie within ``group_gap`` pixels of each other
        are first grouped (fragments of one fire) and the group is tracked as one unit: its
        blobs share the track id, and the track's area is the group's total. ``shift``: the
        camera's motion ``(dx, dy)`` since the previous frame (a scene point at ``x`` then is
        at ``x + (dx, dy)`` now); every live track is first moved by it.
        """
        if shift is not None:
            for tr in self.tracks.values():
                tr.offset = (tr.offset[0] + shift[0], tr.offset[1] + shift[1])
        if self.group_gap < 0 or len(blobs) < 2:
            return self._update_units(list(blobs), [[k] for k in range(len(blobs))],
                                      blobs, frame_index)
        groups = group_blobs(blobs, self.group_gap)
        units = [_union_blob(blobs, g) for g in groups]
        return self._update_units(units, groups, blobs, frame_index)

    def _update_units(self, units: list[Blob], groups: list[list[int]], blobs: Sequence[Blob],
                      frame_index: int) -> list[tuple[Blob, Track]]:
        # _associate returns one (unit, track) pair per unit, in unit order.
        tracks = [track for _unit, track in self._associate(units, frame_index)]
        pairs = [(k, tracks[i]) for i, members in enumerate(groups) for k in members]
        pairs.sort(key=lambda kt: kt[0])
        return [(blobs[k], track) for k, track in pairs]

    def _associate(self, blobs: Sequence[Blob], frame_index: int) -> list[tuple[Blob, Track]]:
        live = list(self.tracks.values())
        pairs: list[tuple[float, int, int]] = []  # (cost, blob idx, track idx)
        expected = [_moved(tr.blob, tr.offset) for tr in live]
        for bi, blob in enumerate(blobs):
            for ti, (box, (cx, cy)) in enumerate(expected):
                iou = bbox_iou(blob.bbox, box)
                if iou >= self.iou_min and iou > 0:
                    pairs.append((1.0 - iou, bi, ti))
                else:
                    d = float(np.hypot(blob.centroid[0] - cx, blob.centroid[1] - cy))
                    if d <= self.max_distance:
                        pairs.append((1.0 + d / (self.max_distance + 1e-9), bi, ti))
        pairs.sort()
        blob_track: dict[int, Track] = {}
        used: set[int] = set()
        for _cost, bi, ti in pairs:
            if bi in blob_track or ti in used:
                continue
            blob_track[bi] = live[ti]
            used.add(ti)
        for ti, tr in enumerate(live):
            if ti not in used:
                tr.seen.append(False)
                if frame_index - tr.last_frame > self.max_missed:
                    del self.tracks[tr.id]
        out = []
        for bi, blob in enumerate(blobs):
            tr = blob_track.get(bi)
            if tr is None:
                tr = Track(self._next_id, blob, frame_index, frame_index,
                           deque(maxlen=self.window))
                self.tracks[tr.id] = tr
                self._next_id += 1
            tr.blob = blob
            tr.offset = (0.0, 0.0)
            tr.last_frame = frame_index
            tr.seen.append(True)
            tr.path.append((frame_index, blob.centroid[0], blob.centroid[1]))
            out.append((blob, tr))
        return out


def _moved(blob: Blob, offset: tuple[float, float]) -> tuple[BBox, tuple[float, float]]:
    """``blob``'s box and centroid moved by ``offset`` (the box may leave the frame)."""
    (x, y, w, h), (cx, cy), (dx, dy) = blob.bbox, blob.centroid, offset
    if dx == 0.0 and dy == 0.0:
        return blob.bbox, blob.centroid
    return (x + dx, y + dy, w, h), (cx + dx, cy + dy)  # type: ignore[return-value]


def group_blobs(blobs: Sequence[Blob], gap: float) -> list[list[int]]:
    """Indices of ``blobs`` grouped by box proximity: two blobs are in one group when the gap
    between their boxes is ≤ ``gap`` pixels (transitively). Vectorised; groups in first-index
    order."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    b = np.array([blob.bbox for blob in blobs], np.float64)
    x0, y0, x1, y1 = b[:, 0], b[:, 1], b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    gx = np.maximum(x0[:, None], x0[None, :]) - np.minimum(x1[:, None], x1[None, :])
    gy = np.maximum(y0[:, None], y0[None, :]) - np.minimum(y1[:, None], y1[None, :])
    near = (gx <= gap) & (gy <= gap)
    _, labels = connected_components(csr_matrix(near), directed=False)
    groups: dict[int, list[int]] = {}
    for k, lab in enumerate(labels):
        groups.setdefault(int(lab), []).append(k)
    return list(groups.values())


def _union_blob(blobs: Sequence[Blob], members: list[int]) -> Blob:
    """One blob standing for a group: union box, total area, area-weighted centroid."""
    if len(members) == 1:
        return blobs[members[0]]
    bs = [blobs[k] for k in members]
    x0 = min(b.bbox[0] for b in bs)
    y0 = min(b.bbox[1] for b in bs)
    x1 = max(b.bbox[0] + b.bbox[2] for b in bs)
    y1 = max(b.bbox[1] + b.bbox[3] for b in bs)
    area = sum(b.area for b in bs)
    cx = sum(b.centroid[0] * b.area for b in bs) / area
    cy = sum(b.centroid[1] * b.area for b in bs) / area
    return Blob(bs[0].label, area, (x0, y0, x1 - x0, y1 - y0), (cx, cy))


@dataclass(frozen=True)
class AlarmLogic:
    """Alarm when a track is seen in ≥ ``n`` of the last ``m`` frames with area ≥ ``min_area``.

    Defaults: n = 6 of m = 10 frames (≈ 0.25–0.4 s of video: a flicker or a passing reflection
    does not alarm) and min_area = 30 px (a fire of about 6×5 px at 400×256).
    """

    n: int = _ALARM.n
    m: int = _ALARM.m
    min_area: int = _ALARM.min_area

    def __post_init__(self) -> None:
        if not (1 <= self.n <= self.m):
            raise InputError("alarm", f"need 1 ≤ n ≤ m, got n={self.n}, m={self.m}")
        if self.min_area < 0:
            raise InputError("alarm min_area", f"must be ≥ 0, got {self.min_area}")

    def check(self, track: Track) -> bool:
        """True when this track (seen in the current frame) meets the alarm condition."""
        recent = list(track.seen)[-self.m:]
        return sum(recent) >= self.n and track.blob.area >= self.min_area
