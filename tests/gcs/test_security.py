"""Regression tests of the ground-station probes of issue 15: each fails on the code before the
fix (a stuck outbox, unbound uav tokens, NaN → 500, uncached thumbnails, javascript: links, no CSP
on static HTML, a /health that never writes, acknowledged-but-lost alarms, tracebacks at start-up,
any Host answered, unlimited token guessing, no paging)."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from firesight.gcs.client import GcsClient
from firesight.gcs.store import AlarmUpload, Store
from firesight.types import Alarm

from .conftest import CLI, Api, LiveServer, free_port, jpeg, live_server, make_api

NAN, INF = float("nan"), float("inf")


def _alarm(**kw: object) -> dict[str, object]:
    a: dict[str, object] = {"alarm_id": "uav-1-a1", "uav_id": "uav-1", "t": 100.0,
                            "track_id": 4, "position": [10.0, -5.0], "position_sigma": 3.0}
    a.update(kw)
    return a


def _put(api: Api, data: bytes) -> object:
    sha = hashlib.sha256(data).hexdigest()
    return api.client.put(f"/api/v1/images/{sha}", content=data,  # type: ignore[attr-defined]
                          headers={**api.h(api.uav), "Content-Type": "image/png"})


# --- 1. the outbox survives any payload -------------------------------------------------------

def test_nan_alarm_is_dead_lettered_and_the_queue_keeps_moving(server: LiveServer,
                                                               tmp_path: Path) -> None:
    client = GcsClient(server.url, server.uav, tmp_path / "uav.outbox", backoff_min=0.05)
    try:
        client.send(Alarm("uav-1-bad", "uav-1", NAN, track_id=1))  # t lost in a GNSS dropout
        client.send(Alarm("uav-1-ok1", "uav-1", 5.0, track_id=2), uav_position=(NAN, 1.0, 2.0))
        client.send_payload({"alarm_id": "uav-1-inf", "uav_id": "uav-1", "t": INF}, {})
        client.send(Alarm("uav-1-ok2", "uav-1", 6.0, track_id=3))
        assert client.flush(20), f"{client.pending()} still queued: the queue is stuck"
        dead = dict(client.outbox.dead_items())
        assert set(dead) == {"uav-1-bad", "uav-1-inf"}
        assert all("NaN" in r or "Infinity" in r or "JSON" in r for r in dead.values()), dead
        assert client._thread is not None and client._thread.is_alive()
    finally:
        client.close()
    s = Store(server.db)
    assert sorted(s.all_alarm_ids()) == ["uav-1-ok1", "uav-1-ok2"]
    s.close()


def test_outbox_written_by_an_older_version_with_nan_is_drained(server: LiveServer,
                                                                tmp_path: Path) -> None:
    """An outbox row with NaN (as Python's json.dumps wrote it before) used to kill the sender
    at every restart; now it is dead-lettered and the next alarm goes through."""
    ob = tmp_path / "old.outbox"
    first = GcsClient(server.url, server.uav, ob, start=False)
    first.outbox.put({"alarm_id": "uav-1-old", "uav_id": "uav-1", "t": NAN}, {})
    first.outbox.put({"alarm_id": "uav-1-new", "uav_id": "uav-1", "t": 1.0}, {})
    first.close()
    client = GcsClient(server.url, server.uav, ob)
    try:
        assert client.flush(20)
        assert [a for a, _ in client.outbox.dead_items()] == ["uav-1-old"]
    finally:
        client.close()


# --- 2. uav tokens are bound to one vehicle ---------------------------------------------------

def test_uav_token_posts_only_as_its_vehicle(api: Api) -> None:
    c, h = api.client, api.h(api.uav)
    assert c.post("/api/v1/alarms", json=_alarm(), headers=h).status_code == 201  # type: ignore[attr-defined]
    other = api.store.create_token("uav2", "uav", uav_id="uav-2")
    h2 = api.h(other)
    # posting as another vehicle, re-posting its alarm later (moving its fire), pre-claiming ids
    for body in (_alarm(uav_id="uav-1", t=200.0, position=[9999.0, 9999.0], message="pwned"),
                 _alarm(alarm_id="uav-1-a2", uav_id="uav-2"),
                 _alarm(alarm_id="uav-1-future", uav_id="uav-2")):
        r = c.post("/api/v1/alarms", json=body, headers=h2)  # type: ignore[attr-defined]
        assert r.status_code == 403, (body, r.status_code, r.text)
    a = api.store.get_alarm("uav-1-a1")
    assert a is not None and a["position"] == [10.0, -5.0] and a["message"] == ""
    assert api.store.get_alarm("uav-1-future") is None
    r = c.post("/api/v1/uavs/uav-1/positions", json={"points": [[1.0, 0.0, 0.0]]}, headers=h2)  # type: ignore[attr-defined]
    assert r.status_code == 403 and api.store.uav_tracks() == {}
    assert c.post("/api/v1/alarms", json=_alarm(alarm_id="uav-2-a1", uav_id="uav-2"),  # type: ignore[attr-defined]
                  headers=h2).status_code == 201
    assert c.get("/api/v1/whoami", headers=h2).json()["uav_id"] == "uav-2"  # type: ignore[attr-defined]


def test_token_create_binds_uav_id(tmp_path: Path) -> None:
    from firesight.errors import InputError

    s = Store(tmp_path / "t.db")
    s.create_token("drone-7", "uav")
    t = s.create_token("x", "uav", uav_id="uav-9")
    assert s.check_token(t).uav_id == "uav-9"  # type: ignore[union-attr]
    assert {r["name"]: r["uav_id"] for r in s.list_tokens()} == {"drone-7": "drone-7",
                                                                  "x": "uav-9"}
    with pytest.raises(InputError):
        s.create_token("op", "operator", uav_id="uav-1")
    s.close()


# --- 3. NaN / Infinity / huge numbers → 422 with a JSON body ----------------------------------

@pytest.mark.parametrize("raw", [
    '{"alarm_id": "uav-1-n", "uav_id": "uav-1", "t": NaN}',
    '{"alarm_id": "uav-1-n", "uav_id": "uav-1", "t": 1, "uav_position": [Infinity, 0]}',
    '{"alarm_id": "uav-1-n", "uav_id": "uav-1", "t": 1, "position": [-Infinity, 1e999]}',
    '{"alarm_id": "uav-1-n", "uav_id": "uav-1", "t": 1, "detections": [{"bbox": [0,0,1,1], '
    '"area": 1, "features": {"a": NaN}}]}',
    '{"alarm_id": "uav-1-n", "uav_id": "uav-1", "t": 1e400}',
    '{"alarm_id": "uav-1-n", "uav_id": "uav-1", "t": ' + "9" * 5000 + "}",
])
def test_non_finite_json_is_a_422(api: Api, raw: str) -> None:
    r = api.client.post("/api/v1/alarms", content=raw.encode(),  # type: ignore[attr-defined]
                        headers={**api.h(api.uav), "Content-Type": "application/json"})
    assert r.status_code in (400, 422), (r.status_code, r.text[:200])
    json.loads(r.text)  # a strict-JSON body (no NaN echoed back)
    status = api.client.post("/api/v1/alarms/uav-1-a1/status",  # type: ignore[attr-defined]
                             content=b'{"status": NaN}',
                             headers={**api.h(api.operator), "Content-Type": "application/json"})
    assert status.status_code == 422 and json.loads(status.text)


# --- 4. decoded-size limits by bytes; thumbnails made once and cached -------------------------

def _png(h: int, w: int, channels: int, dtype: type) -> bytes:
    img = np.random.default_rng(0).integers(0, 255, (h, w, channels)).astype(dtype)
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


def test_decoded_bytes_limit_counts_bit_depth(tmp_path: Path) -> None:
    from firesight.errors import InputError
    from firesight.gcs.images import decoded_bytes, image_header

    rgba16 = _png(100, 100, 4, np.uint16)  # 80 000 bytes decoded, 10 000 pixels
    rgb8 = _png(100, 100, 3, np.uint8)  # 30 000 bytes
    assert decoded_bytes(image_header(rgba16)) == 80_000
    assert decoded_bytes(image_header(rgb8)) == 30_000
    s = Store(tmp_path / "d.db", max_pixels=20_000, max_decoded_bytes=50_000)
    s.put_image(rgb8)
    with pytest.raises(InputError, match="decodes to 80000 bytes"):
        s.put_image(rgba16)
    s.close()


def test_thumbnails_made_once_and_cached(api: Api, monkeypatch: pytest.MonkeyPatch) -> None:
    import firesight.gcs.images as images

    data = jpeg(3, 300, 400)
    r = api.client.put(f"/api/v1/images/{hashlib.sha256(data).hexdigest()}", content=data,  # type: ignore[attr-defined]
                       headers={**api.h(api.uav), "Content-Type": "image/jpeg"})
    sha = r.json()["sha256"]
    assert api.store.thumb_path(sha).is_file()  # made at upload, from the one decode
    calls = []
    real = cv2.imdecode
    monkeypatch.setattr(images.cv2, "imdecode", lambda *a: calls.append(1) or real(*a))
    for _ in range(20):
        t = api.client.get(f"/api/v1/images/{sha}?thumb=true")  # type: ignore[attr-defined]
        assert t.status_code == 200 and t.content[:3] == b"\xff\xd8\xff"
    assert calls == []  # never re-decoded
    got = real(np.frombuffer(t.content, np.uint8), cv2.IMREAD_COLOR)
    assert got.shape[1] == 160
    # an image stored before thumbnails were cached: made on first request, then cached
    api.store.thumb_path(sha).unlink()
    for _ in range(5):
        assert api.client.get(f"/api/v1/images/{sha}?thumb=true").status_code == 200  # type: ignore[attr-defined]
    assert len(calls) == 1


# --- 5. evidence links; the CSP on every HTML response ----------------------------------------

@pytest.mark.parametrize("url,ok", [
    ("javascript:alert(document.cookie)", False), ("JaVaScRiPt:alert(1)", False),
    (" javascript:alert(1)", False), ("java\tscript:alert(1)", False),
    ("data:text/html,<script>alert(1)</script>", False), ("vbscript:x", False),
    ("//evil.example/x", False), ("/\\evil.example", False), ("file:///etc/passwd", False),
    ("http:evil", False), ("https://cam.example/ev/12.jpg", True),
    ("http://127.0.0.1:8600/e.jpg", True), ("/evidence/12.jpg", True), ("ev/12.jpg", True),
])
def test_evidence_links_http_https_or_relative(api: Api, url: str, ok: bool) -> None:
    r = api.client.post("/api/v1/alarms", json=_alarm(evidence_urls=[url]),  # type: ignore[attr-defined]
                        headers=api.h(api.uav))
    assert r.status_code == (201 if ok else 422), (url, r.status_code)
    with pytest.raises(Exception) if not ok else _nullcontext():
        AlarmUpload("m-1", "m", 1.0, evidence_urls=[url])  # MAVLink ingest path too


class _nullcontext:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *a: object) -> None:
        return None


@pytest.mark.parametrize("path", ["/", "/static/index.html", "/static/app.js",
                                  "/api/v1/alarms", "/static/nope.html"])
def test_csp_on_every_response(api: Api, path: str) -> None:
    r = api.client.get(path)  # type: ignore[attr-defined]
    csp = r.headers.get("content-security-policy", "")
    assert "script-src 'self'" in csp and "frame-ancestors 'none'" in csp, (path, csp)
    assert "unsafe-inline" not in csp
    assert r.headers.get("x-content-type-options") == "nosniff"


# --- 6. health writes; store and image errors → 503, nothing acknowledged ---------------------

def test_deleted_db_refuses_writes_and_health_says_so(tmp_path: Path) -> None:
    srv = live_server(tmp_path)
    import httpx

    try:
        h = {"Authorization": f"Bearer {srv.uav}"}
        assert httpx.get(srv.url + "/api/v1/health").status_code == 200
        assert httpx.post(srv.url + "/api/v1/alarms", json=_alarm(), headers=h).status_code == 201
        for p in srv.db.parent.glob("live.db*"):
            if p.is_file():
                p.unlink()
        r = httpx.post(srv.url + "/api/v1/alarms", json=_alarm(alarm_id="uav-1-a2"), headers=h)
        assert r.status_code == 503, r.text
        hr = httpx.get(srv.url + "/api/v1/health")
        assert hr.status_code == 503 and "gone" in hr.json()["detail"]
    finally:
        srv.stop()


def test_read_only_image_folder_is_503(tmp_path: Path) -> None:
    mnt = tmp_path / "ro"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k",
                                            "tmpfs", str(mnt)], capture_output=True
                                           ).returncode != 0:
        pytest.skip("needs root and mount to make a read-only tmpfs")
    try:
        store = Store(tmp_path / "g.db", image_dir=mnt)
        client, api = make_api(store)
        with client:
            r = _put(api, jpeg(1))
            assert r.status_code == 503 and "read-only" in r.json()["detail"].lower()  # type: ignore[attr-defined]
            hr = client.get("/api/v1/health")
            assert hr.status_code == 503 and "image folder" in hr.json()["detail"]
        store.close()
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_unreadable_image_is_503_not_500(api: Api, monkeypatch: pytest.MonkeyPatch) -> None:
    r = _put(api, jpeg(5))
    sha = r.json()["sha256"]  # type: ignore[attr-defined]
    real_open = open

    def deny(path: object, *a: object, **kw: object) -> object:
        if str(path).endswith(sha[2:]):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, *a, **kw)  # type: ignore[call-overload]

    monkeypatch.setattr("builtins.open", deny)
    g = api.client.get(f"/api/v1/images/{sha}")  # type: ignore[attr-defined]
    assert g.status_code == 503, g.status_code


# --- 6. one-line start-up errors --------------------------------------------------------------

@pytest.mark.parametrize("case", ["db", "port", "mavlink", "origin"])
def test_start_up_errors_are_one_line(tmp_path: Path, case: str) -> None:
    import socket

    args = ["gcs", "serve", "--db", str(tmp_path / "s.db"), "--port", str(free_port())]
    held = None
    if case == "db":
        (tmp_path / "file").write_text("x")
        args[3] = str(tmp_path / "file" / "s.db")  # a folder that is a file
    elif case == "port":
        held = socket.socket()
        held.bind(("127.0.0.1", 0))
        held.listen()
        args[5] = str(held.getsockname()[1])
    elif case == "mavlink":
        args += ["--mavlink", "udpin:127.0.0.1:14999"]
    else:
        args += ["--origin", "north"]
    try:
        p = subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=60)
    finally:
        if held is not None:
            held.close()
    assert p.returncode != 0
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr


# --- 6. allowed hosts; failed-token rate limit; paging ----------------------------------------

def test_host_header_checked(store: Store) -> None:
    client, api = make_api(store, allowed_hosts=None)  # defaults: loopback names
    with client:
        for host, code in [("evil.example", 400), ("evil.example:8600", 400),
                           ("localhost:8600", 200), ("127.0.0.1", 200), ("[::1]:8600", 200),
                           ("127.0.0.1.evil.example", 400)]:
            r = client.get("/api/v1/alarms", headers={"Host": host})
            assert r.status_code == code, (host, r.status_code)


def test_failed_tokens_rate_limited(store: Store) -> None:
    client, api = make_api(store, auth_failures=5)
    with client:
        for k in range(5):
            assert client.post("/api/v1/alarms", json=_alarm(),
                               headers={"Authorization": f"Bearer fs_guess{k}"}).status_code == 401
        r = client.post("/api/v1/alarms", json=_alarm(), headers=api.h(api.uav))
        assert r.status_code == 429 and int(r.headers["retry-after"]) >= 1
        assert store.count_alarms() == 0


def test_paging_reaches_every_alarm(api: Api) -> None:
    for k in range(7):
        api.store.upsert_alarm(AlarmUpload(f"uav-1-p{k}", "uav-1", float(k)))
    seen, offset = [], 0
    while offset is not None:
        page = api.client.get("/api/v1/alarms", params={"limit": 3, "offset": offset}).json()  # type: ignore[attr-defined]
        seen += [a["alarm_id"] for a in page["alarms"]]
        offset = page["next_offset"]
    assert sorted(seen) == [f"uav-1-p{k}" for k in range(7)] and len(seen) == 7


def test_client_puts_foreign_ids_in_the_vehicle_namespace(server: LiveServer,
                                                          tmp_path: Path) -> None:
    """The simulator names alarms by UUID: the client sends them as ``<uav_id>-<uuid>`` so a
    bound uav token may post them."""
    import uuid

    from firesight.gcs.client import wire_alarm_id

    aid = str(uuid.uuid4())
    assert wire_alarm_id(aid, "uav-1") == f"uav-1-{aid}"
    assert wire_alarm_id("uav-1-r-T1", "uav-1") == "uav-1-r-T1"
    assert len(wire_alarm_id("x" * 127, "uav-1")) <= 128
    client = GcsClient(server.url, server.uav, tmp_path / "sim.outbox")
    try:
        client.send(Alarm(aid, "uav-1", 3.0, track_id=1, position=(-8.0, 42.0), geo=True))
        assert client.flush(20) and client.outbox.dead_items() == []
    finally:
        client.close()
    s = Store(server.db)
    assert s.all_alarm_ids() == [f"uav-1-{aid}"]
    s.close()


def test_decode_byte_budget_bounds_concurrent_decodes() -> None:
    """Two of the largest images never decode at once; small ones share the budget."""
    import threading

    from firesight.gcs.images import ByteBudget

    b = ByteBudget(100)
    peak, lock, go = [0], threading.Lock(), threading.Event()

    def work(n: int) -> None:
        go.wait()
        with b.take(n):
            with lock:
                peak[0] = max(peak[0], b.used)
            threading.Event().wait(0.02)

    threads = [threading.Thread(target=work, args=(n,)) for n in [80, 80, 80, 10, 10, 150]]
    for t in threads:
        t.start()
    go.set()
    for t in threads:
        t.join(10)
    assert not any(t.is_alive() for t in threads)
    assert peak[0] <= 150 and b.used == 0  # at most one big (or the one over-budget) at a time
    with b.take(30), b.take(30), b.take(30):  # small ones together
        assert b.used == 90
