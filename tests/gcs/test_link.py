"""The UAV's HTTP link (:mod:`firesight.gcs.link`): keep-alive, a stale keep-alive connection
retried once on a new one, everything else a :class:`LinkError`; and the outbox sender sending
the stored JSON as it is."""

from __future__ import annotations

import json
import socket
import threading
from pathlib import Path

import pytest

from firesight.errors import InputError
from firesight.gcs.client import GcsClient, Outbox
from firesight.gcs.link import Link, LinkError

from .conftest import LiveServer, free_port, jpeg


class _OneShotServer:
    """Answers each connection's first request with a keep-alive 200, then drops the connection
    (as a station does with an idle keep-alive connection); ``hang``: never answer."""

    def __init__(self, hang: bool = False) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.hang = hang
        self.requests: list[bytes] = []
        self._t = threading.Thread(target=self._serve, daemon=True)
        self._t.start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            with conn:
                data = b""
                while b"\r\n\r\n" not in data:
                    chunk = conn.recv(65536)
                    if not chunk:
                        break
                    data += chunk
                head, _, rest = data.partition(b"\r\n\r\n")
                n = next((int(h.split(b":")[1]) for h in head.split(b"\r\n")
                          if h.lower().startswith(b"content-length:")), 0)
                while len(rest) < n:
                    chunk = conn.recv(65536)
                    if not chunk:
                        break
                    rest += chunk
                data = head + b"\r\n\r\n" + rest
                self.requests.append(data)
                if self.hang:
                    conn.recv(1)  # until the client gives up
                    continue
                body = b'{"ok":true}'
                conn.sendall(b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\n"
                             b"Content-Length: %d\r\n\r\n%s" % (len(body), body))

    def close(self) -> None:
        self.sock.close()


def test_a_dropped_keepalive_connection_is_retried_once_on_a_new_one() -> None:
    srv = _OneShotServer()
    try:
        link = Link(f"http://127.0.0.1:{srv.port}/", "fs_t", timeout=5)
        for k in range(3):  # each request finds the previous connection closed by the server
            assert link.request("POST", "/api/v1/alarms", b'{"k":%d}' % k,
                                "application/json") == (200, b'{"ok":true}')
        assert link.connections == 3 and len(srv.requests) == 3
        assert all(b"Authorization: Bearer fs_t" in r for r in srv.requests)
        link.close()
    finally:
        srv.close()


def test_refused_and_timed_out_requests_are_link_errors() -> None:
    link = Link(f"http://127.0.0.1:{free_port()}", "fs_t", timeout=2)
    with pytest.raises(LinkError, match="ConnectionRefused"):
        link.request("GET", "/api/v1/health", b"", "text/plain")
    assert link.connections == 1  # a fresh connection is not retried
    srv = _OneShotServer(hang=True)
    try:
        slow = Link(f"http://127.0.0.1:{srv.port}", "fs_t", timeout=0.3)
        with pytest.raises(LinkError, match="timed out"):
            slow.request("GET", "/x", b"", "text/plain")
    finally:
        srv.close()
    with pytest.raises(InputError):
        Link("127.0.0.1:8600", "fs_t")  # no scheme


def test_link_keeps_one_connection_to_a_real_station(server: LiveServer) -> None:
    link = Link(server.url, server.uav)
    data = jpeg(3)
    import hashlib

    sha = hashlib.sha256(data).hexdigest()
    st, body = link.request("PUT", f"/api/v1/images/{sha}", data, "image/jpeg")
    assert st == 201 and json.loads(body)["sha256"] == sha
    for k in range(5):
        alarm = {"alarm_id": f"uav-1-l{k}", "uav_id": "uav-1", "t": float(k), "images": [sha]}
        st, body = link.request("POST", "/api/v1/alarms", json.dumps(alarm).encode(),
                                "application/json")
        assert st == 201 and json.loads(body)["created"] is True
    st, _ = link.request("POST", "/api/v1/alarms", b'{"alarm_id": "x"', "application/json")
    assert st == 422  # an HTTP error is an answer, not a link error
    assert link.connections == 1
    link.close()


def test_sender_posts_the_stored_json_unchanged(tmp_path: Path) -> None:
    srv = _OneShotServer()
    try:
        box = Outbox(tmp_path / "o.outbox")
        text = '{"alarm_id": "uav-1-s1", "uav_id": "uav-1", "t": 1.5, "images": []}'
        box.put(json.loads(text), {}, text)
        (item,) = box.due()
        assert item.body == text.encode()
        box.close()
        c = GcsClient(f"http://127.0.0.1:{srv.port}", "fs_t", tmp_path / "o.outbox",
                      backoff_min=0.05, backoff_max=0.1)
        assert c.flush(20)
        c.close()
        assert srv.requests[0].endswith(text.encode())  # the bytes stored, as they were
    finally:
        srv.close()


def test_outbox_entry_with_nan_has_no_body_to_send(tmp_path: Path) -> None:
    box = Outbox(tmp_path / "n.outbox")
    box.put({"alarm_id": "uav-1-n", "t": float("nan")}, {})  # as an older version wrote it
    (item,) = box.due()
    assert item.body is None  # re-encoded strictly at delivery, hence dead-lettered there
    box.close()
