"""Mission state machine (spec §9): search → confirmation → alarm / rejected → search resumes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firesight.errors import ConfigError
from firesight.types import Alarm, Detection
from firesight.uav.geo import GeoEstimate
from firesight.uav.mission import Mission, MissionParams, Sighting, State
from firesight.uav.planner import lawnmower
from firesight.uav.scene import Field

FIELD = Field(0, 0, 4, 4)


def sighting(x, y, area, track=1):
    det = Detection("fire", track, (10, 10, 20, 20), 300)
    return Sighting(det, GeoEstimate(x, y, ((1e-4, 0.0), (0.0, 1e-4))), area)


def run(mission, fire, flicker, seconds=200.0, dt=0.02, frame_every=5, see=1.0, stop=None):
    """A perfect vehicle (always at its reference) and a detector that reports the fire (with a
    flickering or a constant area) whenever it is within ``see`` metres horizontally."""
    pos = (0.0, 0.0, 0.0)
    vel = (0.0, 0.0, 0.0)
    k = 0
    t = 0.0
    while t < seconds and not mission.done:
        t = k * dt
        mission.step(t, pos, vel)
        ref = mission.reference(t)
        pos, vel = ref.pos, ref.vel
        if k % frame_every == 0:
            s = []
            if math.hypot(pos[0] - fire[0], pos[1] - fire[1]) < see:
                area = 0.05 * (1.0 + 0.3 * math.sin(7.0 * t)) if flicker else 0.05
                s = [sighting(fire[0] + 0.01, fire[1] - 0.01, area)]
            mission.on_frame(t, s, np.zeros((8, 8, 3), np.uint8))
        if stop is not None and stop(mission):
            break
        k += 1
    return mission


def events(m, kind):
    return [e for e in m.events if e["type"] == kind]


def test_candidate_confirmation_alarm():
    got: list[Alarm] = []
    path = lawnmower(FIELD, 1.0, 1.5, 0.3, start=(0.0, 0.0))
    m = run(Mission(path, MissionParams(), (0, 0, 0), alarm_sinks=[got.append]), (2.6, 2.3),
            flicker=True)
    states = [e["state"] for e in events(m, "state")]
    assert states[:4] == ["takeoff", "search", "confirm", "observe"]
    assert states[-2:] == ["return", "done"]
    hovers = events(m, "hover")
    views = events(m, "view")
    assert len(hovers) == 3 and len(views) == 3 and all(v["positive"] for v in views)
    # three 6-second hovers
    for h, v in zip(hovers, views, strict=True):
        assert v["t"] - h["t"] == pytest.approx(6.0, abs=0.03)
    # viewpoints at the safe distance around the candidate
    for h in hovers:
        assert math.hypot(h["target"][0] - 2.61, h["target"][1] - 2.29) == pytest.approx(0.5,
                                                                                            abs=0.02)
    assert len(got) == 1 and got[0] is m.alarms[0]
    a = got[0]
    assert a.state == "confirmed" and a.kind == "fire"
    assert a.position == pytest.approx((2.61, 2.29), abs=1e-6)
    assert a.position_sigma is not None and a.position_sigma < 0.05
    assert len(a.evidence) == 3 and len(a.detections) == 3
    assert m.confirmed_t is not None and m.candidate_t < m.confirmed_t
    # the search resumed after observation and the known fire raised no second candidate
    assert len(events(m, "candidate")) == 1
    obs = [e for e in m.events if e["type"] == "observation"]
    assert obs


def test_candidate_rejected_then_search_resumes_at_the_right_waypoint():
    path = lawnmower(FIELD, 1.0, 1.5, 0.3, start=(0.0, 0.0))
    m = Mission(path, MissionParams(revisits=0), (0, 0, 0))
    m = run(m, (2.6, 2.3), flicker=False)  # a static red thing: no flicker
    cand = events(m, "candidate")
    conf = [e for e in events(m, "state") if e["state"] == "confirm"]
    rej = events(m, "rejected")
    assert len(cand) == 1 and len(conf) == 1 and len(rej) == 1
    # rejected after the first view (every view is required)
    views = events(m, "view")
    assert len(views) == 1 and not views[0]["positive"]
    resumed = [e for e in events(m, "state") if e["state"] == "search"][1]
    assert resumed["waypoint"] == conf[0]["waypoint"]
    assert resumed["s"] == pytest.approx(conf[0]["s"])
    assert not m.alarms
    assert m.done  # finished the path without investigating the same place again


def test_a_rejected_place_is_revisited_once_on_a_later_pass():
    path = lawnmower(FIELD, 1.0, 1.5, 0.3, start=(0.0, 0.0))
    m = run(Mission(path, MissionParams(), (0, 0, 0)), (2.6, 2.3), flicker=False)
    cand = events(m, "candidate")
    assert len(cand) == 2 and len(events(m, "rejected")) == 2
    assert "revisit" not in cand[0] and cand[1]["revisit"] is True
    # the revisit comes from a later pass: the search moved on by ≥ revisit_gap (2 spacings)
    s_conf = [e["s"] for e in events(m, "state") if e["state"] == "confirm"]
    assert s_conf[1] - s_conf[0] >= 2.0
    assert m.done and not m.alarms


def test_rejoin_flies_back_to_where_the_search_left_off():
    path = lawnmower(FIELD, 1.0, 1.5, 0.3, start=(0.0, 0.0))
    m = Mission(path, MissionParams(), (0, 0, 0))
    m = run(m, (2.6, 2.3), flicker=False,
            stop=lambda mm: mm.phase is State.REJOIN)
    s_left = [e for e in events(m, "state") if e["state"] == "confirm"][0]["s"]
    target, _ = path.sample(s_left)
    assert np.allclose(m._leg.b, target, atol=1e-3)  # the event rounds s to 1 mm
    assert m.waypoint_index == path.segment(s_left)


def test_two_of_three_views_confirm_when_required():
    path = lawnmower(FIELD, 1.0, 1.5, 0.3, start=(0.0, 0.0))
    p = MissionParams(views_required=2, flicker_min=0.0, view_radius=0.9)
    m = run(Mission(path, p, (0, 0, 0)), (2.6, 2.3), flicker=False, see=1.0)
    assert len(m.alarms) == 1


def test_no_detections_no_candidates():
    path = lawnmower(FIELD, 1.0, 1.5, 0.3, start=(0.0, 0.0))
    m = run(Mission(path, MissionParams(), (0, 0, 0)), (100.0, 100.0), flicker=True)
    assert m.done and not m.alarms and not events(m, "candidate")
    assert [e["state"] for e in events(m, "state")] == ["takeoff", "search", "return", "done"]


def test_small_sightings_are_ignored():
    path = lawnmower(FIELD, 1.0, 1.5, 0.3, start=(0.0, 0.0))
    m = Mission(path, MissionParams(min_area_m2=0.2), (0, 0, 0))
    m = run(m, (2.6, 2.3), flicker=True)
    assert not events(m, "candidate")


@pytest.mark.parametrize("key,value", [("views_required", 4), ("n_views", 0), ("speed", -1.0),
                                       ("hover_time", 0.0), ("view_min_fraction", 1.5)])
def test_bad_mission_params_name_the_key(key, value):
    with pytest.raises(ConfigError, match=f"mission.{key}"):
        MissionParams(**{key: value})


def test_ground_station_client_plugs_in_as_an_alarm_sink(tmp_path):
    """``firesight.gcs.client.GcsClient`` is a callable alarm sink: the confirmed alarm is queued
    durably in its outbox (not started here: no server needed)."""
    gcs = pytest.importorskip("firesight.gcs.client")
    client = gcs.GcsClient("http://127.0.0.1:9", "t0ken", tmp_path / "outbox.sqlite", start=False)
    try:
        path = lawnmower(FIELD, 1.0, 1.5, 0.3, start=(0.0, 0.0))
        m = run(Mission(path, MissionParams(), (0, 0, 0), alarm_sinks=[client]), (2.6, 2.3),
                flicker=True)
        assert len(m.alarms) == 1
        assert client.pending() == 1
        payload, _ = gcs.alarm_payload(m.alarms[0])
        assert payload["position"] == pytest.approx([2.61, 2.29], abs=1e-6)
    finally:
        client.close()
