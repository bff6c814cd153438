"""Exports: GeoJSON, FIRMS-style CSV, CAP 1.2."""

from __future__ import annotations

import json

from fastapi import APIRouter, Request
from fastapi.responses import Response

from ..schemas import Problem
from ..store import Conflict, NotFound
from .deps import AlarmId, Reader, store_of

router = APIRouter(prefix="/api/v1/exports", tags=["exports"])


@router.get("/fires.geojson")
def export_geojson(request: Request, _r: Reader) -> Response:
    """GeoJSON FeatureCollection (RFC 7946) of every alarm's fire position."""
    from ..exports import geojson

    fc = geojson(store_of(request).list_alarms(limit=100_000), request.app.state.settings.georef)
    return Response(json.dumps(fc), media_type="application/geo+json")


@router.get("/fires.csv")
def export_csv(request: Request, _r: Reader) -> Response:
    """CSV with FIRMS-style columns (latitude, longitude, acq_date, acq_time, confidence…)."""
    from ..exports import firms_csv

    return Response(firms_csv(store_of(request).list_alarms(limit=100_000),
                              request.app.state.settings.georef), media_type="text/csv")


@router.get("/cap/{alarm_id}.xml", responses={404: {"model": Problem}, 409: {"model": Problem}})
def export_cap(alarm_id: AlarmId, request: Request, _r: Reader) -> Response:
    """CAP 1.2 alert of one operator-confirmed fire."""
    from ..exports import cap_alert

    a = store_of(request).get_alarm(alarm_id)
    if a is None:
        raise NotFound(f"no alarm {alarm_id!r}")
    if a["status"] != "confirmed":
        raise Conflict("CAP alerts are issued for operator-confirmed fires only")
    s = request.app.state.settings
    return Response(cap_alert(a, s.georef, sender=s.station), media_type="application/cap+xml")


@router.get("/cap/incidents/{incident_id}.xml",
            responses={404: {"model": Problem}, 409: {"model": Problem}})
def export_incident_cap(incident_id: AlarmId, request: Request, _r: Reader) -> Response:
    """CAP 1.2 alert of one operator-confirmed incident (its best position as the circle)."""
    from ..exports import cap_alert, incident_as_alarm

    inc = store_of(request).get_incident(incident_id, with_alarms=False)
    if inc is None:
        raise NotFound(f"no incident {incident_id!r}")
    if inc["status"] != "confirmed":
        raise Conflict("CAP alerts are issued for operator-confirmed incidents only")
    s = request.app.state.settings
    return Response(cap_alert(incident_as_alarm(inc), s.georef, sender=s.station),
                    media_type="application/cap+xml")


@router.get("/incidents.geojson")
def export_incidents_geojson(request: Request, _r: Reader) -> Response:
    """GeoJSON FeatureCollection (RFC 7946) of every incident's best position."""
    from ..exports import geojson, incident_as_alarm

    incs = store_of(request).list_incidents(limit=100_000)
    fc = geojson([incident_as_alarm(i) for i in incs], request.app.state.settings.georef)
    return Response(json.dumps(fc), media_type="application/geo+json")
