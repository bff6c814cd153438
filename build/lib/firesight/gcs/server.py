"""The ground station's HTTP API (FastAPI; OpenAPI schema at ``/openapi.json``), its live event
stream (server-sent events at ``/api/v1/events``) and the dashboard (``/``, files in ``web/``).

Security model
--------------
- Every write needs a bearer token (``Authorization: Bearer fs_…``) created with
  ``firesight gcs token create NAME --role ROLE``; only the token's SHA-256 is stored.
- Roles: ``viewer`` (read) < ``uav`` (+ upload alarms, images, positions) < ``operator``
  (+ confirm/dismiss) < ``admin``. A missing or unknown token gets 401, a weaker role 403.
- Reads are public by default (the server listens on 127.0.0.1 unless told otherwise); with
  ``read_access="token"`` (``--private``) they need a viewer token too, sent as a header or, for
  ``<img>`` and ``EventSource`` which cannot set headers, as ``?access_token=``.
- Every id is validated against a strict pattern before it reaches SQL (always parametrised) or the
  file system; images are stored under their own SHA-256, never under a client-chosen name.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import logging
import threading
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from fastapi import Depends, FastAPI, HTTPException, Query, Request
from fastapi import Path as PathParam
from fastapi.responses import FileResponse, JSONResponse, Response, StreamingResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field, field_validator
from sqlalchemy.exc import OperationalError

from .. import __version__
from ..errors import FiresightError, InputError
from .geo import GeoRef
from .store import (
    AlarmUpload,
    Conflict,
    NotFound,
    Store,
    StoreError,
    StoreFull,
    TokenInfo,
)

__all__ = ["ServerSettings", "create_app", "serve", "EventHub"]

log = logging.getLogger(__name__)

WEB_DIR = Path(__file__).with_name("web")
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
            _no_nul(u)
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


@dataclass
class ServerSettings:
    """How ``firesight gcs serve`` runs."""

    db: str = "firesight-gcs.db"
    host: str = "127.0.0.1"
    port: int = 8600
    read_access: Literal["public", "token"] = "public"
    image_dir: str | None = None
    max_image_bytes: int = 8 * 1024 * 1024
    mavlink: list[str] = field(default_factory=list)
    georef: GeoRef | None = None
    notify_urls: list[str] = field(default_factory=list)
    notify_interval_s: float = 300.0
    station: str = "firesight-gcs"


class EventHub:
    """Fan-out of store events to server-sent-event clients (thread-safe publish)."""

    def __init__(self, max_queue: int = 1000):
        self._clients: set[tuple[asyncio.AbstractEventLoop, asyncio.Queue[Any]]] = set()
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self.max_queue = max_queue
        self.closed = False

    def publish(self, ev: dict[str, Any]) -> None:
        ev = {**ev, "id": next(self._ids), "server_time": time.time()}
        with self._lock:
            clients = list(self._clients)
        for loop, q in clients:
            with contextlib.suppress(RuntimeError):  # loop closed
                loop.call_soon_threadsafe(self._put, q, ev)

    @staticmethod
    def _put(q: asyncio.Queue[Any], ev: Any) -> None:
        if q.full():  # a stalled client loses old events; it refetches on "resync"
            with contextlib.suppress(asyncio.QueueEmpty):
                while True:
                    q.get_nowait()
            ev = {"type": "resync"}
        q.put_nowait(ev)

    @contextlib.contextmanager
    def subscribe(self) -> Any:
        q: asyncio.Queue[Any] = asyncio.Queue(self.max_queue)
        key = (asyncio.get_running_loop(), q)
        with self._lock:
            self._clients.add(key)
        try:
            yield q
        finally:
            with self._lock:
                self._clients.discard(key)

    def close(self) -> None:
        self.closed = True
        with self._lock:
            clients = list(self._clients)
        for loop, q in clients:
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(self._put, q, None)

    @property
    def n_clients(self) -> int:
        return len(self._clients)


class BodyLimit:
    """ASGI middleware: request bodies other than image uploads are capped at ``limit`` bytes
    (413), whether the length is declared or the body is streamed in chunks."""

    def __init__(self, app: Any, limit: int = 1024 * 1024, exempt: str = "/api/v1/images/"):
        self.app, self.limit, self.exempt = app, limit, exempt

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http" or scope["path"].startswith(self.exempt):
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        declared = headers.get(b"content-length")
        if declared is not None:
            if not declared.isdigit() or int(declared) > self.limit:
                return await _too_large(send, self.limit)
            return await self.app(scope, receive, send)
        if headers.get(b"transfer-encoding") is None:
            return await self.app(scope, receive, send)
        messages, size = [], 0
        while True:  # chunked: buffer up to the limit, then replay
            msg = await receive()
            messages.append(msg)
            if msg["type"] != "http.request":
                break
            size += len(msg.get("body", b""))
            if size > self.limit:
                return await _too_large(send, self.limit)
            if not msg.get("more_body", False):
                break

        async def replay() -> Any:
            return messages.pop(0) if messages else await receive()

        return await self.app(scope, replay, send)


async def _too_large(send: Any, limit: int) -> None:
    body = json.dumps({"detail": f"request body larger than {limit} bytes"}).encode()
    await send({"type": "http.response.start", "status": 413,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})


def _bearer(request: Request) -> str | None:
    h = request.headers.get("authorization", "")
    if h[:7].lower() == "bearer ":
        return h[7:].strip()
    return None


def _authorise(request: Request, role: str, allow_query: bool = False) -> TokenInfo:
    """The token's owner if it may act as ``role``; 401 (missing/unknown) or 403 otherwise."""
    store: Store = request.app.state.store
    token = _bearer(request)
    if token is None and allow_query:
        token = request.query_params.get("access_token")
    info = store.check_token(token)
    if info is None:
        raise HTTPException(401, "missing or invalid token", {"WWW-Authenticate": "Bearer"})
    if not info.allows(role):
        raise HTTPException(403, f"token {info.name!r} ({info.role}) may not do this; "
                            f"needs {role}")
    return info


def need_uav(request: Request) -> TokenInfo:
    return _authorise(request, "uav")


def need_operator(request: Request) -> TokenInfo:
    return _authorise(request, "operator")


def can_read(request: Request) -> TokenInfo | None:
    if request.app.state.settings.read_access == "public":
        return None
    return _authorise(request, "viewer", allow_query=True)


Uav = Annotated[TokenInfo, Depends(need_uav)]
Operator = Annotated[TokenInfo, Depends(need_operator)]
Reader = Annotated[TokenInfo | None, Depends(can_read)]
AlarmId = Annotated[str, PathParam(pattern=ID_PATTERN, max_length=128)]
Sha = Annotated[str, PathParam(pattern=SHA_PATTERN)]


def create_app(store: Store, settings: ServerSettings | None = None) -> FastAPI:
    """The FastAPI application serving ``store`` (see the module docstring for security)."""
    settings = settings or ServerSettings()
    hub = EventHub()
    store.subscribe(hub.publish)
    workers: list[Any] = []

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if settings.notify_urls:
            from .notify import Notifier

            notifier = Notifier(settings.notify_urls, store, georef=settings.georef,
                                min_interval_s=settings.notify_interval_s)
            notifier.start()
            workers.append(notifier)
        for url in settings.mavlink:
            from .mavlink import MavlinkIngest

            ing = MavlinkIngest(url, store, georef=settings.georef)
            ing.start()
            workers.append(ing)
        yield
        hub.close()
        for w in workers:
            w.stop()

    app = FastAPI(
        title="firesight ground station", version=__version__, lifespan=lifespan,
        docs_url=None, redoc_url=None,  # Swagger UI needs a CDN; the schema is at /openapi.json
        description="Alarms from fire-detecting UAVs: upload (token), browse, confirm/dismiss, "
        "live events, exports (GeoJSON, CAP 1.2, FIRMS-style CSV).",
    )
    app.state.store = store
    app.state.hub = hub
    app.state.settings = settings
    app.state.workers = workers

    # --- errors ----------------------------------------------------------------------------
    def _detail(status: int):  # noqa: ANN202 - a FastAPI exception handler
        async def handler(_r: Request, exc: Exception) -> JSONResponse:
            return JSONResponse({"detail": str(exc)}, status_code=status)

        return handler

    for exc_type, status in ((InputError, 422), (NotFound, 404), (Conflict, 409),
                             (StoreFull, 507)):
        app.add_exception_handler(exc_type, _detail(status))

    @app.exception_handler(OperationalError)
    async def _db(_r: Request, exc: OperationalError) -> JSONResponse:
        log.error("database unavailable: %s", exc)
        return JSONResponse({"detail": "database unavailable, retry"}, status_code=503,
                            headers={"Retry-After": "1"})

    @app.exception_handler(StoreError)
    async def _se(_r: Request, exc: StoreError) -> JSONResponse:
        log.error("store error: %s", exc)
        return JSONResponse({"detail": str(exc)}, status_code=503, headers={"Retry-After": "1"})

    @app.exception_handler(FiresightError)
    async def _fe(_r: Request, exc: FiresightError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=422)

    def _auth(request: Request, role: str, allow_query: bool = False) -> TokenInfo:
        return _authorise(request, role, allow_query)

    errs: dict[int | str, dict[str, Any]] = {
        401: {"model": Problem}, 403: {"model": Problem}, 422: {"model": Problem}}

    # --- routes ----------------------------------------------------------------------------
    @app.get("/api/v1/health", tags=["meta"])
    def health() -> dict[str, Any]:
        """Liveness, schema version and counts."""
        return {"ok": True, "version": __version__, "schema": store.schema_version(),
                "alarms": store.count_alarms(), "read_access": settings.read_access,
                "sse_clients": hub.n_clients}

    @app.get("/api/v1/whoami", tags=["meta"], responses=errs)
    def whoami(request: Request) -> dict[str, Any]:
        """The name and role of the presented token."""
        info = _auth(request, "viewer", allow_query=False)
        return {"name": info.name, "role": info.role}

    @app.put("/api/v1/images/{sha256}", tags=["upload"], response_model=ImageAck,
             responses={**errs, 413: {"model": Problem}, 507: {"model": Problem}},
             openapi_extra={"requestBody": {"required": True, "content": {
                 "image/jpeg": {"schema": {"type": "string", "format": "binary"}},
                 "image/png": {"schema": {"type": "string", "format": "binary"}}}}})
    async def put_image(sha256: Sha, request: Request, who: Uav) -> Any:
        """Upload one evidence image under its SHA-256 (idempotent; checked to be an image)."""
        limit = store.max_image_bytes
        declared = request.headers.get("content-length")
        if declared is not None and declared.isdigit() and int(declared) > limit:
            return JSONResponse({"detail": f"image larger than {limit} bytes"}, status_code=413)
        buf = bytearray()
        async for chunk in request.stream():
            buf += chunk
            if len(buf) > limit:
                return JSONResponse({"detail": f"image larger than {limit} bytes"},
                                    status_code=413)
        sha, info, created = await asyncio.to_thread(store.put_image, bytes(buf), sha256)
        return JSONResponse(ImageAck(sha256=sha, mime=info.mime, width=info.width,
                                     height=info.height, created=created).model_dump(),
                            status_code=201 if created else 200)

    @app.get("/api/v1/images/{sha256}", tags=["read"], response_class=FileResponse,
             responses={404: {"model": Problem}})
    def get_image(sha256: Sha, _r: Reader, thumb: Annotated[bool, Query()] = False) -> Any:
        """An evidence image (``?thumb=true`` for a 160-pixel-wide JPEG)."""
        info = store.image_info(sha256)
        path = store.image_path(sha256)
        if info is None or not path.is_file():
            raise NotFound("no such image")
        headers = {"Cache-Control": "public, max-age=31536000, immutable",
                   "X-Content-Type-Options": "nosniff"}
        if thumb:
            from .images import thumbnail

            return Response(thumbnail(path.read_bytes()), media_type="image/jpeg",
                            headers=headers)
        return FileResponse(path, media_type=info["mime"], headers=headers)

    @app.post("/api/v1/alarms", tags=["upload"], response_model=AlarmAck,
              responses={**errs, 404: {"model": Problem}, 409: {"model": Problem}},
              status_code=201)
    def post_alarm(alarm: AlarmIn, who: Uav) -> Any:
        """Upload (or re-upload) an alarm; idempotent by ``alarm_id``. Images go first."""
        created, changed = store.upsert_alarm(alarm.to_upload())
        return JSONResponse(AlarmAck(alarm_id=alarm.alarm_id, created=created,
                                     changed=changed).model_dump(),
                            status_code=201 if created else 200)

    @app.get("/api/v1/alarms", tags=["read"])
    def list_alarms(
        _r: Reader,
        status: Literal["new", "confirmed", "dismissed"] | None = None,
        limit: Annotated[int, Query(ge=1, le=1000)] = 200,
        offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
        since: Annotated[float | None, Query(ge=0, le=1e11)] = None,
        uav_id: Annotated[str | None, Query(pattern=ID_PATTERN)] = None,
    ) -> dict[str, Any]:
        """Alarms, most recently updated first (``since`` = updated after this UNIX time)."""
        items = store.list_alarms(status, limit, offset, since, uav_id)
        return {"alarms": items, "total": store.count_alarms(status)}

    @app.get("/api/v1/alarms/{alarm_id}", tags=["read"], responses={404: {"model": Problem}})
    def get_alarm(alarm_id: AlarmId, _r: Reader) -> dict[str, Any]:
        """One alarm with images, detections, track history and status changes."""
        a = store.get_alarm(alarm_id)
        if a is None:
            raise NotFound(f"no alarm {alarm_id!r}")
        return a

    @app.post("/api/v1/alarms/{alarm_id}/status", tags=["operate"],
              responses={**errs, 404: {"model": Problem}})
    def set_status(alarm_id: AlarmId, body: StatusIn, who: Operator) -> dict[str, Any]:
        """Operator decision (confirmed/dismissed, or back to new); records who and when."""
        return store.set_status(alarm_id, body.status, who.name, body.note)

    @app.post("/api/v1/uavs/{uav_id}/positions", tags=["upload"], responses=errs)
    def post_positions(uav_id: AlarmId, body: PositionsIn, who: Uav) -> dict[str, int]:
        """UAV telemetry for the map view."""
        pts = [(p[0], p[1], p[2], p[3] if len(p) > 3 else None) for p in body.points]
        return {"stored": store.record_uav_positions(uav_id, pts, body.geo)}

    @app.get("/api/v1/tracks", tags=["read"])
    def tracks(_r: Reader) -> dict[str, Any]:
        """UAV tracks ``{uav: [[t, x, y, alt, geo], …]}`` and the local origin if set."""
        g = settings.georef
        return {"tracks": store.uav_tracks(),
                "origin": None if g is None else {"lat": g.lat0, "lon": g.lon0}}

    @app.get("/api/v1/events", tags=["read"], response_class=StreamingResponse)
    async def events(request: Request, _r: Reader) -> StreamingResponse:
        """Server-sent events: ``alarm`` (created/updated), ``status``, ``track``, ``resync``."""

        async def gen() -> AsyncIterator[bytes]:
            with hub.subscribe() as q:
                yield b"retry: 2000\nevent: hello\ndata: {}\n\n"
                while not hub.closed:
                    try:
                        ev = await asyncio.wait_for(q.get(), timeout=10.0)
                    except TimeoutError:
                        if await request.is_disconnected():
                            return
                        yield b": keep-alive\n\n"
                        continue
                    if ev is None:
                        return
                    yield (f"id: {ev.get('id', '')}\nevent: {ev['type']}\n"
                           f"data: {json.dumps(ev)}\n\n").encode()

        return StreamingResponse(gen(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

    @app.get("/api/v1/exports/fires.geojson", tags=["exports"])
    def export_geojson(_r: Reader) -> Response:
        """GeoJSON FeatureCollection (RFC 7946) of every alarm's fire position."""
        from .exports import geojson

        fc = geojson(store.list_alarms(limit=100_000), settings.georef)
        return Response(json.dumps(fc), media_type="application/geo+json")

    @app.get("/api/v1/exports/fires.csv", tags=["exports"])
    def export_csv(_r: Reader) -> Response:
        """CSV with FIRMS-style columns (latitude, longitude, acq_date, acq_time, confidence…)."""
        from .exports import firms_csv

        return Response(firms_csv(store.list_alarms(limit=100_000), settings.georef),
                        media_type="text/csv")

    @app.get("/api/v1/exports/cap/{alarm_id}.xml", tags=["exports"],
             responses={404: {"model": Problem}, 409: {"model": Problem}})
    def export_cap(alarm_id: AlarmId, _r: Reader) -> Response:
        """CAP 1.2 alert of one operator-confirmed fire."""
        from .exports import cap_alert

        a = store.get_alarm(alarm_id)
        if a is None:
            raise NotFound(f"no alarm {alarm_id!r}")
        if a["status"] != "confirmed":
            raise Conflict("CAP alerts are issued for operator-confirmed fires only")
        return Response(cap_alert(a, settings.georef, sender=settings.station),
                        media_type="application/cap+xml")

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(WEB_DIR / "index.html", headers={
            "Cache-Control": "no-cache", "X-Content-Type-Options": "nosniff",
            "Content-Security-Policy": "default-src 'self'; img-src 'self' data:; "
            "object-src 'none'; base-uri 'none'; frame-ancestors 'none'"})

    app.mount("/static", StaticFiles(directory=WEB_DIR), name="static")
    app.add_middleware(BodyLimit)
    return app


def serve(settings: ServerSettings) -> None:
    """Run the ground station until interrupted (uvicorn, one process)."""
    import uvicorn

    store = Store(settings.db, settings.image_dir, max_image_bytes=settings.max_image_bytes)
    app = create_app(store, settings)
    log.warning("firesight ground station on http://%s:%d/ (db %s, images %s, reads %s)",
                settings.host, settings.port, store.url, store.image_dir, settings.read_access)
    try:
        uvicorn.run(app, host=settings.host, port=settings.port, log_level="warning",
                    timeout_graceful_shutdown=2, access_log=False)
    finally:
        store.close()
