"""MAVLink round trip over loopback UDP: UAV-side messages decoded into an alarm."""

from __future__ import annotations

import time

import pytest

from firesight.gcs.geo import GeoRef
from firesight.gcs.mavlink import MavlinkEmitter, MavlinkIngest, parse_status_text, status_text
from firesight.gcs.store import Store
from firesight.types import Alarm

from .conftest import free_port

KEY = bytes(range(32))


def _free_udp() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(pred, timeout: float = 10.0) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return False


def test_status_text_format() -> None:
    a = Alarm("x", "u", 1.0, state="confirmed", track_id=123456, position=(-8.123456, 42.654321),
              geo=True)
    s = status_text(a, a.position)
    assert len(s) <= 50 and s.startswith("FIRE CONFIRMED T123456")
    assert parse_status_text(s) == ("fire", "confirmed", 123456)
    assert parse_status_text("PreArm: GPS not healthy") is None


@pytest.mark.parametrize("georef", [GeoRef(42.0, -8.0), None])
def test_round_trip_udp(store: Store, georef: GeoRef | None) -> None:
    port = _free_udp()
    ing = MavlinkIngest(f"udpin:127.0.0.1:{port}", store, georef=georef, key=KEY, systems=[7])
    ing.start()
    em = MavlinkEmitter(f"udpout:127.0.0.1:{port}", system_id=7, georef=GeoRef(42.0, -8.0),
                        key=KEY)
    try:
        em.start_heartbeat(0.1)
        # UDP drops what arrives before the station listens: send once a heartbeat got through
        assert _wait(lambda: ing.heartbeats.get(7, 0) >= 1)
        cand = Alarm("ignored", "uav-7", 1.0, state="candidate", track_id=12,
                     position=(120.5, -40.25), position_sigma=4.5)
        em.send(cand, evidence_url="http://127.0.0.1:8600/evidence/12.jpg",
                uav_position=(100.0, -60.0, 55.0))
        assert _wait(lambda: store.get_alarm("mav-7-191-T12") is not None and
                     store.get_alarm("mav-7-191-T12")["evidence_urls"])
        a = store.get_alarm("mav-7-191-T12")
        assert a is not None and a["uav_state"] == "candidate" and a["track_id"] == 12
        if georef is not None:  # same origin on both ends: local metres back (degE7 ≈ 1 cm)
            assert not a["geo"]
            assert a["position"] == pytest.approx([120.5, -40.25], abs=0.02)
        else:  # no origin at the station: stored as lon/lat
            lon, lat = GeoRef(42.0, -8.0).to_lonlat(120.5, -40.25)
            assert a["geo"] and a["position"] == pytest.approx([lon, lat], abs=2e-7)
        assert a["position_sigma"] == pytest.approx(4.5)
        assert a["evidence_urls"] == ["http://127.0.0.1:8600/evidence/12.jpg"]
        # the same fire confirmed: the same alarm, escalated
        conf = Alarm("ignored", "uav-7", 2.0, state="confirmed", track_id=12,
                     position=(121.0, -40.0), position_sigma=2.0)
        em.send(conf)
        # STATUSTEXT (the state) is ingested before CAMERA_TRACKING_GEO_STATUS (the position,
        # which adds the history entry): wait for both, not just the first
        assert _wait(lambda: store.get_alarm("mav-7-191-T12")["uav_state"] == "confirmed"
                     and len(store.get_alarm("mav-7-191-T12")["history"]) >= 2)
        assert store.count_alarms() == 1
        assert len(store.get_alarm("mav-7-191-T12")["history"]) == 2  # type: ignore[index]
        assert ing.heartbeats.get(7, 0) >= 1  # the onboard computer's HEARTBEAT arrived
    finally:
        em.close()
        ing.stop()


def test_garbage_datagrams_do_not_stop_ingest(store: Store) -> None:
    import socket

    port = _free_udp()
    ing = MavlinkIngest(f"udpin:127.0.0.1:{port}", store, georef=GeoRef(42.0, -8.0), key=KEY,
                        systems=[3])
    ing.start()
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for junk in [b"\xfd\xff" * 40, b"hello", bytes(range(256))]:
                s.sendto(junk, ("127.0.0.1", port))
        em = MavlinkEmitter(f"udpout:127.0.0.1:{port}", system_id=3, georef=GeoRef(42.0, -8.0),
                            key=KEY)
        em.send(Alarm("x", "u", 1.0, track_id=1, position=(1.0, 2.0), position_sigma=1.0))
        assert _wait(lambda: store.get_alarm("mav-3-191-T1") is not None)
        em.close()
    finally:
        ing.stop()


def test_serve_with_mavlink_flag(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import httpx

    from .conftest import live_server

    port = _free_udp()
    key = tmp_path / "mav.key"
    key.write_text(KEY.hex())
    srv = live_server(tmp_path, "--mavlink", f"udpin:127.0.0.1:{port}", "--origin", "42.0,-8.0",
                      "--mavlink-key", str(key), "--mavlink-system", "5")
    try:
        em = MavlinkEmitter(f"udpout:127.0.0.1:{port}", system_id=5, georef=GeoRef(42.0, -8.0),
                            key=KEY)
        em.send(Alarm("x", "u", 1.0, state="confirmed", track_id=9, position=(50.0, 60.0),
                      position_sigma=3.0))

        def arrived() -> bool:
            # STATUSTEXT raises the alarm, the next message (CAMERA_TRACKING_GEO_STATUS) adds
            # its position: wait for both, not only for the row
            r = httpx.get(srv.url + "/api/v1/alarms/mav-5-191-T9")
            return r.status_code == 200 and r.json().get("position") is not None

        assert _wait(arrived)
        a = httpx.get(srv.url + "/api/v1/alarms/mav-5-191-T9").json()
        assert a["position"] == pytest.approx([50.0, 60.0], abs=0.02)
        em.close()
    finally:
        srv.stop()
    assert free_port() > 0


def _spoofers(port: int) -> None:
    """Unsigned, wrongly signed and unknown-system MAVLink: none may reach the store."""
    a = Alarm("x", "u", 1.0, state="confirmed", track_id=66, position=(5.0, 5.0),
              position_sigma=1.0)
    for kw in ({"system_id": 9}, {"system_id": 9, "key": bytes(32)},
               {"system_id": 4, "key": KEY}):
        em = MavlinkEmitter(f"udpout:127.0.0.1:{port}", georef=GeoRef(42.0, -8.0), **kw)
        for _ in range(3):
            em.heartbeat()
            em.send(a, uav_position=(1.0, 1.0, 50.0))
            em.conn.mav.global_position_int_send(0, 420000000, -80000000, 0, 50000, 0, 0, 0, 0)
        em.close()


def test_only_signed_messages_from_configured_systems(store: Store) -> None:
    port = _free_udp()
    ing = MavlinkIngest(f"udpin:127.0.0.1:{port}", store, georef=GeoRef(42.0, -8.0), key=KEY,
                        systems=[9])
    ing.start()
    try:
        _spoofers(port)
        time.sleep(0.5)
        assert store.count_alarms() == 0 and store.uav_tracks() == {}
        assert ing.messages == 0 and ing.heartbeats == {}
        # a replay of a signed datagram (captured off the air) is refused too
        import socket

        cap = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        cap.bind(("127.0.0.1", 0))
        cap.settimeout(5)
        em = MavlinkEmitter(f"udpout:127.0.0.1:{cap.getsockname()[1]}", system_id=9, key=KEY)
        em.heartbeat()
        datagram = cap.recv(1000)
        em.close()
        cap.close()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(datagram, ("127.0.0.1", port))
            assert _wait(lambda: ing.heartbeats.get(9, 0) == 1)
            s.sendto(datagram, ("127.0.0.1", port))  # the same bytes again
            time.sleep(0.3)
        assert ing.heartbeats[9] == 1
        # the configured system with the key gets through
        good = MavlinkEmitter(f"udpout:127.0.0.1:{port}", system_id=9, key=KEY,
                              georef=GeoRef(42.0, -8.0))
        good.send(Alarm("x", "u", 1.0, track_id=3, position=(1.0, 2.0), position_sigma=1.0))
        assert _wait(lambda: store.get_alarm("mav-9-191-T3") is not None)
        good.close()
    finally:
        ing.stop()


def test_ingest_refuses_to_run_unsigned(store: Store) -> None:
    from firesight.errors import InputError

    with pytest.raises(InputError, match="signing key"):
        MavlinkIngest("udpin:127.0.0.1:1", store)
    with pytest.raises(InputError, match="system ids"):
        MavlinkIngest("udpin:127.0.0.1:1", store, key=KEY)
