"""Two ``gcs serve`` processes on one PostgreSQL store: a dashboard (event stream) connected to
each sees the other station's alarms, incidents and operator decisions live — the events fan out
through the database (LISTEN/NOTIFY), not process memory."""

from __future__ import annotations

import json
import subprocess
import threading
import time
from pathlib import Path

import httpx

from firesight.gcs.store import Store

from .conftest import CLI, free_port


def _serve(url: str, images: Path, log: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    proc = subprocess.Popen([*CLI, "gcs", "serve", "--db", url, "--images", str(images),
                             "--port", str(port), "--tiles", "none"],
                            stdout=subprocess.DEVNULL, stderr=open(log, "ab"))
    base = f"http://127.0.0.1:{port}"
    end = time.monotonic() + 30
    while time.monotonic() < end:
        try:
            if httpx.get(base + "/api/v1/health", timeout=1).status_code == 200:
                return proc, base
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError("server did not start: " + log.read_text())


class _Dashboard:
    """An event-stream client, like the dashboard's EventSource."""

    def __init__(self, base: str):
        self.events: list[dict[str, object]] = []
        self.hello = threading.Event()
        self._t = threading.Thread(target=self._run, args=(base,), daemon=True)
        self._t.start()

    def _run(self, base: str) -> None:
        try:
            self._read(base)
        except httpx.HTTPError:  # the server stopped at the end of the test
            pass

    def _read(self, base: str) -> None:
        with httpx.stream("GET", base + "/api/v1/events", timeout=60) as r:
            kind = None
            for line in r.iter_lines():
                if line.startswith("event: "):
                    kind = line[7:]
                    if kind == "hello":
                        self.hello.set()
                elif line.startswith("data: ") and kind not in (None, "hello"):
                    self.events.append(json.loads(line[6:]))

    def wait(self, pred, timeout: float = 10.0) -> bool:  # type: ignore[no-untyped-def]
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if any(pred(e) for e in list(self.events)):
                return True
            time.sleep(0.05)
        return False


def test_two_servers_one_postgresql_live_events(pg_store: Store, pg_url: str,
                                                tmp_path: Path) -> None:
    uav = pg_store.create_token("uav1", "uav", uav_id="uav-1")
    op = pg_store.create_token("op1", "operator")
    images = tmp_path / "images"
    a, url_a = _serve(pg_url, images, tmp_path / "a.log")
    b, url_b = _serve(pg_url, images, tmp_path / "b.log")
    try:
        assert httpx.get(url_a + "/api/v1/health").json()["events"] == "postgresql"
        dash_a, dash_b = _Dashboard(url_a), _Dashboard(url_b)
        assert dash_a.hello.wait(10) and dash_b.hello.wait(10)
        time.sleep(0.3)  # both LISTENers are up before the first NOTIFY
        r = httpx.post(url_a + "/api/v1/alarms", headers={"Authorization": f"Bearer {uav}"},
                       json={"alarm_id": "uav-1-r1-T1", "uav_id": "uav-1", "t": 10.0})
        assert r.status_code == 201
        for d in (dash_a, dash_b):  # posted to A, seen live on A and on B
            assert d.wait(lambda e: e.get("type") == "alarm" and e["alarm_id"] == "uav-1-r1-T1")
            assert d.wait(lambda e: e.get("type") == "incident" and e["state"] == "opened")
        inc = httpx.get(url_b + "/api/v1/alarms/uav-1-r1-T1").json()["incident_id"]
        r = httpx.post(f"{url_b}/api/v1/incidents/{inc}/status", json={"status": "confirmed"},
                       headers={"Authorization": f"Bearer {op}"})
        assert r.status_code == 200
        for d in (dash_a, dash_b):  # decided on B, seen live on A and B
            assert d.wait(lambda e: e.get("type") == "incident" and e["state"] == "confirmed")
        time.sleep(0.5)
        for d in (dash_a, dash_b):  # each event exactly once per dashboard
            alarm_events = [e for e in d.events if e.get("type") == "alarm"]
            assert len(alarm_events) == 1, alarm_events
    finally:
        for p in (a, b):
            p.terminate()
            p.wait(10)
