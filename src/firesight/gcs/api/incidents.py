"""Incidents: the alarms of one fire, the unit an operator confirms, dismisses or closes."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, Request

from ..schemas import IncidentStatusIn, Problem
from ..store import NotFound
from .deps import AlarmId, Operator, Reader, page, store_of

router = APIRouter(prefix="/api/v1/incidents")


@router.get("", tags=["read"])
def list_incidents(
    request: Request,
    _r: Reader,
    status: Literal["open", "confirmed", "dismissed", "closed"] | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> dict[str, Any]:
    """Incidents, most recently updated first, paged like the alarms."""
    store = store_of(request)
    items = store.list_incidents(status, limit, offset)
    total = store.count_incidents(status)
    return page("incidents", items, total, offset, limit)


@router.get("/{incident_id}", tags=["read"], responses={404: {"model": Problem}})
def get_incident(incident_id: AlarmId, request: Request, _r: Reader) -> dict[str, Any]:
    """One incident with its alarms (evidence, detections, tracks) and its history."""
    inc = store_of(request).get_incident(incident_id)
    if inc is None:
        raise NotFound(f"no incident {incident_id!r}")
    return inc


@router.post("/{incident_id}/status", tags=["operate"],
             responses={401: {"model": Problem}, 403: {"model": Problem},
                        404: {"model": Problem}, 422: {"model": Problem}})
def set_incident_status(incident_id: AlarmId, body: IncidentStatusIn, request: Request,
                        who: Operator) -> dict[str, Any]:
    """Operator decision: confirm / dismiss / close (or reopen); the incident's alarms follow."""
    return store_of(request).set_incident_status(incident_id, body.status, who.name, body.note)
