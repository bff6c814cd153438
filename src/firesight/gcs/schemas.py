"""Request and response schemas of the ground station's HTTP API (pydantic; they make the
OpenAPI schema at ``/openapi.json``). Every number is finite and bounded, every id matches a
strict pattern, free text has no NUL, evidence links are ``http``/``https``/relative only."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from ..errors import InputError
from .store import AlarmUpload, valid_evidence_url

__all__ = ["ID_PATTERN", "SHA_PATTERN", "DetectionIn", "AlarmIn", "AlarmAck", "ImageAck",
           "StatusIn", "PositionsIn", "Problem", "AlarmPage", "IncidentStatusIn"]

ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._:-]{0,127}$"
SHA_PATTERN = r"^[0-9a-f]{64}$"

Finite = Annotated[float, Field(allow_inf_nan=False, ge=-1e9, le=1e9)]
Coord = Annotated[float, Field(allow_inf_nan=False, ge=-1e8, le=1e8)]
Int64 = Annotated[int, Field(ge=-(2**62), le=2**62)]


def _no_nul(v: str) -> str:
    if "\x00" in v:
        raise ValueError("NUL characters are not allowed")
    return v


class DetectionIn(BaseModel):
    """One detection supporting an alarm; ``bbox`` in pixels of evidence image ``image_index``."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["fire", "smoke"] = "fire"
    track_id: Int64 = 0
    bbox: Annotated[list[Annotated[int, Field(ge=0, le=100_000)]],
                    Field(min_length=4, max_length=4)]
    area: Annotated[int, Field(ge=1, le=10**10)]
    score: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] | None = None
    centroid: Annotated[list[Finite], Field(min_length=2, max_length=2)] | None = None
    features: Annotated[dict[Annotated[str, Field(max_length=64)], Finite],
                        Field(max_length=32)] = {}
    position: Annotated[list[Coord], Field(min_length=2, max_length=2)] | None = None
    position_sigma: Annotated[float, Field(ge=0, le=1e7, allow_inf_nan=False)] | None = None
    image_index: Annotated[int, Field(ge=0, le=15)] = 0

    @field_validator("features")
    @classmethod
    def _keys(cls, v: dict[str, float]) -> dict[str, float]:
        for k in v:
            _no_nul(k)
        return v


class AlarmIn(BaseModel):
    """An alarm uploaded by a UAV (the wire form of :class:`firesight.types.Alarm`)."""

    model_config = ConfigDict(extra="forbid")
    alarm_id: Annotated[str, Field(pattern=ID_PATTERN)]
    uav_id: Annotated[str, Field(pattern=ID_PATTERN)]
    t: Annotated[float, Field(ge=0, le=1e11, allow_inf_nan=False)]
    kind: Literal["fire", "smoke"] = "fire"
    state: Literal["candidate", "confirmed"] = "candidate"
    track_id: Int64 | None = None
    position: Annotated[list[Coord], Field(min_length=2, max_length=2)] | None = None
    position_sigma: Annotated[float, Field(ge=0, le=1e7, allow_inf_nan=False)] | None = None
    geo: bool = False
    detections: Annotated[list[DetectionIn], Field(max_length=64)] = []
    images: Annotated[list[Annotated[str, Field(pattern=SHA_PATTERN)]], Field(max_length=16)] = []
    message: Annotated[str, Field(max_length=500)] = ""
    uav_position: Annotated[list[Coord], Field(min_length=2, max_length=3)] | None = None
    evidence_urls: Annotated[list[Annotated[str, Field(max_length=300)]],
                             Field(max_length=8)] = []

    @field_validator("message")
    @classmethod
    def _msg(cls, v: str) -> str:
        return _no_nul(v)

    @field_validator("evidence_urls")
    @classmethod
    def _urls(cls, v: list[str]) -> list[str]:
        for u in v:
            try:
                valid_evidence_url(u)
            except InputError as exc:
                raise ValueError(exc.problem) from None
        return v

    def to_upload(self) -> AlarmUpload:
        if self.geo and self.position is not None:
            lon, lat = self.position
            if not (-180 <= lon <= 180 and -90 <= lat <= 90):
                raise InputError("position", "geo position must be [lon, lat] in degrees")
        up = None
        if self.uav_position is not None:
            p = list(self.uav_position) + [None] * (3 - len(self.uav_position))
            up = (p[0], p[1], p[2])
        return AlarmUpload(
            alarm_id=self.alarm_id, uav_id=self.uav_id, t=self.t, kind=self.kind,
            uav_state=self.state, track_id=self.track_id,
            position=tuple(self.position) if self.position else None,  # type: ignore[arg-type]
            position_sigma=self.position_sigma, geo=self.geo,
            detections=[d.model_dump() for d in self.detections], images=list(self.images),
            message=self.message, uav_position=up, evidence_urls=list(self.evidence_urls))


class AlarmAck(BaseModel):
    """The server's acknowledgement of an upload: the alarm is durably stored."""

    alarm_id: str
    created: bool
    changed: bool


class ImageAck(BaseModel):
    sha256: str
    mime: str
    width: int
    height: int
    created: bool


class StatusIn(BaseModel):
    """An operator decision on an alarm."""

    model_config = ConfigDict(extra="forbid")
    status: Literal["new", "confirmed", "dismissed"]
    note: Annotated[str, Field(max_length=500)] = ""

    @field_validator("note")
    @classmethod
    def _note(cls, v: str) -> str:
        return _no_nul(v)


class PositionsIn(BaseModel):
    """UAV telemetry for the map: points ``[t, x, y]`` or ``[t, x, y, alt]``."""

    model_config = ConfigDict(extra="forbid")
    points: Annotated[list[Annotated[list[Coord], Field(min_length=3, max_length=4)]],
                      Field(max_length=1000)]
    geo: bool = False


class Problem(BaseModel):
    detail: str


class AlarmPage(BaseModel):
    """One page of the alarm list: ``next_offset`` is ``None`` on the last page."""

    alarms: list[dict[str, Any]]
    total: int
    offset: int
    limit: int
    next_offset: int | None


class IncidentStatusIn(BaseModel):
    """An operator decision on an incident."""

    model_config = ConfigDict(extra="forbid")
    status: Literal["open", "confirmed", "dismissed", "closed"]
    note: Annotated[str, Field(max_length=500)] = ""

    @field_validator("note")
    @classmethod
    def _note(cls, v: str) -> str:
        return _no_nul(v)
