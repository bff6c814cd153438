"""``/api/v1/health`` (proves a write works) and ``/api/v1/whoami``."""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from ... import __version__
from ..schemas import Problem
from ..store import StoreError
from .deps import authorise, store_of

router = APIRouter(prefix="/api/v1", tags=["meta"])


@router.get("/health", responses={503: {"model": Problem}})
async def health(request: Request) -> Any:
    """Liveness *and* writability: a database row and an image-folder file are written; 503
    (with the reason) when either fails, so a monitor sees a station that cannot store alarms."""
    store = store_of(request)
    settings = request.app.state.settings
    try:
        await asyncio.to_thread(store.check_writable, settings.station)
        counts = await asyncio.to_thread(store.count_alarms)
    except StoreError as exc:
        return JSONResponse({"ok": False, "detail": str(exc)}, status_code=503,
                            headers={"Retry-After": "5"})
    return {"ok": True, "version": __version__, "schema": store.schema_version(),
            "alarms": counts, "read_access": settings.read_access,
            "sse_clients": request.app.state.hub.n_clients,
            "events": request.app.state.hub.backend}


@router.get("/whoami", responses={401: {"model": Problem}})
def whoami(request: Request) -> dict[str, Any]:
    """The name, role and (for a ``uav`` token) vehicle of the presented token."""
    info = authorise(request, "viewer", allow_query=False)
    return {"name": info.name, "role": info.role, "uav_id": info.uav_id}
