"""Live events across ground stations sharing one PostgreSQL store: every station publishes its
store events with ``NOTIFY firesight_events`` and every station ``LISTEN``\\s, so a dashboard
connected to any station sees every station's alarms, incidents and decisions live — the fan-out
goes through the database, not process memory.

- A station on PostgreSQL feeds its event hub *only* from ``LISTEN`` (its own events included,
  they come back the same way), so each dashboard gets each event exactly once.
- The listener runs in a thread on its own autocommit connection and reconnects after a
  dropped connection; after a reconnect it publishes ``resync`` (events may have been missed:
  the dashboard refetches).
- Payloads are the small JSON events of :meth:`Store._emit` (far below PostgreSQL's 8000-byte
  NOTIFY limit); an event that would not fit is replaced by ``resync``.
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Callable
from typing import Any

from sqlalchemy import text

from .store import Store

__all__ = ["CHANNEL", "PgNotifier", "PgListener"]

log = logging.getLogger(__name__)

CHANNEL = "firesight_events"
_MAX = 7900


class PgNotifier:
    """Store listener publishing each event with ``pg_notify`` (call with the event)."""

    def __init__(self, store: Store):
        self.store = store

    def __call__(self, ev: dict[str, Any]) -> None:
        payload = json.dumps(ev, separators=(",", ":"), default=str)
        if len(payload.encode()) > _MAX:
            payload = json.dumps({"type": "resync"})
        with self.store.engine.begin() as c:
            c.execute(text("SELECT pg_notify(:ch, :p)"), {"ch": CHANNEL, "p": payload})


def _libpq_url(sqlalchemy_url: str) -> str:
    return sqlalchemy_url.replace("postgresql+psycopg://", "postgresql://", 1)


class PgListener:
    """Background ``LISTEN``: calls ``deliver(event)`` for every station's events."""

    def __init__(self, url: str, deliver: Callable[[dict[str, Any]], None]):
        self.url = _libpq_url(url)
        self.deliver = deliver
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.ready = threading.Event()
        self.received = 0

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="pg-listen", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def _run(self) -> None:
        import psycopg

        first = True
        while not self._stop.is_set():
            try:
                with psycopg.connect(self.url, autocommit=True, connect_timeout=5) as conn:
                    conn.execute(f"LISTEN {CHANNEL}")
                    self.ready.set()
                    if not first:
                        self.deliver({"type": "resync"})
                    first = False
                    while not self._stop.is_set():
                        for n in conn.notifies(timeout=0.5):
                            try:
                                ev = json.loads(n.payload)
                            except ValueError:
                                ev = {"type": "resync"}
                            self.received += 1
                            self.deliver(ev)
            except Exception as exc:  # dropped connection, server restart: retry
                if self._stop.is_set():
                    return
                log.warning("PostgreSQL LISTEN connection lost (%s); reconnecting", exc)
                self._stop.wait(1.0)
