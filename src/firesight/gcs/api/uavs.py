"""UAV telemetry: positions (``uav`` token bound to its vehicle) and the tracks for the map."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from ..schemas import PositionsIn, Problem
from .deps import AlarmId, Reader, Uav, check_uav_binding, store_of

router = APIRouter(prefix="/api/v1")


@router.post("/uavs/{uav_id}/positions", tags=["upload"],
             responses={401: {"model": Problem}, 403: {"model": Problem},
                        422: {"model": Problem}, 503: {"model": Problem}})
def post_positions(uav_id: AlarmId, body: PositionsIn, request: Request,
                   who: Uav) -> dict[str, int]:
    """UAV telemetry for the map view (a ``uav`` token only for its own vehicle)."""
    check_uav_binding(who, uav_id)
    pts = [(p[0], p[1], p[2], p[3] if len(p) > 3 else None) for p in body.points]
    return {"stored": store_of(request).record_uav_positions(uav_id, pts, body.geo)}


@router.get("/tracks", tags=["read"])
def tracks(request: Request, _r: Reader) -> dict[str, Any]:
    """UAV tracks ``{uav: [[t, x, y, alt, geo], …]}`` and the local origin if set."""
    g = request.app.state.settings.georef
    return {"tracks": store_of(request).uav_tracks(),
            "origin": None if g is None else {"lat": g.lat0, "lon": g.lon0}}
