"""``/api/v1/events``: server-sent events from the app's event hub."""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator

from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse

from .deps import Reader

router = APIRouter(prefix="/api/v1")


@router.get("/events", tags=["read"], response_class=StreamingResponse)
async def events(request: Request, _r: Reader) -> StreamingResponse:
    """Server-sent events: ``alarm`` (created/updated), ``status``, ``incident``, ``track``,
    ``resync`` (events were dropped: refetch)."""
    hub = request.app.state.hub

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
