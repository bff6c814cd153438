"""Issue 16 mission logic: no dt stall, timeouts with fallbacks, the safe radius kept by the
brake / approach / arcs, viewpoints inside the geofence, ground clustering of sightings."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.types import Detection
from firesight.uav.geo import GeoEstimate
from firesight.uav.legs import PathLeg, arc_points, plan_brake, route_around, segment_distance
from firesight.uav.mission import Mission, MissionParams, Sighting, State
from firesight.uav.planner import lawnmower
from firesight.uav.scene import Field


def sighting(x, y, area, track=1):
    det = Detection("fire", track, (10, 10, 20, 20), 300)
    return Sighting(det, GeoEstimate(x, y, ((1e-4, 0.0), (0.0, 1e-4))), area)


def fly(mission, fire, seconds=300.0, dt=0.02, frame_every=5, see=1.0, lag=0.0,
        track_ids=None, record=None):
    """Point-mass vehicle following the reference (first-order lag ``lag`` s on the position,
    so it is not always exactly at rest when the reference is); the detector reports the fire
    (flickering area) whenever it is within ``see`` m. ``track_ids`` gives each frame's id."""
    pos = np.zeros(3)
    vel = np.zeros(3)
    k = 0
    frame = 0
    while k * dt < seconds and not mission.done:
        t = k * dt
        mission.step(t, pos, vel)
        ref = mission.reference(t)
        if lag > 0:
            new = pos + (np.asarray(ref.pos) - pos) * min(1.0, dt / lag)
            vel = (new - pos) / dt
            pos = new
        else:
            pos, vel = np.asarray(ref.pos, float), np.asarray(ref.vel, float)
        if record is not None:
            record.append((t, mission.phase, pos.copy()))
        if k % frame_every == 0:
            s = []
            if math.hypot(pos[0] - fire[0], pos[1] - fire[1]) < see:
                area = 0.05 * (1.0 + 0.3 * math.sin(7.0 * t))
                tid = track_ids(frame) if track_ids else 1
                s = [sighting(fire[0] + 0.01, fire[1] - 0.01, area, tid)]
            # the camera callback may come at any time: it must not disturb the control clock
            mission.on_frame(t + 0.3 * dt, s, np.zeros((4, 4, 3), np.uint8))
            frame += 1
        k += 1
    return mission


def events(m, kind):
    return [e for e in m.events if e["type"] == kind]


def test_frames_between_control_steps_do_not_stall_the_hover():
    """Issue 16 item 1: the frame callback used to reset the mission clock so the next step
    divided by dt ≈ 1e-14 s; the settle never completed. Now each hover starts settle_time
    after arrival and there are no timeouts."""
    path = lawnmower(Field(0, 0, 4, 4), 1.0, 1.5, 0.3, start=(0.0, 0.0))
    m = fly(Mission(path, MissionParams(), (0, 0, 0), fence=Field(0, 0, 4, 4)), (2.6, 2.3),
            lag=0.05)
    assert len(m.alarms) == 1
    assert not events(m, "timeout")
    assert len(events(m, "hover")) == 3
    assert m.time_in["settle"] < 3 * (1.0 + 1.0)


def test_changing_track_ids_still_make_a_candidate():
    """A fire whose tracker id changes every frame (the corner fire of the issue) is one ground
    cluster and becomes a candidate."""
    path = lawnmower(Field(0, 0, 4, 4), 1.0, 1.5, 0.3, start=(0.0, 0.0))
    m = fly(Mission(path, MissionParams(), (0, 0, 0), fence=Field(0, 0, 4, 4)), (3.8, 3.8),
            track_ids=lambda k: k)
    assert events(m, "candidate")
    assert len(m.alarms) == 1


@pytest.mark.parametrize("fire", [(3.8, 3.8), (0.2, 3.8), (2.0, 3.9), (2.6, 2.3)])
def test_safe_radius_and_geofence_kept(fire):
    """Corner, edge and interior fires: after the brake the vehicle stays ≥ the safe radius
    from the candidate (arcs, not chords) and every viewpoint and the observation point lie
    inside the field."""
    fld = Field(0, 0, 4, 4)
    p = MissionParams(view_radius=0.6)
    path = lawnmower(fld, 1.0, 1.5, 0.3, start=(0.0, 0.0))
    rec: list = []
    m = fly(Mission(path, p, (0, 0, 0), fence=fld), fire, record=rec)
    assert len(m.alarms) == 1
    cand = np.array(fire) + (0.01, -0.01)
    d = [math.hypot(q[0] - cand[0], q[1] - cand[1]) for t, ph, q in rec
         if ph in (State.APPROACH, State.SETTLE, State.HOVER, State.OBSERVE)]
    assert min(d) >= p.view_radius - 0.02
    for h in events(m, "hover"):
        assert fld.contains(*h["target"][:2])
    obs = [q for t, ph, q in rec if ph is State.OBSERVE][-1]
    assert fld.contains(obs[0], obs[1])
    assert math.hypot(obs[0] - cand[0], obs[1] - cand[1]) == pytest.approx(p.view_radius,
                                                                          abs=0.03)


def test_brake_starts_from_the_current_velocity():
    """The brake reference starts where the vehicle is, at its velocity (no jump to rest) and
    stops outside the safe circle by side-stepping when braking straight would enter it."""
    p0, v0 = np.array([0.0, 0.0, 25.0]), np.array([5.0, 0.0, 0.0])
    c, R = (14.0, 1.0), 8.0
    leg, dmin = plan_brake(p0, v0, c, R, 1.5, 3.0, 10.0)
    ref = leg.reference(10.0)
    assert np.allclose(ref.pos, p0) and np.allclose(ref.vel, v0)
    assert dmin >= R - 1e-6
    end = leg.reference(leg.t_end + 1.0)
    assert np.allclose(end.vel, 0.0)
    # braking straight at 1.5 m/s² would have come within 8 m of the candidate
    straight, d_straight = plan_brake(p0, v0, c, R, 1.5, 1.5, 10.0)
    assert d_straight < R


def test_takeoff_timeout_falls_back_to_done():
    path = lawnmower(Field(0, 0, 4, 4), 1.0, 1.5, 0.3, start=(0.0, 0.0))
    m = Mission(path, MissionParams(wait_timeout=5.0), (0, 0, 0))
    t = 0.0
    while t < 30 and not m.done:
        m.step(t, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # a vehicle that never leaves the ground
        t += 0.05
    assert m.done and m.failure == "takeoff_timeout"
    assert events(m, "timeout")[0]["phase"] == "takeoff"


def test_settle_timeout_starts_the_hover_flagged():
    """A vehicle that never comes to rest at the viewpoint (e.g. strong gusts): the hover
    starts after settle_time + wait_timeout and the view is flagged, the mission goes on."""
    path = lawnmower(Field(0, 0, 4, 4), 1.0, 1.5, 0.3, start=(0.0, 0.0))
    m = Mission(path, MissionParams(wait_timeout=3.0), (0, 0, 0), fence=Field(0, 0, 4, 4))
    t, dt = 0.0, 0.02
    while t < 200 and not m.done:
        ref = m.reference(t)
        jitter = np.array([0.3, 0.0, 0.0]) if m.phase in (State.APPROACH, State.SETTLE) else 0
        m.step(t, np.asarray(ref.pos) + jitter, ref.vel)
        m.step(t, np.asarray(ref.pos) + jitter, ref.vel)  # a repeated step is harmless
        if m.phase is State.SEARCH and math.hypot(ref.pos[0] - 2.6, ref.pos[1] - 2.3) < 1.0:
            m.on_frame(t, [sighting(2.6, 2.3, 0.05 * (1 + 0.3 * math.sin(7 * t)))])
        elif m.phase is State.HOVER:
            m.on_frame(t, [sighting(2.6, 2.3, 0.05 * (1 + 0.3 * math.sin(7 * t)))])
        t += dt
    views = events(m, "view")
    assert views and all(v.get("flags") == ["late", "unsettled"] for v in views)
    assert {e["phase"] for e in events(m, "timeout")} == {"approach", "settle"}
    assert len(m.alarms) == 1


@settings(max_examples=60, deadline=None)
@given(st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, 20),
       st.floats(0.5, 6.0))
def test_route_around_never_enters_the_circle(qx, qy, px, py, r):
    c = (0.0, 0.0)
    q, p = np.array([qx, qy, 1.0]), np.array([px, py, 2.0])
    if math.hypot(qx, qy) <= r or math.hypot(px, py) <= r:
        return
    pts = route_around(q, p, c, r)
    assert np.allclose(pts[0], q) and np.allclose(pts[-1], p)
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        assert segment_distance(a, b, c) >= r * math.cos(math.radians(1.6)) - 1e-9


def test_path_leg_is_rest_to_rest_along_an_arc():
    pts = arc_points((0.0, 0.0), 0.0, math.pi, 2.0, 2.0, 1.0, 1.0)
    leg = PathLeg(pts, 1.0, 0.0, 0.5)
    assert np.allclose(leg.reference(0.0).vel, 0.0)
    assert np.allclose(leg.reference(leg.t_end).pos, pts[-1])
    ts = np.linspace(0, leg.t_end, 200)
    r = [math.hypot(*leg.reference(t).pos[:2]) for t in ts]
    assert min(r) >= 2.0 * math.cos(math.radians(1.5)) - 1e-9


def test_leg_references_hold_python_floats_equal_to_the_numpy_arithmetic():
    # NumPy scalars in a reference would make every controller and RK4 step compute on NumPy
    # scalars (≈ 2× slower runs); the values must be those of the array arithmetic
    from firesight.uav.legs import BrakeLeg, Hold
    from firesight.uav.mission import Leg

    legs = [Leg((0.0, 0.0, 0.0), (3.0, 4.0, 1.5), 1.0, 0.0, 0.5),
            Hold(np.array([1.0, 2.0, 3.0]), 0.0),
            PathLeg(arc_points((0.0, 0.0), 0.0, 1.5, 2.0, 2.0, 1.5, 1.5), 0.5, 0.0, 0.5),
            BrakeLeg((0.0, 0.0, 2.0), (1.0, 0.5), 0.8, 0.3, 1, 0.0)]
    for leg in legs:
        for t in (0.0, 0.7, 1.9, 3.3, 50.0):
            r = leg.reference(t)
            for v in (*r.pos, *r.vel, *r.acc):
                assert type(v) is float
    # the same bits as the array form
    leg = legs[0]
    s, v, acc = leg.profile.at(0.7)
    r = leg.reference(0.7)
    assert np.array(r.pos).tobytes() == (leg.a + leg.u * s).tobytes()
    assert np.array(r.vel).tobytes() == (leg.u * v).tobytes()
    mission = Mission(lawnmower(Field(0, 0, 4, 4), 1.0, 1.5, 0.3), MissionParams())
    for k in range(400):
        mission.step(k * 0.005, (0.0, 0.0, min(1.5, k * 0.005)), (0.0, 0.0, 0.3))
        assert all(type(x) is float for x in mission.reference(k * 0.005).pos)
