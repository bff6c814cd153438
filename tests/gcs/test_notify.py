"""Notifications through a real Apprise plugin (json://) to a loopback HTTP receiver."""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from firesight.gcs.geo import GeoRef
from firesight.gcs.notify import Notifier
from firesight.gcs.store import AlarmUpload, Store

from .conftest import jpeg


@pytest.fixture
def receiver():  # type: ignore[no-untyped-def]
    state = {"fail": 0, "got": []}

    class H(BaseHTTPRequestHandler):
        def do_POST(self) -> None:  # noqa: N802
            body = json.loads(self.rfile.read(int(self.headers["content-length"])))
            if state["fail"] > 0:
                state["fail"] -= 1
                self.send_response(500)
            else:
                state["got"].append(body)
                self.send_response(200)
            self.end_headers()

        def log_message(self, *a: object) -> None:
            pass

    srv = ThreadingHTTPServer(("127.0.0.1", 0), H)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    state["url"] = f"json://127.0.0.1:{srv.server_port}/"
    yield state
    srv.shutdown()


def _wait(pred, timeout: float = 10.0) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return False


def test_one_notification_per_incident_state_change(store: Store, receiver, caplog) -> None:  # type: ignore[no-untyped-def]
    receiver["fail"] = 2  # the first two sends fail: retried with back-off
    sha = store.put_image(jpeg(1))[0]
    n = Notifier([receiver["url"]], store, georef=GeoRef(42.0, -8.0), backoff_s=0.05)
    n.start()
    try:
        store.upsert_alarm(AlarmUpload("uav-1-r1-T3", "uav-1", 1.0, track_id=3,
                                       position=(100.0, 50.0), position_sigma=5.0, images=[sha]))
        assert _wait(lambda: len(receiver["got"]) == 1)
        for k in range(5):  # more alarms of the same fire (re-posts, other track fragments)
            store.upsert_alarm(AlarmUpload(f"uav-1-r1-T{10 + k}", "uav-1", 2.0 + k,
                                           track_id=10 + k, position=(100.0 + k, 50.0)))
        store.upsert_alarm(AlarmUpload("uav-1-r1-T3", "uav-1", 9.0, uav_state="confirmed",
                                       track_id=3, position=(101.0, 50.0), images=[sha]))
        inc = store.get_alarm("uav-1-r1-T3")["incident_id"]  # type: ignore[index]
        assert store.get_incident(inc)["n_alarms"] == 6  # type: ignore[index]
        store.set_incident_status(inc, "confirmed", "op1")
        store.set_incident_status(inc, "closed", "op1")
        assert _wait(lambda: len(receiver["got"]) == 3)
        time.sleep(0.5)
    finally:
        n.stop()
    got = receiver["got"]
    assert [g["title"].split(" — ")[0] for g in got] == [
        "FIRE incident opened", "FIRE incident confirmed", "FIRE incident closed"]
    assert n.failures == 2
    first = got[0]
    lon, lat = GeoRef(42.0, -8.0).to_lonlat(100.0, 50.0)
    assert f"{lat:.5f}, {lon:.5f}" in first["message"] and "± 5 m" in first["message"]
    att = first["attachments"][0]
    assert att["filename"] == "evidence.jpg" and att["mimetype"] == "image/jpeg"
    import base64

    assert base64.b64decode(att["base64"]) == store.image_path(sha).read_bytes()
    assert "by op1" in got[1]["message"] and "6 alarms" in got[1]["message"]
    assert "failed" in caplog.text


def test_give_up_is_logged(store: Store, receiver, caplog) -> None:  # type: ignore[no-untyped-def]
    receiver["fail"] = 100
    n = Notifier([receiver["url"]], store, backoff_s=0.01, retries=2)
    n.start()
    try:
        store.upsert_alarm(AlarmUpload("n-9", "uav-1", 1.0))
        assert _wait(lambda: "not delivered after 3 attempts" in caplog.text)
    finally:
        n.stop()
    assert n.failures == 3 and n.sent == []
