"""The ground station's HTTP API (FastAPI; OpenAPI schema at ``/openapi.json``), its live event
stream (server-sent events at ``/api/v1/events``) and the dashboard (``/``, files in ``web/``).

Routes live in :mod:`.api` (one router per resource), request/response schemas in
:mod:`.schemas`, the store in :mod:`.store`.

Security model
--------------
- Every write needs a bearer token (``Authorization: Bearer fs_…``) created with
  ``firesight gcs token create NAME --role ROLE``; only the token's SHA-256 is stored.
- Roles: ``viewer`` (read) < ``uav`` (+ upload alarms, images, positions) < ``operator``
  (+ confirm/dismiss) < ``admin``. A missing or unknown token gets 401, a weaker role 403.
  A ``uav`` token is bound to one ``uav_id``: it posts only as that vehicle, with alarm ids
  ``<uav_id>-…`` (403 otherwise), so it can neither overwrite nor pre-claim another UAV's alarm.
- More than ``auth_failures`` wrong tokens from one address within a minute: 429 until they age.
- Reads are public by default (the server listens on 127.0.0.1 unless told otherwise); with
  ``read_access="token"`` (``--private``) they need a viewer token too, sent as a header or, for
  ``<img>``, links and ``EventSource`` which cannot set headers, as ``?access_token=``.
- Only requests whose ``Host`` is in ``allowed_hosts`` are answered (DNS rebinding): by default
  ``localhost``, ``127.0.0.1``, ``::1`` and the listen address.
- Every response carries a Content-Security-Policy (scripts and styles from the station only,
  images also from the configured map tile server) and ``X-Content-Type-Options: nosniff``;
  evidence links are ``http``/``https``/relative only.
- Every id is validated against a strict pattern before it reaches SQL (always parametrised) or the
  file system; images are stored under their own SHA-256, never under a client-chosen name.
- A request the schema refuses (including NaN/Infinity in JSON) is a 422 with a JSON body; a
  store that cannot write is a 503 and nothing is acknowledged that was not committed.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import logging
import math
import threading
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal
from urllib.parse import urlsplit

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy.exc import SQLAlchemyError

from .. import __version__
from ..errors import ConfigError, FiresightError, InputError
from .api import alarms, events, exports, images, incidents, meta, uavs
from .api.deps import AuthLimiter
from .geo import GeoRef
from .store import Conflict, NotFound, Store, StoreError, StoreFull

__all__ = ["ServerSettings", "create_app", "serve", "EventHub", "content_security_policy"]

log = logging.getLogger(__name__)

WEB_DIR = Path(__file__).with_name("web")
DEFAULT_TILES = "https://tile.openstreetmap.org/{z}/{x}/{y}.png"
"""Default map tiles (OpenStreetMap; ``--tiles none`` for the offline layer only)."""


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
    mavlink_key: bytes | None = None
    """32-byte MAVLink 2 signing key: only messages signed with it are ingested."""
    mavlink_systems: list[int] = field(default_factory=list)
    """MAVLink system ids whose (signed) messages are ingested."""
    georef: GeoRef | None = None
    notify_urls: list[str] = field(default_factory=list)
    notify_interval_s: float = 300.0
    station: str = "firesight-gcs"
    allowed_hosts: list[str] | None = None
    """``Host`` names answered (``["*"]``: any); ``None``: loopback names + the listen host."""
    auth_failures: int = 20
    """Failed tokens per client address per minute before 429."""
    tiles: str = DEFAULT_TILES
    """Map tile URL template (``{z}/{x}/{y}``), or ``"none"`` for the offline layer only."""
    tiles_attribution: str = "© OpenStreetMap contributors"

    def hosts(self) -> list[str]:
        if self.allowed_hosts is not None:
            return [h.lower() for h in self.allowed_hosts]
        out = ["localhost", "127.0.0.1", "::1"]
        if self.host not in ("0.0.0.0", "::", ""):
            out.append(self.host.lower().strip("[]"))
        return out


def content_security_policy(settings: ServerSettings) -> str:
    """The CSP of every response: everything from the station itself, map tiles also from the
    tile server's origin, no inline scripts, no framing."""
    img = "'self' data:"
    if settings.tiles and settings.tiles != "none":
        u = urlsplit(settings.tiles)
        if u.scheme in ("http", "https") and u.netloc:
            host = u.netloc.replace("{s}", "*")
            img += f" {u.scheme}://{host}"
    return (f"default-src 'self'; img-src {img}; style-src 'self'; script-src 'self'; "
            "object-src 'none'; base-uri 'none'; frame-ancestors 'none'; form-action 'self'")


class EventHub:
    """Fan-out of store events to server-sent-event clients (thread-safe publish)."""

    def __init__(self, max_queue: int = 1000):
        self._clients: set[tuple[asyncio.AbstractEventLoop, asyncio.Queue[Any]]] = set()
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self.max_queue = max_queue
        self.closed = False
        self.backend = "memory"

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


class HostCheck:
    """ASGI middleware: 400 unless the ``Host`` header names an allowed host (DNS rebinding)."""

    def __init__(self, app: Any, hosts: list[str]):
        self.app, self.hosts = app, set(hosts)
        self.any = "*" in self.hosts

    @staticmethod
    def _name(host: str) -> str:
        host = host.strip().lower()
        if host.startswith("["):  # [::1]:8600
            return host[1:host.find("]")] if "]" in host else host
        return host.rsplit(":", 1)[0] if host.count(":") == 1 else host

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if self.any or scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        host = headers.get(b"host", b"").decode("latin-1")
        if self._name(host) in self.hosts:
            return await self.app(scope, receive, send)
        body = b'{"detail":"invalid Host header"}'
        await send({"type": "http.response.start", "status": 400,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})


class SecurityHeaders:
    """ASGI middleware: the CSP and ``nosniff`` on every response (HTML, static files, API)."""

    def __init__(self, app: Any, csp: str):
        self.app = app
        self.extra = [(b"content-security-policy", csp.encode()),
                      (b"x-content-type-options", b"nosniff"),
                      (b"referrer-policy", b"no-referrer"),
                      (b"x-frame-options", b"DENY")]

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def send_with(msg: Any) -> None:
            if msg["type"] == "http.response.start":
                names = {k.lower() for k, _ in msg.get("headers", [])}
                msg = {**msg, "headers": list(msg.get("headers", [])) +
                       [h for h in self.extra if h[0] not in names]}
            await send(msg)

        await self.app(scope, receive, send_with)


def _safe(v: Any) -> Any:
    """A JSON-serialisable copy of a validation error's value (NaN/Inf → their names)."""
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    if isinstance(v, dict):
        return {str(k): _safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_safe(x) for x in v]
    return str(v)


def validation_body(errors: Any) -> dict[str, Any]:
    """The 422 body of a refused request: each error's location, message and type, never the
    offending input (which may be NaN, huge or hostile)."""
    out = []
    for e in list(errors)[:50]:
        out.append({"loc": _safe(list(e.get("loc", ()))), "msg": str(e.get("msg", ""))[:300],
                    "type": str(e.get("type", ""))})
    return {"detail": out}


def create_app(store: Store, settings: ServerSettings | None = None) -> FastAPI:
    """The FastAPI application serving ``store`` (see the module docstring for security)."""
    settings = settings or ServerSettings()
    hub = EventHub()
    workers: list[Any] = []
    pg_listener = None
    if store.dialect == "postgresql":  # fan-out through the database (see .pgevents)
        from .pgevents import PgListener, PgNotifier

        store.subscribe(PgNotifier(store))
        pg_listener = PgListener(store.url, hub.publish)
        hub.backend = "postgresql"
    else:
        store.subscribe(hub.publish)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if pg_listener is not None:
            pg_listener.start()
            workers.append(pg_listener)
        if settings.notify_urls:
            from .notify import Notifier

            notifier = Notifier(settings.notify_urls, store, georef=settings.georef,
                                min_interval_s=settings.notify_interval_s)
            notifier.start()
            workers.append(notifier)
        for url in settings.mavlink:
            from .mavlink import MavlinkIngest

            ing = MavlinkIngest(url, store, georef=settings.georef, key=settings.mavlink_key,
                                systems=settings.mavlink_systems)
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
    app.state.auth_limiter = AuthLimiter(max_failures=settings.auth_failures)

    # --- errors ----------------------------------------------------------------------------
    def _detail(status: int):  # noqa: ANN202 - a FastAPI exception handler
        async def handler(_r: Request, exc: Exception) -> JSONResponse:
            return JSONResponse({"detail": str(exc)}, status_code=status)

        return handler

    for exc_type, status in ((InputError, 422), (NotFound, 404), (Conflict, 409)):
        app.add_exception_handler(exc_type, _detail(status))

    @app.exception_handler(RequestValidationError)
    async def _invalid(_r: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse(validation_body(exc.errors()), status_code=422)

    @app.exception_handler(StoreFull)
    async def _full(_r: Request, exc: StoreFull) -> JSONResponse:
        log.error("store full: %s", exc)
        return JSONResponse({"detail": str(exc)}, status_code=507, headers={"Retry-After": "30"})

    @app.exception_handler(SQLAlchemyError)
    async def _db(_r: Request, exc: SQLAlchemyError) -> JSONResponse:
        log.error("database unavailable: %s", str(exc).splitlines()[0] if str(exc) else exc)
        return JSONResponse({"detail": "database unavailable, retry"}, status_code=503,
                            headers={"Retry-After": "1"})

    @app.exception_handler(StoreError)
    async def _se(_r: Request, exc: StoreError) -> JSONResponse:
        log.error("store error: %s", exc)
        return JSONResponse({"detail": str(exc)}, status_code=503, headers={"Retry-After": "1"})

    @app.exception_handler(OSError)
    async def _os(_r: Request, exc: OSError) -> JSONResponse:
        log.error("I/O error: %s", exc)
        return JSONResponse({"detail": f"storage error: {exc.strerror or exc}"},
                            status_code=503, headers={"Retry-After": "1"})

    @app.exception_handler(FiresightError)
    async def _fe(_r: Request, exc: FiresightError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=422)

    # --- routes ----------------------------------------------------------------------------
    for r in (meta.router, images.router, alarms.router, incidents.router, uavs.router,
              events.router, exports.router):
        app.include_router(r)

    @app.get("/api/v1/config", tags=["meta"])
    def config() -> dict[str, Any]:
        """What the dashboard needs: map tiles (``null``: offline layer only), origin."""
        g = settings.georef
        return {"tiles": None if settings.tiles == "none" else settings.tiles,
                "tiles_attribution": settings.tiles_attribution,
                "origin": None if g is None else {"lat": g.lat0, "lon": g.lon0},
                "read_access": settings.read_access}

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(WEB_DIR / "index.html", headers={"Cache-Control": "no-cache"})

    app.mount("/static", StaticFiles(directory=WEB_DIR), name="static")
    app.add_middleware(BodyLimit)
    app.add_middleware(SecurityHeaders, csp=content_security_policy(settings))
    app.add_middleware(HostCheck, hosts=settings.hosts())
    return app


def _check_port(host: str, port: int) -> None:
    import socket

    fam = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(fam, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as exc:
            raise ConfigError("--host/--port", f"cannot listen on {host}:{port}: "
                              f"{exc.strerror}") from None


def serve(settings: ServerSettings) -> None:
    """Run the ground station until interrupted (uvicorn, one process). Start-up problems (store
    not openable, port taken, bad MAVLink settings) raise a one-line :class:`FiresightError`."""
    import uvicorn

    if settings.mavlink and (settings.mavlink_key is None or not settings.mavlink_systems):
        raise ConfigError("--mavlink", "needs --mavlink-key FILE (MAVLink 2 signing) and at "
                          "least one --mavlink-system ID: unsigned MAVLink is not ingested")
    _check_port(settings.host, settings.port)
    store = Store(settings.db, settings.image_dir, max_image_bytes=settings.max_image_bytes)
    app = create_app(store, settings)
    log.warning("firesight ground station on http://%s:%d/ (db %s, images %s, reads %s)",
                settings.host, settings.port, store.url, store.image_dir, settings.read_access)
    try:
        uvicorn.run(app, host=settings.host, port=settings.port, log_level="warning",
                    timeout_graceful_shutdown=2, access_log=False)
    finally:
        store.close()
