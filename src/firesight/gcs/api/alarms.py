"""Alarms: upload (``uav`` token bound to its vehicle), paged list, one alarm, operator status."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import JSONResponse

from ..schemas import ID_PATTERN, AlarmAck, AlarmIn, AlarmPage, Problem, StatusIn
from ..store import NotFound
from .deps import AlarmId, Operator, Reader, Uav, check_uav_binding, page, store_of

router = APIRouter(prefix="/api/v1/alarms")
_ERRS: dict[int | str, dict[str, Any]] = {
    401: {"model": Problem}, 403: {"model": Problem}, 422: {"model": Problem},
    503: {"model": Problem}}


@router.post("", tags=["upload"], response_model=AlarmAck, status_code=201,
             responses={**_ERRS, 404: {"model": Problem}, 409: {"model": Problem}})
async def post_alarm(alarm: AlarmIn, request: Request, who: Uav) -> Any:
    """Upload (or re-upload) an alarm; idempotent by ``alarm_id``. Images go first. A ``uav``
    token posts only as its own ``uav_id`` with ids ``<uav_id>-…`` (403 otherwise). The 2xx is
    sent only after the alarm is committed; a store that cannot write answers 503.

    ``async``: the write is handed to the store's group-commit writer and awaited on the event
    loop (:meth:`~firesight.gcs.store.Store.upsert_alarm_async`), no worker thread per upload."""
    check_uav_binding(who, alarm.uav_id, alarm.alarm_id)
    created, changed = await store_of(request).upsert_alarm_async(alarm.to_upload())
    return JSONResponse(AlarmAck(alarm_id=alarm.alarm_id, created=created,
                                 changed=changed).model_dump(),
                        status_code=201 if created else 200)


@router.get("", tags=["read"], response_model=AlarmPage)
def list_alarms(
    request: Request,
    _r: Reader,
    status: Literal["new", "confirmed", "dismissed"] | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
    since: Annotated[float | None, Query(ge=0, le=1e11)] = None,
    uav_id: Annotated[str | None, Query(pattern=ID_PATTERN)] = None,
) -> dict[str, Any]:
    """Alarms, most recently updated first (``since`` = updated after this UNIX time), one page
    of ``limit`` from ``offset``; ``next_offset`` is the next page's offset or ``null``."""
    store = store_of(request)
    items = store.list_alarms(status, limit, offset, since, uav_id)
    total = store.count_alarms(status)
    return page("alarms", items, total, offset, limit)


@router.get("/{alarm_id}", tags=["read"], responses={404: {"model": Problem}})
def get_alarm(alarm_id: AlarmId, request: Request, _r: Reader) -> dict[str, Any]:
    """One alarm with images, detections, track history and status changes."""
    a = store_of(request).get_alarm(alarm_id)
    if a is None:
        raise NotFound(f"no alarm {alarm_id!r}")
    return a


@router.post("/{alarm_id}/status", tags=["operate"],
             responses={**_ERRS, 404: {"model": Problem}})
def set_status(alarm_id: AlarmId, body: StatusIn, request: Request,
               who: Operator) -> dict[str, Any]:
    """Operator decision (confirmed/dismissed, or back to new); records who and when."""
    return store_of(request).set_status(alarm_id, body.status, who.name, body.note)
