"""The spreading fire (firesight.uav.spread), its rendering and the rate-of-spread estimator
(firesight.uav.front): known answers, properties and the scenario keys."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.errors import ConfigError
from firesight.uav.camera import Camera, Pose
from firesight.uav.front import FrontObservation, estimate_spread, fit_slope, ground_hull
from firesight.uav.params import CameraParams
from firesight.uav.scenario import Wind, parse_scenario, resolve_spread
from firesight.uav.scene import Field, Fire, Scene
from firesight.uav.spread import Spread, arrival_scale, length_to_breadth


def test_length_to_breadth_known_values():
    """FBP eq. 79 at WSV = 10 km/h: 1 + 8.729·(1 − e^−0.3)^2.155 = 1.475644 (by hand:
    1 − e^−0.3 = 0.2591818, ^2.155 = 0.0544900); eq. 80 (grass): 1.1·10^0.464 = 3.2018; eq. 81."""
    assert length_to_breadth(0.0) == 1.0
    assert length_to_breadth(10.0) == pytest.approx(1.475644, abs=2e-6)
    assert length_to_breadth(10.0, grass=True) == pytest.approx(3.2018, abs=2e-4)
    assert length_to_breadth(0.5, grass=True) == 1.0
    # grows with the wind, towards 1 + 8.729
    w = np.linspace(0, 200, 50)
    lb = [length_to_breadth(x) for x in w]
    assert np.all(np.diff(lb) > 0) and lb[-1] < 1 + 8.729


@settings(max_examples=60, deadline=None)
@given(head=st.floats(0.005, 2.0), back_frac=st.floats(0.0, 1.0), lb=st.floats(1.0, 8.0),
       s=st.floats(1.0, 1000.0), phi=st.floats(0.0, 2 * math.pi))
def test_arrival_scale_is_s_on_the_ellipse(head, back_frac, lb, s, phi):
    """(S1): every point of the ellipse with head R_H·s, back R_B·s and breadth L/LB is reached
    at scale s; points inside earlier, outside later."""
    back = back_frac * head
    a = 0.5 * (head + back) * s
    c = 0.5 * (head - back) * s
    b = a / lb
    u = np.array([c + a * math.cos(phi)])
    v = np.array([b * math.sin(phi)])
    assert arrival_scale(u, v, head, back, lb)[0] == pytest.approx(s, rel=1e-9)
    inner = arrival_scale(0.5 * (u - c) + c, 0.5 * v, head, back, lb)[0]
    outer = arrival_scale(2.0 * (u - c) + c, 2.0 * v, head, back, lb)[0]
    assert inner <= s * (1 + 1e-9) and outer > s  # inf: behind a fire with no back spread


def test_spread_ellipse_known_answer():
    """R_H = 0.05, R_B = 0.01 m/s, LB = 2, s₀ = 0: after 100 s head 5 m, back 1 m, length 6 m,
    breadth 3 m, centre 2 m downwind, area π·3·1.5; flank rate (0.06)/(2·2) (eq. 89)."""
    sp = Spread(0.05, 0.01, 2.0, 90.0)
    c, a, b = sp.ellipse(100.0)
    assert (c, a, b) == pytest.approx((2.0, 3.0, 1.5))
    assert sp.area(100.0) == pytest.approx(math.pi * 4.5)
    assert sp.flank == pytest.approx(0.015)
    t = sp.truth()
    assert t["ros_m_s"] == 0.05 and t["radius_rate_m_s"] == pytest.approx(0.03 / math.sqrt(2))
    f = Fire(10.0, 20.0, start=5.0, spread=sp)
    assert f.center(105.0) == pytest.approx((10.0, 22.0))
    assert f.diameter(105.0) == pytest.approx(2 * math.sqrt(4.5))
    assert f.diameter(4.0) == 0.0


def test_resolve_spread_given_rate():
    """ros given: R_B = 0.2·R_H, the wind's direction, LB from the wind (eq. 79 at 3.6·speed),
    s₀ so that the start area is the disc of diameter ``size``."""
    f = resolve_spread(Fire(0.0, 0.0, size=2.0, ros=0.04), Wind(speed=10 / 3.6, direction=45))
    sp = f.spread
    assert sp is not None and sp.source == "given"
    assert (sp.head, sp.back, sp.direction) == pytest.approx((0.04, 0.008, 45.0))
    assert sp.lb == pytest.approx(1.475644, abs=2e-6)
    assert f.diameter(0.0) == pytest.approx(2.0)
    # the head advances at exactly R_H
    d = [sp.ellipse(t)[0] + sp.ellipse(t)[1] for t in (0.0, 100.0)]
    assert d[1] - d[0] == pytest.approx(4.0)


@pytest.mark.parametrize("fire, key", [
    ({"ros": -0.1}, "fires[0].ros"),
    ({"ros": 0.1, "fuel": "C2"}, "fires[0].ros"),
    ({"ros": 0.1, "back_ros": 0.2}, "fires[0].back_ros"),
    ({"ros": 0.1, "lb": 0.5}, "fires[0].lb"),
    ({"ros": 0.1, "residence": 0.0}, "fires[0].residence"),
    ({"ros": 0.1, "growth": 0.01}, "fires[0].growth"),
    ({"ros": 0.1, "spread_direction": 400.0}, "fires[0].spread_direction"),
    ({"lb": 2.0}, "fires[0].lb"),
    ({"fuel": "Z9"}, "fires[0].fuel"),
    ({"ros": "fast"}, "fires[0].ros"),
])
def test_bad_spread_keys_name_the_key(fire, key):
    data = {"field": {"width": 20.0, "height": 20.0}, "fires": [{"x": 5.0, "y": 5.0, **fire}]}
    with pytest.raises(ConfigError) as e:
        parse_scenario(data)
    assert e.value.key == key


def test_fuel_without_the_extra_is_a_config_error(monkeypatch):
    """Without cffdrs-fire a fuel type is an error naming the key and the extra."""
    import builtins

    real = builtins.__import__

    def no_cffdrs(name, *a, **k):
        if name.startswith("cffdrs"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_cffdrs)
    data = {"field": {"width": 20.0, "height": 20.0},
            "fires": [{"x": 5.0, "y": 5.0, "fuel": "C2"}]}
    with pytest.raises(ConfigError) as e:
        parse_scenario(data)
    assert e.value.key == "fires[0].fuel" and "firesight[spread]" in str(e.value)


def test_fuel_rates_come_from_the_fbp_system():
    """With the extra: head/back rates are FBP's hros/bros (m/min → m/s) for the scenario wind
    (towards 30° CCW from east = blowing from compass 240°), the spread direction from raz."""
    pytest.importorskip("cffdrs.cffbps", reason="optional extra firesight[spread] not installed")
    from cffdrs.cffbps import FBP

    f = resolve_spread(Fire(0.0, 0.0, size=2.0, fuel="C2", ffmc=88.0, bui=40.0),
                       Wind(speed=4.0, direction=30.0))
    fbp = FBP()
    fbp.initialize(fuel_type="C2", wx_date=20240716, lat=50.0, long=-100.0, elevation=300.0,
                   slope=0.0, aspect=0.0, ws=14.4, wd=240.0, ffmc=88.0, bui=40.0,
                   out_request=["hros", "bros"])
    hros, bros = (float(np.asarray(v).ravel()[0]) for v in fbp.runFBP())
    sp = f.spread
    assert sp is not None and sp.source == "fbp:C2"
    assert sp.head == pytest.approx(hros / 60) and sp.back == pytest.approx(bros / 60)
    assert sp.head > sp.back > 0
    assert sp.direction == pytest.approx(30.0, abs=1e-6)
    assert sp.lb == pytest.approx(length_to_breadth(14.4))


def _scene(fire: Fire) -> tuple[Scene, Scene, Camera]:
    field = Field(0.0, 0.0, 40.0, 40.0)
    with_fire = Scene(field, (fire,), ground="lab", seed=2, noise=0.0, px_per_m=40.0)
    without = Scene(field, (), ground="lab", seed=2, noise=0.0, px_per_m=40.0)
    cam = Camera(CameraParams())
    return with_fire, without, cam


def test_rendered_front_covers_the_model_ellipse():
    """Seen from straight above, the pixels the fire changes (char + flames) cover the model's
    ellipse area π·a·b within 6 %, and their downwind extent is the model's head."""
    sp = Spread(0.05, 0.01, 2.0, 0.0, residence=30.0, s0=10.0)
    fire = Fire(20.0, 20.0, size=1.0, spread=sp)
    scene, ground, cam = _scene(fire)
    t = 100.0
    c, a, b = sp.ellipse(t)
    pose = Pose(20.0 + c, 20.0, 30.0)
    img, _ = scene.render(cam, pose, t)
    ref, _ = ground.render(cam, pose, t)
    # changed by more than half the char/floor contrast (≈ 200 summed over R, G, B): pixels at
    # least half covered, not the one-pixel anti-aliased fringe
    changed = np.abs(img.astype(int) - ref.astype(int)).sum(axis=2) > 100
    m_per_px = cam.center(pose)[2] / cam.K[0, 0]
    area = changed.sum() * m_per_px ** 2
    assert area == pytest.approx(math.pi * a * b, rel=0.06)
    hull = ground_hull(changed, (0, 0, changed.shape[1], changed.shape[0]),
                       np.linalg.inv(cam.ground_homography(pose)))
    assert hull is not None
    head = hull[:, 0].max() - 20.0
    assert head == pytest.approx(sp.head * sp.scale(t), abs=0.4)
    # char behind the flames once the fire is older than the residence time
    assert (img[changed].mean(axis=0) < 200).all()


def _synthetic_fronts(head, back, lb, direction, times, noise, rng):
    sp = Spread(head, back, lb, direction, s0=20.0)
    ux, uy = sp.axis
    obs = []
    for t in times:
        c, a, b = sp.ellipse(t)
        phi = np.linspace(0, 2 * np.pi, 40, endpoint=False)
        pu = c + a * np.cos(phi) + noise * rng.standard_normal(40)
        pv = b * np.sin(phi) + noise * rng.standard_normal(40)
        shift = rng.normal(0.0, noise, 2)  # a per-frame pose error
        pts = np.column_stack([pu * ux - pv * uy, pu * uy + pv * ux]) + [30.0, 40.0] + shift
        obs.append(FrontObservation(float(t), pts))
    return sp, obs


@settings(max_examples=20, deadline=None, derandomize=True)
@given(head=st.floats(0.02, 0.2), back_frac=st.floats(0.0, 0.5), lb=st.floats(1.0, 4.0),
       direction=st.floats(0.0, 359.0), seed=st.integers(0, 2**31))
def test_estimator_recovers_a_known_rate(head, back_frac, lb, direction, seed):
    """Synthetic fronts (the model ellipse every 2 s over 150 s, 0.1 m noise on every point
    and on each frame's position — the slope's σ is ≤ 2 % of the smallest rate): the head rate
    within 5 %, its direction within 8°, the equal-area radius rate within 6 %."""
    rng = np.random.default_rng(seed)
    times = np.arange(0.0, 150.0, 2.0)
    sp, obs = _synthetic_fronts(head, back_frac * head, lb, direction, times, 0.1, rng)
    est = estimate_spread(obs)
    assert est is not None and not est.direction_given
    truth = sp.truth()
    assert est.ros == pytest.approx(truth["ros_m_s"], rel=0.05)
    if lb > 1.3:  # a round fire has no defined direction of largest growth... nearly
        assert abs((est.direction - direction + 180) % 360 - 180) < 8.0
    assert est.radius_rate == pytest.approx(truth["radius_rate_m_s"], rel=0.06)
    assert est.frames == len(times) and est.span == pytest.approx(148.0)
    given_axis = estimate_spread(obs, axis_deg=direction)
    assert given_axis is not None and given_axis.direction_given
    assert given_axis.ros == pytest.approx(truth["ros_m_s"], rel=0.05)


def test_estimator_needs_enough_data_and_drops_outliers():
    rng = np.random.default_rng(0)
    _, obs = _synthetic_fronts(0.05, 0.01, 2.0, 0.0, np.arange(0.0, 10.0, 1.0), 0.05, rng)
    assert estimate_spread(obs) is None  # 10 s < min_span
    assert estimate_spread(obs[:5], min_span=1.0) is None  # < min_frames
    t = np.arange(20.0)
    y = 0.5 * t + 3.0
    y[7] += 40.0
    slope, sigma, keep = fit_slope(t, y)
    assert slope == pytest.approx(0.5) and not keep[7] and keep.sum() == 19
    assert sigma == pytest.approx(0.0, abs=1e-9)


def test_spreading_preset_loads_without_the_extra():
    from firesight.uav.scenario import load_scenario

    sc = load_scenario("spreading")
    f = sc.fires[0]
    assert f.spread is not None and f.spread.source == "given" and f.spread.head == 0.03
    assert sc.mission.estimate_spread
    # the fire stays inside the field over the mission
    c, a, _ = f.spread.ellipse(sc.duration)
    assert a < 0.5 * min(sc.field.width, sc.field.height)
    assert dataclasses.replace(f, spread=None).diameter(10.0) == f.size


def test_segment_offsets_are_absorbed():
    """Four hovers whose fronts are shifted by a constant navigation offset each (up to 3 m,
    drifting between hovers): with the segments the rate is recovered within 5 %; fitted as
    one series the offsets corrupt it."""
    rng = np.random.default_rng(3)
    times = np.arange(0.0, 160.0, 1.0)
    sp, obs = _synthetic_fronts(0.03, 0.006, 2.0, 30.0, times, 0.05, rng)
    seg = np.minimum((times // 40).astype(int), 3)
    offsets = np.array([[0.0, 0.0], [-3.0, -2.0], [-5.0, -4.5], [-8.0, -6.0]])
    shifted = [FrontObservation(o.t, o.hull + offsets[k], int(k))
               for o, k in zip(obs, seg, strict=True)]
    est = estimate_spread(shifted)
    assert est is not None
    assert est.ros == pytest.approx(0.03, rel=0.05)
    assert abs((est.direction - 30.0 + 180) % 360 - 180) < 8.0
    merged = estimate_spread([FrontObservation(o.t, o.hull, 0) for o in shifted])
    assert merged is not None and abs(merged.ros / 0.03 - 1) > 0.35


def _small_spreading_scenario():
    """The `spreading` preset shrunk for the suite: 40 m × 40 m, half-resolution camera at
    6.25 fps (the same footprint), a faster fire, a 60-s hold."""
    from firesight.uav.scenario import load_scenario

    base = load_scenario("spreading")
    cam = dataclasses.replace(base.camera, width=376, height=291, fps=6.25)
    fire = resolve_spread(Fire(22.0, 21.0, size=3.0, ros=0.06), base.wind, "fires[0]")
    mission = dataclasses.replace(base.mission, observe_time=60.0, view_radius=12.0)
    return dataclasses.replace(base, name="spreading-small", duration=260.0,
                               field=Field(0.0, 0.0, 40.0, 40.0), fires=(fire,),
                               distractors=(), camera=cam, mission=mission)


@pytest.mark.slow
def test_end_to_end_spreading_fire_rate_of_spread_within_35_percent(tmp_path):
    """Detector in the loop, GNSS/IMU + Kalman filter, Dryden wind: the fire is confirmed and
    the summary's rate of spread (front hulls through the registered estimated pose) is within
    ±35 % of the simulated truth, and its direction within 30°."""
    from firesight.uav.sim import Simulator

    res = Simulator(_small_spreading_scenario()).run()
    s = res.summary
    assert s["fires_confirmed"] == 1 and s["false_alarms"] == 0
    (row,) = s["rate_of_spread"]
    assert row["estimate"] is not None and row["front_frames"] >= 50
    assert row["truth"]["ros_m_s"] == 0.06
    assert abs(row["ros_error_pct"]) <= 35.0, row
    assert abs(row["direction_error_deg"]) <= 30.0, row
    assert s["ros_error_pct"] == row["ros_error_pct"]
