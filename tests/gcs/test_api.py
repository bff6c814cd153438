"""HTTP API: auth, idempotency, hostile input in every field, image checks, read access."""

from __future__ import annotations

import hashlib
import json
import threading
import time
from urllib.parse import quote

import httpx
import pytest

from firesight.gcs.store import Store

from .conftest import Api, LiveServer, jpeg, make_api


def _put(api: Api, data: bytes, token: str | None = None) -> httpx.Response:
    sha = hashlib.sha256(data).hexdigest()
    return api.client.put(f"/api/v1/images/{sha}", content=data,  # type: ignore[attr-defined]
                          headers={**api.h(token or api.uav), "Content-Type": "image/jpeg"})


def _alarm(**kw: object) -> dict[str, object]:
    a: dict[str, object] = {"alarm_id": "uav-1-a1", "uav_id": "uav-1", "t": 100.0, "track_id": 4,
                            "position": [10.0, -5.0], "position_sigma": 3.0}
    a.update(kw)
    return a


def test_openapi_published(api: Api) -> None:
    r = api.client.get("/openapi.json")  # type: ignore[attr-defined]
    assert r.status_code == 200
    paths = r.json()["paths"]
    for p in ["/api/v1/alarms", "/api/v1/images/{sha256}", "/api/v1/alarms/{alarm_id}/status",
              "/api/v1/events", "/api/v1/exports/fires.geojson"]:
        assert p in paths


@pytest.mark.parametrize("headers", [{}, {"Authorization": "Bearer wrong"},
                                     {"Authorization": "Basic dXNlcjpwYXNz"},
                                     {"Authorization": "Bearer "}])
def test_uploads_need_a_valid_token(api: Api, headers: dict[str, str]) -> None:
    c = api.client
    assert c.post("/api/v1/alarms", json=_alarm(), headers=headers).status_code == 401  # type: ignore[attr-defined]
    data = jpeg(1)
    sha = hashlib.sha256(data).hexdigest()
    assert c.put(f"/api/v1/images/{sha}", content=data, headers=headers).status_code == 401  # type: ignore[attr-defined]
    assert c.post("/api/v1/alarms/uav-1-a1/status", json={"status": "confirmed"},  # type: ignore[attr-defined]
                  headers=headers).status_code == 401
    assert api.store.count_alarms() == 0 and api.store.image_info(sha) is None


def test_roles(api: Api) -> None:
    c = api.client
    assert c.post("/api/v1/alarms", json=_alarm(), headers=api.h(api.viewer)).status_code == 403  # type: ignore[attr-defined]
    assert c.post("/api/v1/alarms", json=_alarm(), headers=api.h(api.uav)).status_code == 201  # type: ignore[attr-defined]
    r = c.post("/api/v1/alarms/uav-1-a1/status", json={"status": "confirmed"},  # type: ignore[attr-defined]
               headers=api.h(api.uav))
    assert r.status_code == 403
    r = c.post("/api/v1/alarms/uav-1-a1/status",  # type: ignore[attr-defined]
               json={"status": "confirmed", "note": "tower saw it"},
               headers=api.h(api.operator))
    assert r.status_code == 200 and r.json()["status_by"] == "op1"
    assert api.store.get_alarm("uav-1-a1")["status"] == "confirmed"  # type: ignore[index]


def test_upload_flow_idempotent(api: Api) -> None:
    data = jpeg(2)
    r = _put(api, data)
    assert r.status_code == 201 and r.json()["width"] == 64
    assert _put(api, data).status_code == 200  # retried image: same, not re-written
    body = _alarm(images=[r.json()["sha256"]],
                  detections=[{"bbox": [5, 6, 20, 10], "area": 150, "score": 0.8}])
    c = api.client
    r1 = c.post("/api/v1/alarms", json=body, headers=api.h(api.uav))  # type: ignore[attr-defined]
    r2 = c.post("/api/v1/alarms", json=body, headers=api.h(api.uav))  # type: ignore[attr-defined]
    assert (r1.status_code, r1.json()["created"]) == (201, True)
    assert (r2.status_code, r2.json()["created"], r2.json()["changed"]) == (200, False, False)
    assert api.store.count_alarms() == 1
    got = c.get("/api/v1/alarms/uav-1-a1").json()  # type: ignore[attr-defined]
    assert got["images"][0]["sha256"] == r.json()["sha256"]
    assert got["detections"][0]["bbox"] == [5, 6, 20, 10]
    img = c.get(f"/api/v1/images/{r.json()['sha256']}")  # type: ignore[attr-defined]
    assert img.status_code == 200 and img.content == data
    thumb = c.get(f"/api/v1/images/{r.json()['sha256']}?thumb=true")  # type: ignore[attr-defined]
    assert thumb.status_code == 200 and thumb.content[:3] == b"\xff\xd8\xff"


def test_alarm_with_unuploaded_image_refused(api: Api) -> None:
    r = api.client.post("/api/v1/alarms", json=_alarm(images=["a" * 64]), headers=api.h(api.uav))  # type: ignore[attr-defined]
    assert r.status_code == 404 and api.store.count_alarms() == 0


EVIL = ["../../etc/passwd", "..%2F..%2Fetc%2Fpasswd", "x'; DROP TABLE alarms; --", "1 OR 1=1",
        "a\x00b", "<script>alert(1)</script>", "%00", "😀" * 10, "a" * 300, "/etc/passwd",
        "..\\..\\windows"]


@pytest.mark.parametrize("evil", EVIL)
def test_hostile_values_in_every_field(api: Api, evil: str) -> None:
    c, h = api.client, api.h(api.uav)
    for fld in ["alarm_id", "uav_id", "kind", "state", "t", "track_id", "position",
                "position_sigma", "images", "detections", "uav_position"]:
        val: object = [evil] if fld in ("images", "position", "uav_position") else evil
        if fld == "detections":
            val = [{"bbox": [evil, 0, 1, 1], "area": 1}]
        r = c.post("/api/v1/alarms", json=_alarm(**{fld: val}), headers=h)  # type: ignore[attr-defined]
        assert r.status_code == 422, (fld, r.status_code)
    # free text is accepted verbatim (bound parameters), except NUL which PostgreSQL cannot store
    r = c.post("/api/v1/alarms", json=_alarm(alarm_id="uav-1-txt", message=evil[:500]), headers=h)  # type: ignore[attr-defined]
    assert r.status_code == (422 if "\x00" in evil else 201)
    if r.status_code == 201:
        assert c.get("/api/v1/alarms/uav-1-txt").json()["message"] == evil[:500]  # type: ignore[attr-defined]
    # paths: traversal and injection in ids never reach the database or the file system
    seg = quote(evil, safe="/.%\\")
    for path in [f"/api/v1/alarms/{seg}", f"/api/v1/images/{seg}",
                 f"/api/v1/exports/cap/{seg}.xml"]:
        r = c.get(path)  # type: ignore[attr-defined]
        assert r.status_code in (404, 422), (path, r.status_code)
        assert b"root:" not in r.content
    r = c.get("/api/v1/alarms", params={"status": evil, "uav_id": evil})  # type: ignore[attr-defined]
    assert r.status_code == 422
    r = c.post(f"/api/v1/alarms/{seg}/status", json={"status": "confirmed"},  # type: ignore[attr-defined]
               headers=api.h(api.operator))
    assert r.status_code in (404, 422)
    with api.store.engine.connect() as conn:  # the tables are all still there
        for t in ["alarms", "images", "tokens", "alarm_images", "state_changes"]:
            conn.exec_driver_sql(f"SELECT COUNT(*) FROM {t}")
    assert api.store.count_alarms() == (0 if "\x00" in evil else 1)


def test_static_traversal_harmless(api: Api) -> None:
    for p in ["/static/../store.py", "/static/..%2fstore.py", "/static/%2e%2e/store.py",
              "/static/../../../../etc/passwd"]:
        r = api.client.get(p)  # type: ignore[attr-defined]
        assert r.status_code == 404 and b"import" not in r.content and b"root:" not in r.content


@pytest.mark.parametrize("data", [b"not an image at all", b"GIF89a" + b"\x00" * 64,
                                  b"\x89PNG\r\n\x1a\n" + b"\x00" * 40, b"%PDF-1.4 fake",
                                  b"\xff\xd8\xff\xe0" + b"\x00" * 40])
def test_non_images_refused(api: Api, data: bytes) -> None:
    r = _put(api, data)
    assert r.status_code == 422
    assert [p for p in api.store.image_dir.rglob("*") if p.is_file()] == []


def test_image_hash_mismatch_refused(api: Api) -> None:
    r = api.client.put("/api/v1/images/" + "b" * 64, content=jpeg(1),  # type: ignore[attr-defined]
                       headers=api.h(api.uav))
    assert r.status_code == 422


def test_oversized_image_refused_nothing_written(tmp_path) -> None:  # type: ignore[no-untyped-def]
    store = Store(tmp_path / "g.db", max_image_bytes=2000)
    client, api = make_api(store)
    with client:
        big = jpeg(7, 240, 320)
        assert len(big) > 2000
        r = _put(api, big)
        assert r.status_code == 413 and "larger" in r.json()["detail"]
        # also when the client lies about (or omits) the length: streamed and cut off
        sha = hashlib.sha256(big).hexdigest()

        def chunks():  # type: ignore[no-untyped-def]
            for i in range(0, len(big), 500):
                yield big[i:i + 500]

        r = client.put(f"/api/v1/images/{sha}", content=chunks(), headers=api.h(api.uav))
        assert r.status_code == 413
    assert [p for p in store.image_dir.rglob("*") if p.is_file()] == []
    with store.engine.connect() as c:
        assert c.exec_driver_sql("SELECT COUNT(*) FROM images").scalar() == 0


def test_full_disk_is_a_clear_507(api: Api, monkeypatch: pytest.MonkeyPatch) -> None:
    def full(*_a: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("os.fsync", full)
    r = _put(api, jpeg(9))
    assert r.status_code == 507 and "full" in r.json()["detail"]
    assert [p for p in api.store.image_dir.rglob("*") if p.is_file()] == []


def test_private_reads(tmp_path) -> None:  # type: ignore[no-untyped-def]
    store = Store(tmp_path / "g.db")
    client, api = make_api(store, read_access="token")
    with client:
        assert client.get("/api/v1/alarms").status_code == 401
        assert client.get("/api/v1/alarms", headers=api.h(api.viewer)).status_code == 200
        assert client.get(f"/api/v1/alarms?access_token={api.viewer}").status_code == 200
        assert client.get("/api/v1/health").status_code == 200


def test_public_reads_by_default(api: Api) -> None:
    assert api.client.get("/api/v1/alarms").status_code == 200  # type: ignore[attr-defined]
    page = api.client.get("/")  # type: ignore[attr-defined]
    assert page.status_code == 200 and b"firesight ground station" in page.content


def test_events_stream_live(server: LiveServer) -> None:
    got: list[dict[str, object]] = []
    ready = threading.Event()

    def listen() -> None:
        with httpx.stream("GET", server.url + "/api/v1/events", timeout=15) as r:
            for line in r.iter_lines():
                if line.startswith("event: hello"):
                    ready.set()
                if line.startswith("data: ") and "alarm_id" in line:
                    got.append(json.loads(line[6:]))
                    return

    th = threading.Thread(target=listen, daemon=True)
    th.start()
    assert ready.wait(10)
    t0 = time.perf_counter()
    r = httpx.post(server.url + "/api/v1/alarms", json=_alarm(alarm_id="uav-1-live"),
                   headers={"Authorization": f"Bearer {server.uav}"})
    assert r.status_code == 201
    th.join(10)
    assert got and got[0]["alarm_id"] == "uav-1-live" and got[0]["created"] is True
    assert time.perf_counter() - t0 < 5


def test_really_full_disk(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Images on a 64 KiB tmpfs (mounted when the suite runs as root): uploads fill it, then a
    clear 507 with no partial file left, and the database stays usable."""
    import os
    import subprocess

    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs",
                                            str(mnt)], capture_output=True).returncode != 0:
        pytest.skip("needs root and mount to make a small tmpfs")
    try:
        store = Store(tmp_path / "g.db", image_dir=mnt)
        client, api = make_api(store)
        with client:
            codes = [_put(api, jpeg(k, 64, 96)).status_code for k in range(40)]
            assert 201 in codes and codes[-1] == 507, codes
            first_full = codes.index(507)
            assert all(c == 507 for c in codes[first_full:])
            r = _put(api, jpeg(99, 64, 96))
            assert r.status_code == 507 and "full" in r.json()["detail"]
            assert list(mnt.rglob("*.tmp")) == []
            stored = [p for p in mnt.rglob("*") if p.is_file() and ".thumb" not in p.name]
            assert len(stored) == codes.count(201)
            for p in stored:  # every stored file is complete: its name is its hash
                assert hashlib.sha256(p.read_bytes()).hexdigest() == p.parent.name + p.name
            assert client.post("/api/v1/alarms", json=_alarm(), headers=api.h(api.uav)) \
                .status_code == 201
        store.close()
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_huge_json_body_refused(api: Api) -> None:
    big = {"alarm_id": "uav-1-big", "uav_id": "uav-1", "t": 1.0, "message": "x" * (2 * 1024 * 1024)}
    r = api.client.post("/api/v1/alarms", json=big, headers=api.h(api.uav))  # type: ignore[attr-defined]
    assert r.status_code == 413

    def chunks():  # type: ignore[no-untyped-def]
        for _ in range(40):
            yield b"x" * 65536

    r = api.client.post("/api/v1/alarms", content=chunks(),  # type: ignore[attr-defined]
                        headers={**api.h(api.uav), "Content-Type": "application/json"})
    assert r.status_code == 413
    r = api.client.post("/api/v1/alarms", content=iter([json.dumps(_alarm()).encode()]),  # type: ignore[attr-defined]
                        headers={**api.h(api.uav), "Content-Type": "application/json"})
    assert r.status_code == 201  # a small chunked body is replayed intact
    assert api.store.count_alarms() == 1


def test_api_on_postgresql(pg_store: Store) -> None:
    """The same API on the PostgreSQL store: upload, retry, operator decision, hostile text."""
    client, api = make_api(pg_store)
    with client:
        r = _put(api, jpeg(3))
        assert r.status_code == 201
        body = _alarm(images=[r.json()["sha256"]], message="'); DROP TABLE alarms; --")
        assert client.post("/api/v1/alarms", json=body, headers=api.h(api.uav)).status_code == 201
        assert client.post("/api/v1/alarms", json=body, headers=api.h(api.uav)).status_code == 200
        r = client.post("/api/v1/alarms", json=_alarm(alarm_id="uav-1-nul", message="a\x00b"),
                        headers=api.h(api.uav))
        assert r.status_code == 422
        r = client.post("/api/v1/alarms", json=_alarm(alarm_id="uav-1-big", track_id=2**63),
                        headers=api.h(api.uav))
        assert r.status_code == 422  # would overflow BIGINT
        r = client.post("/api/v1/alarms/uav-1-a1/status", json={"status": "dismissed"},
                        headers=api.h(api.operator))
        assert r.status_code == 200 and r.json()["status_by"] == "op1"
        assert client.get("/api/v1/alarms").json()["total"] == 1
