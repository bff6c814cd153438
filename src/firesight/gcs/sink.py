"""``firesight detect --gcs URL --token T``: a detection sink that sends one
:class:`~firesight.types.Alarm` per newly alarmed track, with the frame as evidence, through the
durable outbox (:class:`~.client.GcsClient`)."""

from __future__ import annotations

import logging
import socket
import time
import uuid
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from ..io.sinks import Sink
from ..types import Alarm, Detection, FrameResult
from .geo import GeoRef

__all__ = ["AlarmSink", "evidence_image", "gcs_sink"]

log = logging.getLogger(__name__)


def evidence_image(image: np.ndarray, detections: tuple[Detection, ...],
                   max_width: int = 640) -> tuple[np.ndarray, tuple[Detection, ...]]:
    """The frame scaled to at most ``max_width`` pixels wide, and the detections' boxes scaled
    with it (so the dashboard draws them on the evidence image)."""
    h, w = image.shape[:2]
    if w <= max_width:
        return image, detections
    s = max_width / w
    small = cv2.resize(image, (max_width, max(1, round(h * s))), interpolation=cv2.INTER_AREA)
    out = []
    for d in detections:
        x, y, bw, bh = d.bbox
        out.append(Detection(d.kind, d.track_id, (int(x * s), int(y * s), max(1, round(bw * s)),
                                                   max(1, round(bh * s))),
                             max(1, round(d.area * s * s)), d.score,
                             (d.centroid[0] * s, d.centroid[1] * s), dict(d.features),
                             d.position, d.position_sigma))
    return small, tuple(out)


class AlarmSink(Sink):
    """Send an alarm for each track the first time it is seen in an alarmed frame.

    With ``georef`` (the mission's WGS84 origin) local ``(east, north)`` positions are sent as
    WGS84 lon/lat (``geo=True``); a detection without a position gives an alarm whose
    ``position`` is ``None`` (the station lists it as "no position").

    ``send`` is any alarm sink callable (a :class:`~.client.GcsClient`, a MAVLink emitter…).
    A frame's ``alarm`` flag says some track met the alarm logic; the tracks of that frame with at
    least ``min_area`` pixels are the alarmed ones.
    """

    def __init__(self, send: Callable[[Alarm], object], uav_id: str | None = None,
                 min_area: int = 0, on_close: Callable[[], None] | None = None,
                 georef: GeoRef | None = None):
        self.send = send
        self.georef = georef
        self.uav_id = uav_id or socket.gethostname().replace(" ", "-")[:64] or "uav"
        self.run = uuid.uuid4().hex[:8]
        self.min_area = min_area
        self.sent: set[int] = set()
        self.on_close = on_close

    def write(self, result: FrameResult) -> None:
        if not result.alarm:
            return
        new = [d for d in result.detections
               if d.track_id not in self.sent and d.area >= self.min_area]
        for d in new:
            img, (det,) = evidence_image(result.frame.image, (d,))
            pos, geo = d.position, False
            if pos is not None and self.georef is not None:  # local metres → WGS84 lon/lat
                pos, geo = self.georef.to_lonlat(float(pos[0]), float(pos[1])), True
            alarm = Alarm(
                alarm_id=f"{self.uav_id}-{self.run}-T{d.track_id}", uav_id=self.uav_id,
                t=time.time(), kind=d.kind, state="candidate", track_id=d.track_id,
                position=pos, position_sigma=d.position_sigma, geo=geo, detections=(det,),
                evidence=(img,),
                message=f"{result.frame.source} frame {result.frame.index} "
                        f"(t={result.frame.t:.2f} s)")
            self.send(alarm)
            self.sent.add(d.track_id)
            log.info("alarm %s queued", alarm.alarm_id)

    def close(self) -> None:
        if self.on_close is not None:
            self.on_close()
            self.on_close = None


def gcs_sink(url: str, token: str, outbox: Path, uav_id: str | None = None,
             min_area: int = 0, flush_timeout: float = 15.0,
             georef: GeoRef | None = None) -> AlarmSink:
    """An :class:`AlarmSink` posting through a durable outbox at ``outbox``."""
    from .client import GcsClient

    client = GcsClient(url, token, outbox)

    def close() -> None:
        ok = client.flush(flush_timeout)
        left = client.pending()
        client.close()
        if not ok:
            log.warning("%d alarms not yet acknowledged by %s; they stay queued in %s and are "
                        "sent on the next run", left, url, outbox)

    return AlarmSink(client, uav_id, min_area, on_close=close, georef=georef)
