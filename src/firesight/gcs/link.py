"""The UAV's HTTP link to the ground station: one keep-alive HTTP/1.1 connection (standard
library :mod:`http.client`), for the outbox sender of :class:`~.client.GcsClient`.

Why not httpx here: the sender makes two small requests per alarm, and httpx spends about 0.8 ms
of CPU on each (request/response models, cookies, header normalisation, the pool); the standard
library needs about a third of that (measured on this machine, one thread, against a local
station: 1.6 vs 0.56 ms of client CPU per alarm for the image PUT + alarm POST). A UAV's
companion computer spends less on uploads, and a load test's simulated fleet competes less with
the station it measures.

A request that fails on a *reused* connection before any response arrived (the station closed
the idle keep-alive connection: reset, broken pipe, disconnect) is sent once more on a new
connection — every upload is idempotent (images by SHA-256, alarms by id). Any other failure
is a :class:`LinkError` (the caller backs off and retries).
"""

from __future__ import annotations

import http.client
import ssl
from urllib.parse import urlsplit

from ..errors import InputError

__all__ = ["Link", "LinkError"]


class LinkError(OSError):
    """The request could not be completed (connection refused, reset, timed out, bad reply)."""


_STALE = (http.client.RemoteDisconnected, ConnectionResetError, BrokenPipeError,
          ConnectionAbortedError)


class Link:
    """Requests to one station base URL (``http://host:port[/prefix]`` or ``https://…``) with
    a bearer token; ``timeout``: seconds for the connect and for each socket read/write."""

    def __init__(self, url: str, token: str, timeout: float = 10.0,
                 ssl_context: ssl.SSLContext | None = None):
        u = urlsplit(url)
        if u.scheme not in ("http", "https") or not u.hostname:
            raise InputError("url", f"must be http://host[:port] or https://…, got {url!r}")
        self.https = u.scheme == "https"
        self.host = u.hostname
        self.port = u.port
        self.prefix = u.path.rstrip("/")
        self.timeout = float(timeout)
        self.ssl_context = ssl_context
        self._auth = f"Bearer {token}"
        self._conn: http.client.HTTPConnection | None = None
        self.connections = 0
        """Connections opened so far (tests, logs)."""

    def _connect(self) -> http.client.HTTPConnection:
        self.connections += 1
        if self.https:
            ctx = self.ssl_context or ssl.create_default_context()
            return http.client.HTTPSConnection(self.host, self.port, timeout=self.timeout,
                                               context=ctx)
        return http.client.HTTPConnection(self.host, self.port, timeout=self.timeout)

    def request(self, method: str, path: str, body: bytes,
                content_type: str) -> tuple[int, bytes]:
        """Send one request; returns ``(status, body)``, or raises :class:`LinkError`."""
        headers = {"Authorization": self._auth, "Content-Type": content_type}
        for attempt in (0, 1):
            reused = self._conn is not None
            if self._conn is None:
                self._conn = self._connect()
            conn = self._conn
            try:
                conn.request(method, self.prefix + path, body=body, headers=headers)
                resp = conn.getresponse()
                data = resp.read()
            except (OSError, http.client.HTTPException) as exc:
                self.close()
                if reused and attempt == 0 and isinstance(exc, _STALE):
                    continue  # the idle connection was closed by the station: once more
                raise LinkError(f"{type(exc).__name__}: {exc}") from exc
            if resp.will_close:
                self.close()
            return resp.status, data
        raise AssertionError("unreachable")  # pragma: no cover

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None
