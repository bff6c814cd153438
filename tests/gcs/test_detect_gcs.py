"""``firesight detect --gcs URL --token T`` end to end: a synthetic fire clip → one alarm per
alarmed track on a real ground-station process, with its evidence image."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from firesight.cli import main
from firesight.gcs.sink import AlarmSink, evidence_image
from firesight.gcs.store import Store
from firesight.io.sinks import write_png
from firesight.synth import render_clip
from firesight.types import Detection

from .conftest import LiveServer


def test_detect_posts_alarms(server: LiveServer, tmp_path: Path) -> None:
    clip = render_clip(n_frames=30, size=(96, 160), fire_start=2)
    folder = tmp_path / "clip"
    folder.mkdir()
    for k, img in enumerate(clip.frames):
        write_png(folder / f"{k + 1:04d}.png", img)
    out = tmp_path / "out"
    code = main(["detect", str(folder), "--out", str(out), "--no-video", "--no-progress",
                 "--gcs", server.url, "--token", server.uav, "--uav-id", "uav-1"])
    assert code == 0
    s = Store(server.db)
    alarms = s.list_alarms()
    assert alarms, "the synthetic fire raised no alarm at the ground station"
    ids = [a["alarm_id"] for a in alarms]
    assert len(ids) == len(set(ids))
    assert len({a["track_id"] for a in alarms}) == len(alarms)  # one alarm per track
    a = s.get_alarm(ids[0])
    assert s.count_incidents() == 1  # all track fragments of the one fire: one incident
    assert s.list_incidents()[0]["n_alarms"] == len(alarms)
    s.close()
    assert a is not None and a["uav_id"] == "uav-1" and len(a["images"]) == 1
    assert (a["images"][0]["width"], a["images"][0]["height"]) == (160, 96)
    x, y, w, h = a["detections"][0]["bbox"]
    assert x + w <= 160 and y + h <= 96
    # the fire region of the truth mask overlaps the reported box
    truth = clip.masks[-1]
    assert truth[y:y + h, x:x + w].any()
    # a rerun without the server: the alarms stay queued in the outbox (not lost)
    server.stop()
    code = main(["detect", str(folder), "--out", str(tmp_path / "out2"), "--no-video",
                 "--no-progress", "--gcs", server.url, "--token", server.uav, "--gcs-wait", "1"])
    assert code == 0
    import sqlite3

    con = sqlite3.connect(tmp_path / "out2" / "gcs-outbox.sqlite")
    assert con.execute("SELECT COUNT(*) FROM items").fetchone()[0] == len(ids)
    con.close()


def test_sink_one_alarm_per_new_track_and_scaled_evidence() -> None:
    sent = []
    sink = AlarmSink(sent.append, uav_id="u1")
    from firesight.types import Frame, FrameResult

    img = np.zeros((720, 1280, 3), np.uint8)
    frame = Frame(img, 0, 0.0, "0000")
    d1 = Detection("fire", 1, (640, 360, 100, 50), 5000)
    d2 = Detection("fire", 2, (0, 0, 10, 10), 100)
    mask = np.zeros((720, 1280), bool)
    sink.write(FrameResult(frame, mask, (d1,), alarm=False))
    assert sent == []
    sink.write(FrameResult(frame, mask, (d1,), alarm=True))
    sink.write(FrameResult(frame, mask, (d1, d2), alarm=True))
    assert [a.track_id for a in sent] == [1, 2]
    assert sent[0].evidence[0].shape == (360, 640, 3)
    assert sent[0].detections[0].bbox == (320, 180, 50, 25)
    small, dets = evidence_image(img[:100, :200], (d2,))
    assert small.shape == (100, 200, 3) and dets == (d2,)


def test_detect_announces_over_mavlink(tmp_path: Path, store: Store) -> None:
    import socket

    from firesight.gcs.mavlink import MavlinkIngest

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    key_file = tmp_path / "mav.key"
    key_file.write_text("ab" * 32)
    ing = MavlinkIngest(f"udpin:127.0.0.1:{port}", store, key=bytes.fromhex("ab" * 32),
                        systems=[1])
    ing.start()
    try:
        clip = render_clip(n_frames=30, size=(96, 160), fire_start=2)
        folder = tmp_path / "clip"
        folder.mkdir()
        for k, img in enumerate(clip.frames):
            write_png(folder / f"{k + 1:04d}.png", img)
        code = main(["detect", str(folder), "--out", str(tmp_path / "out"), "--no-video",
                     "--no-progress", "--mavlink", f"udpout:127.0.0.1:{port}",
                     "--mavlink-key", str(key_file)])
        assert code == 0
        import time

        end = time.monotonic() + 10
        while not ing.heartbeats and time.monotonic() < end:
            time.sleep(0.05)
        assert ing.heartbeats  # HEARTBEAT of the onboard computer arrived
        # no camera pose in a plain video: no position for the camera messages, but the
        # STATUSTEXT alone raises the alarm at the station
        end = time.monotonic() + 10
        while store.count_alarms() == 0 and time.monotonic() < end:
            time.sleep(0.05)
        alarms = store.list_alarms()
        assert alarms and all(a["position"] is None for a in alarms)
        assert alarms[0]["alarm_id"].startswith("mav-1-191-T")
    finally:
        ing.stop()


def test_sink_sends_wgs84_with_an_origin() -> None:
    from firesight.gcs.geo import GeoRef
    from firesight.types import Frame, FrameResult

    sent: list = []
    g = GeoRef(42.0, -8.0)
    sink = AlarmSink(sent.append, uav_id="u1", georef=g)
    img = np.zeros((48, 64, 3), np.uint8)
    d = Detection("fire", 1, (1, 1, 5, 5), 25, None, (3.0, 3.0), {}, (120.0, 80.0), 4.0)
    nopos = Detection("fire", 2, (9, 9, 5, 5), 25)
    sink.write(FrameResult(Frame(img, 0, 0.0, "0"), np.zeros((48, 64), bool), (d, nopos), True))
    assert sent[0].geo and sent[0].position == pytest.approx(g.to_lonlat(120.0, 80.0))
    assert sent[1].position is None


@pytest.mark.parametrize("clip", ["visifire-04-forest1", "visifire-06-forest3"])
def test_real_fire_clip_makes_one_incident(server, tmp_path: Path, clip: str) -> None:  # type: ignore[no-untyped-def]
    """A real fire clip (40 frames) through ``detect --gcs``: however many track fragments the
    tracker makes, the ground station shows one incident."""
    from tests.conftest import require_data

    frames = require_data("visible-fire-video", clip, "frames")
    code = main(["detect", str(frames), "--out", str(tmp_path / "out"), "--no-video",
                 "--no-progress", "--max-frames", "40", "--gcs", server.url, "--token",
                 server.uav, "--uav-id", "uav-1"])
    assert code == 0
    s = Store(server.db)
    n_alarms, n_inc = s.count_alarms(), s.count_incidents()
    s.close()
    assert n_alarms >= 1, "the real fire raised no alarm"
    assert n_inc == 1, (n_alarms, n_inc)
