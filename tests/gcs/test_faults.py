"""Faults: the server killed mid-run and restarted, the UAV's outbox restarted, refusals."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from sqlalchemy import text

from firesight.gcs.client import GcsClient
from firesight.gcs.store import Store
from firesight.types import Alarm, Detection

from .conftest import LiveServer, free_port, live_server


def _alarm(k: int, rng: np.random.Generator) -> Alarm:
    img = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
    return Alarm(f"uav-1-f{k:05d}", "uav-1", float(k), track_id=k, position=(float(k), 1.0),
                 position_sigma=2.0, detections=(Detection("fire", k, (1, 1, 5, 5), 25),),
                 evidence=(img,))


def _db_ids(db: Path) -> list[str]:
    s = Store(db)
    with s.engine.connect() as c:
        ids = [r[0] for r in c.execute(text("SELECT alarm_id FROM alarms"))]
        n_img = c.execute(text("SELECT COUNT(*) FROM alarm_images")).scalar()
    s.close()
    assert n_img == len(ids)  # every alarm has exactly its one image
    return ids


def _wait_for_retry(client: GcsClient, timeout: float = 30.0) -> None:
    """Wait until the client has retried once. Not a fixed sleep: under load (the full suite
    beside a training job) the first attempt, or the server's 401, can take longer than the half
    second these tests used to sleep, and they then failed with ``retries == 0``."""
    end = time.monotonic() + timeout
    while client.stats.retries == 0 and time.monotonic() < end:
        time.sleep(0.01)


def test_server_killed_mid_run_every_alarm_once(tmp_path: Path) -> None:
    srv = live_server(tmp_path)
    rng = np.random.default_rng(0)
    client = GcsClient(srv.url, srv.uav, tmp_path / "uav.outbox", backoff_min=0.05,
                       backoff_max=0.5)
    try:
        n = 300
        for k in range(n // 2):
            client.send(_alarm(k, rng))
        end = time.monotonic() + 30
        while client.stats.delivered < 40 and time.monotonic() < end:
            time.sleep(0.01)
        srv.kill()  # SIGKILL while uploads are in flight
        for k in range(n // 2, n):  # the UAV keeps raising alarms while the link is down
            client.send(_alarm(k, rng))
        _wait_for_retry(client)  # the link is down: the client retries
        assert client.pending() > 0 and client.stats.retries > 0
        srv.start()
        assert client.flush(60), f"{client.pending()} alarms still queued"
        ids = _db_ids(srv.db)
        assert len(ids) == len(set(ids)) == n
        assert set(ids) == {f"uav-1-f{k:05d}" for k in range(n)}
        assert client.outbox.dead_items() == []
    finally:
        client.close()
        srv.stop()


def test_outbox_survives_its_own_restart(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    port = free_port()  # nothing listens there yet: the link is "down"
    box = tmp_path / "uav.outbox"
    c1 = GcsClient(f"http://127.0.0.1:{port}", "fs_none", box, backoff_min=0.05)
    for k in range(25):
        c1.send(_alarm(k, rng))
    time.sleep(0.3)
    c1.close()  # the UAV process stops with 25 alarms queued
    srv = live_server(tmp_path)
    srv.stop()
    srv.port = port
    srv.start()
    try:
        c2 = GcsClient(srv.url, srv.uav, box, backoff_min=0.05)
        assert c2.pending() == 25
        assert c2.flush(30)
        c2.close()
        assert sorted(_db_ids(srv.db)) == [f"uav-1-f{k:05d}" for k in range(25)]
    finally:
        srv.stop()


def test_wrong_token_is_retried_until_fixed_refusal_is_set_aside(server: LiveServer,
                                                                tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    box = tmp_path / "uav.outbox"
    bad = GcsClient(server.url, "fs_wrong", box, backoff_min=0.05)
    bad.send(_alarm(1, rng))
    _wait_for_retry(bad)
    assert bad.pending() == 1 and bad.stats.retries >= 1  # 401 keeps it queued
    bad.close()
    good = GcsClient(server.url, server.uav, box, backoff_min=0.05)
    # a payload the server refuses for its content goes to the dead table, not blocking others
    good.send_payload({"alarm_id": "bad id!", "uav_id": "uav-1", "t": 1.0}, {})
    good.send(_alarm(2, rng))
    assert good.flush(20)
    assert [a for a, _ in good.outbox.dead_items()] == ["bad id!"]
    good.close()
    assert sorted(_db_ids(server.db)) == ["uav-1-f00001", "uav-1-f00002"]


def test_non_finite_numbers_do_not_cost_the_alarm(server: LiveServer, tmp_path: Path) -> None:
    nan, inf = float("nan"), float("inf")
    det = Detection("fire", 1, (1, 1, 5, 5), 25, None, (nan, 2.0), {"f1": nan, "f2": 0.5},
                    (inf, 1.0), 3.0)
    alarm = Alarm("uav-1-nan", "uav-1", 1.0, track_id=1, position=(nan, 1.0), position_sigma=inf,
                  detections=(det,), evidence=(np.zeros((8, 8, 3), np.uint8),))
    c = GcsClient(server.url, server.uav, tmp_path / "uav.outbox")
    c.send(alarm)
    assert c.flush(20) and c.outbox.dead_items() == []
    c.close()
    s = Store(server.db)
    a = s.get_alarm("uav-1-nan")
    s.close()
    assert a is not None and a["position"] is None
    assert a["detections"][0]["features"] == {"f2": 0.5}
