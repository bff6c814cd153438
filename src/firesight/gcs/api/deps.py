"""Dependencies of the API routes: the store/settings of the app, bearer-token auth by role, the
failed-token rate limit, and the ``uav`` token's binding to one vehicle.

The auth dependencies are ``async``: a token checked in the last few seconds is answered from
the store's token cache (:class:`~firesight.gcs.tokens.TokenCache`) on the event loop, with no
database query and no worker-thread hop; any other token is looked up in a worker thread."""

from __future__ import annotations

import asyncio
import threading
import time
from collections import OrderedDict
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request
from fastapi import Path as PathParam

from ..schemas import ID_PATTERN, SHA_PATTERN
from ..store import Store, TokenInfo

__all__ = ["AuthLimiter", "authorise", "authorise_async", "need_uav", "need_operator",
           "can_read", "Uav", "Operator", "Reader", "AlarmId", "Sha", "store_of",
           "check_uav_binding"]


class AuthLimiter:
    """At most ``max_failures`` failed tokens per client address in ``window_s`` seconds; after
    that the address gets 429 (with ``Retry-After``) until its oldest failure ages out. Bounded
    memory: at most ``max_clients`` addresses are remembered (oldest forgotten first)."""

    def __init__(self, max_failures: int = 20, window_s: float = 60.0, max_clients: int = 10_000):
        self.max_failures, self.window_s, self.max_clients = max_failures, window_s, max_clients
        self._fails: OrderedDict[str, list[float]] = OrderedDict()
        self._lock = threading.Lock()

    def _recent(self, key: str, now: float) -> list[float]:
        ts = [t for t in self._fails.get(key, []) if now - t < self.window_s]
        if ts:
            self._fails[key] = ts
        else:
            self._fails.pop(key, None)
        return ts

    def retry_after(self, key: str, now: float | None = None) -> float:
        """Seconds until ``key`` may try again (0 when it may now)."""
        now = time.monotonic() if now is None else now
        with self._lock:
            ts = self._recent(key, now)
            if len(ts) < self.max_failures:
                return 0.0
            return max(0.0, self.window_s - (now - ts[-self.max_failures]))

    def failed(self, key: str, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        with self._lock:
            ts = self._recent(key, now)
            ts.append(now)
            self._fails[key] = ts[-self.max_failures:]
            self._fails.move_to_end(key)
            while len(self._fails) > self.max_clients:
                self._fails.popitem(last=False)


def store_of(request: Request) -> Store:
    return request.app.state.store  # type: ignore[no-any-return]


def page(key: str, items: list[Any], total: int, offset: int, limit: int) -> dict[str, Any]:
    """One page of a list endpoint: ``{key: items, total, offset, limit, next_offset}``;
    ``next_offset`` is the next page's offset, or None on the last page."""
    more = len(items) == limit and offset + limit < total
    return {key: items, "total": total, "offset": offset, "limit": limit,
            "next_offset": offset + limit if more else None}


def _bearer(request: Request) -> str | None:
    h = request.headers.get("authorization", "")
    if h[:7].lower() == "bearer ":
        return h[7:].strip()
    return None


def _presented(request: Request, allow_query: bool) -> tuple[str, str | None]:
    """The client's address (429 when it has too many failed tokens) and its token."""
    limiter: AuthLimiter = request.app.state.auth_limiter
    client = request.client.host if request.client else "?"
    wait = limiter.retry_after(client)
    if wait > 0:
        raise HTTPException(429, "too many failed tokens from this address; retry later",
                            {"Retry-After": str(max(1, round(wait)))})
    token = _bearer(request)
    if token is None and allow_query:
        token = request.query_params.get("access_token")
    return client, token


def _judge(request: Request, client: str, token: str | None, info: TokenInfo | None,
           role: str) -> TokenInfo:
    if info is None:
        if token:  # a wrong token, not a missing one, counts as a failure
            request.app.state.auth_limiter.failed(client)
        raise HTTPException(401, "missing or invalid token", {"WWW-Authenticate": "Bearer"})
    if not info.allows(role):
        raise HTTPException(403, f"token {info.name!r} ({info.role}) may not do this; "
                            f"needs {role}")
    return info


def authorise(request: Request, role: str, allow_query: bool = False) -> TokenInfo:
    """The token's owner if it may act as ``role``; 401 (missing/unknown), 403 (weaker role) or
    429 (too many failed tokens from this address). Blocking (may query the database)."""
    client, token = _presented(request, allow_query)
    return _judge(request, client, token, store_of(request).check_token(token), role)


async def authorise_async(request: Request, role: str, allow_query: bool = False) -> TokenInfo:
    """:func:`authorise` for the event loop: a cached token is answered here, another one is
    looked up in a worker thread."""
    client, token = _presented(request, allow_query)
    store = store_of(request)
    known, info = store.cached_token(token)
    if not known:
        info = await asyncio.to_thread(store.check_token, token)
    return _judge(request, client, token, info, role)


def check_uav_binding(who: TokenInfo, uav_id: str, alarm_id: str | None = None) -> None:
    """A ``uav`` token may post only as its own vehicle, and only alarm ids in that vehicle's
    namespace (``<uav_id>-…``), so it can neither overwrite nor pre-claim another UAV's alarm.
    Operator and admin tokens (ground-side relays, load tests) may post for any vehicle."""
    if who.role != "uav":
        return
    if who.uav_id is None or uav_id != who.uav_id:
        raise HTTPException(403, f"token {who.name!r} is bound to UAV {who.uav_id!r}; it may "
                            f"not post as {uav_id!r}")
    if alarm_id is not None and not alarm_id.startswith(f"{uav_id}-"):
        raise HTTPException(403, f"alarm ids of UAV {uav_id!r} must start with '{uav_id}-'")


async def need_uav(request: Request) -> TokenInfo:
    return await authorise_async(request, "uav")


async def need_operator(request: Request) -> TokenInfo:
    return await authorise_async(request, "operator")


async def can_read(request: Request) -> TokenInfo | None:
    if request.app.state.settings.read_access == "public":
        return None
    return await authorise_async(request, "viewer", allow_query=True)


Uav = Annotated[TokenInfo, Depends(need_uav)]
Operator = Annotated[TokenInfo, Depends(need_operator)]
Reader = Annotated[TokenInfo | None, Depends(can_read)]
AlarmId = Annotated[str, PathParam(pattern=ID_PATTERN, max_length=128)]
Sha = Annotated[str, PathParam(pattern=SHA_PATTERN)]

ERRS: dict[int | str, dict[str, Any]] = {}
