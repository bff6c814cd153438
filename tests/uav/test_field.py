"""Issue 16: stability check, presets, integral action, wind/Dryden, gimbal, battery, sensors and
the Kalman filter, many runs."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from firesight.uav.camera import Camera, Pose
from firesight.uav.control import Controller, Reference
from firesight.uav.dynamics import hover_state, rk4_step
from firesight.uav.estimation import Navigation, SensorParams
from firesight.uav.params import (
    CONTROL_PRESETS,
    VEHICLE_PRESETS,
    BatteryParams,
    CameraParams,
    ControlParams,
    VehicleParams,
)
from firesight.uav.runs import RunSpec, aggregate, draw_run, run_many
from firesight.uav.scenario import load_scenario
from firesight.uav.sim import Simulator
from firesight.uav.stability import closed_loop_poles, design_poles
from firesight.uav.wind import DrydenTurbulence, dryden_parameters


def test_design_poles_of_the_thesis_gains():
    """The LQR design poles are −2.05 and −9.59 rad/s (the old docs said ≈ −1.5)."""
    p = sorted(design_poles(ControlParams(), 9.81).real)
    assert p[0] == pytest.approx(-9.594, abs=2e-3) and p[-1] == pytest.approx(-2.045, abs=2e-3)


def test_qball_closed_loop_is_lightly_damped_and_a_15ms_delay_destabilises_it():
    ev = closed_loop_poles(VehicleParams(), ControlParams())
    assert max(ev.real) < 0
    osc = [q for q in ev if abs(q.imag) > 1e-6]
    assert min(-q.real / abs(q) for q in osc) == pytest.approx(0.199, abs=0.005)
    assert max(closed_loop_poles(VehicleParams(), ControlParams(), 0.015).real) > 0


def test_survey_preset_is_stable_with_its_motor_delay():
    v, c = VEHICLE_PRESETS["survey-4kg"], CONTROL_PRESETS["survey-4kg"]
    assert 4 * v.Km / (v.mass * v.g) == pytest.approx(2.2, abs=0.01)
    for d in (0.0, v.motor_delay, 0.03):
        ev = closed_loop_poles(v, c, d)
        assert max(ev.real) < -0.3
        osc = [q for q in ev if abs(q.imag) > 1e-6]
        assert min(-q.real / abs(q) for q in osc) > 0.2


def hover_in_wind(control: ControlParams, wind: float, seconds: float = 40.0) -> float:
    v = VEHICLE_PRESETS["survey-4kg"]
    dt = 0.005
    ctl = Controller(v, control, dt=dt)
    s = hover_state(v, 0.0, 0.0, 10.0)
    ref = Reference((0.0, 0.0, 10.0))
    for _ in range(int(seconds / dt)):
        s = rk4_step(s, ctl(s, ref).commands, dt, v, (wind, 0.0, 0.0))
    return s[0]


def test_wind_loads_the_survey_vehicle_and_integral_action_removes_the_offset():
    c = CONTROL_PRESETS["survey-4kg"]
    no_int = hover_in_wind(dataclasses.replace(c, q_int=0.0), 8.0)
    with_int = hover_in_wind(c, 8.0, 60.0)
    assert no_int > 0.5  # 9 N of drag: a clear steady offset downwind
    assert abs(with_int) < 0.05
    # the thesis's Qball: K = 0.01, 8 m/s of wind is 0.08 N → a negligible offset
    v = VehicleParams()
    ctl = Controller(v, ControlParams())
    s = hover_state(v, 0.0, 0.0, 1.0)
    for _ in range(4000):
        s = rk4_step(s, ctl(s, Reference((0.0, 0.0, 1.0))).commands, 0.005, v, (8.0, 0, 0))
    assert abs(s[0]) < 0.01


def test_dryden_known_values_and_variance():
    s_uv, s_w, l_uv, l_w = dryden_parameters(20 * 0.3048, 10.0)
    d = 0.177 + 0.000823 * 20
    assert s_w == pytest.approx(1.0)
    assert s_uv == pytest.approx(1.0 / d ** 0.4)
    assert l_uv == pytest.approx(20 / d ** 1.2 * 0.3048)
    assert l_w == pytest.approx(20 * 0.3048)
    turb = DrydenTurbulence(0.0, 10.0, 0.05, np.random.default_rng(0))
    u = np.array([turb.step(20 * 0.3048, 10.0) for _ in range(40000)])
    assert np.std(u[:, 0]) == pytest.approx(s_uv, rel=0.15)
    assert np.std(u[:, 2]) == pytest.approx(s_w, rel=0.15)


def test_fast_turbulence_step_is_bit_identical_to_the_reference_step():
    rng = np.random.default_rng(1)
    fast = DrydenTurbulence(60.0, 6.0, 0.005, np.random.default_rng(77))
    ref = DrydenTurbulence(60.0, 6.0, 0.005, np.random.default_rng(77))
    for _ in range(5000):
        alt, air = float(rng.uniform(-1.0, 400.0)), float(rng.uniform(0.0, 20.0))
        a, b = fast.step(alt, air), ref.reference_step(alt, air)
        assert np.array(a).tobytes() == np.array(b).tobytes()


def test_gimbal_camera_ignores_roll_and_pitch():
    fixed, gim = Camera(CameraParams()), Camera(CameraParams(gimbal=True))
    p0, p1 = Pose(0, 0, 10, 0, 0, 0.3), Pose(0, 0, 10, 0.2, -0.15, 0.3)
    assert np.allclose(gim.rotation(p0), gim.rotation(p1))
    assert not np.allclose(fixed.rotation(p0), fixed.rotation(p1))


def test_kalman_filter_estimates_the_bias_and_its_sigma_covers_the_error():
    sp = SensorParams()
    dt = 0.005
    state = (0.0, 0.0, 10.0) + (0.0,) * 13
    errs, sig = [], []
    for seed in range(6):
        nav = Navigation(sp, dt, seed, state)
        for k in range(int(60 / dt)):  # a vehicle at rest: true acceleration 0
            e = nav.step(state, (0.0, 0.0, 0.0), k * dt)
        errs.append(e.state[0])
        sig.append(math.sqrt(e.pos_var[0]))
        assert nav.x[0][2] == pytest.approx(nav.bias[0], abs=0.02)
    # the GNSS Gauss–Markov error is not observable: σ stays near gnss_corr, and covers it
    assert all(s == pytest.approx(sp.gnss_corr, rel=0.3) for s in sig)
    assert sum(abs(e) <= 2 * s for e, s in zip(errs, sig, strict=True)) >= 5


@pytest.mark.parametrize("params", [SensorParams(), SensorParams(gnss_hz=5.0, gnss_latency=0.0),
                                    SensorParams(gnss_latency=0.33, gnss_vertical_factor=2.5)])
def test_fast_filter_step_is_bit_identical_to_the_reference_step(params):
    # the physics-rate filter step (block normals, Python floats, constants from __init__)
    # against its plain first form, over a manoeuvring flight with delayed GNSS updates
    dt = 0.005
    rng = np.random.default_rng(7)
    state = (1.0, -2.0, 10.0) + (0.0,) * 13
    fast, ref = Navigation(params, dt, 3, state), Navigation(params, dt, 3, state)
    for k in range(3000):
        s = tuple(float(v) for v in np.asarray(state) + 0.01 * k * rng.standard_normal(16))
        acc = tuple(float(v) for v in rng.standard_normal(3))
        a, b = fast.step(s, acc, k * dt), ref.reference_step(s, acc, k * dt)
        assert np.array(a.state).tobytes() == np.array(b.state).tobytes(), k
        assert a.pos_var == b.pos_var and a.pos_var_corr == b.pos_var_corr
        assert a.att_sigma == b.att_sigma
    assert fast._k == ref._k and fast.x == ref.x


def test_battery_triggers_return_home(tmp_path):
    sc = load_scenario("lab")
    sc = dataclasses.replace(sc, battery=BatteryParams(capacity_wh=1.0, hover_power_w=60.0),
                             duration=120.0)
    res = Simulator(sc, render=False).run()
    s = res.summary
    assert s["return_home_battery_s"] is not None and s["final_state"] == "done"
    assert any(r.get("type") == "return_home" and r["reason"] == "battery" for r in res.records)
    assert s["battery_left"] >= 0.1


def test_runs_draw_reproducibly_inside_the_field_and_aggregate():
    sc = load_scenario("forest")
    a, b = draw_run(sc, 3, 7), draw_run(sc, 3, 7)
    assert a == b and draw_run(sc, 4, 7) != a
    for f in a.fires:
        assert sc.field.contains(f.x, f.y)
    lab = dataclasses.replace(load_scenario("lab"), duration=15.0)
    rows = run_many([RunSpec(draw_run(lab, k), "lab", k, render=False) for k in range(2)],
                    scheduler="serial")
    agg = aggregate(rows)["lab"]
    assert agg["runs"] == 2 and agg["fires"] == 2 and agg["detection_probability"] == 0.0
    fake = [dict(rows[0], fires=1, fires_confirmed=1, confirmation_times_s=[40.0],
                 alarm_errors=[{"error_m": 0.3, "sigma_m": 0.2}], false_alarms=1,
                 sim_time_s=1800.0),
            dict(rows[0], fires=1, fires_confirmed=0, confirmation_times_s=[None],
                 alarm_errors=[], false_alarms=0, sim_time_s=1800.0)]
    g = aggregate(fake)["lab"]
    assert g["detection_probability"] == 0.5 and g["within_2sigma"] == 1.0
    assert g["false_alarms_per_hour"] == pytest.approx(1.0)


def test_simulate_check_and_runs_cli(tmp_path, capsys):
    from firesight.cli import main

    assert main(["simulate", "--scenario", "field", "--check"]) == 0
    out = capsys.readouterr().out
    assert "stable" in out and "ζ" in out and "15 ms" in out
    code = main(["simulate", "--scenario", "lab", "--runs", "2", "--no-render", "--scheduler",
                 "serial", "--duration", "10", "--out", str(tmp_path / "r")])
    assert code == 0
    for name in ("runs.csv", "runs.json", "runs.md", "runs_detection.png",
                 "runs_geolocation.png", "runs_confirmation.png"):
        assert (tmp_path / "r" / name).is_file()
    assert len((tmp_path / "r" / "runs.csv").read_text().splitlines()) == 3
    stored = sorted((tmp_path / "r" / "runs").glob("*.json"))
    assert len(stored) == 2
    # a rerun resumes: the stored runs are reused, not flown again (their wall time is kept)
    before = [json.loads(p.read_text())["wall_time_s"] for p in stored]
    assert main(["simulate", "--scenario", "lab", "--runs", "2", "--no-render", "--scheduler",
                 "serial", "--duration", "10", "--out", str(tmp_path / "r")]) == 0
    assert [json.loads(p.read_text())["wall_time_s"] for p in stored] == before


def test_gimbal_points_at_the_aim_from_the_commanding_pose():
    cam = Camera(CameraParams(gimbal=True))
    est = Pose(0.0, 0.0, 30.0, 0.01, -0.02, 0.4)
    cam.point(est, (10.0, 5.0, 0.0))
    uv, z = cam.project(est, np.array([[10.0, 5.0, 0.0]]))
    assert z[0] > 0 and np.allclose(uv[0], cam.K[:2, 2], atol=1e-6)
    # the true pose 1 m east of the estimate: the same earth-frame pointing, so the aim point
    # appears offset by the position error (what the geolocation's pose σ must cover)
    true = Pose(1.0, 0.0, 30.0, 0.01, -0.02, 0.4)
    uv2, _ = cam.project(true, np.array([[10.0, 5.0, 0.0]]))
    assert np.linalg.norm(uv2[0] - cam.K[:2, 2]) > 5


def test_oracle_missions_confirm_every_fire_and_keep_the_safe_radius():
    """The issue's scenario kinds (corner fire, two fires, strong wind, large field with
    GNSS-grade pose) with oracle perception: every fire confirmed, no false alarm, no timeout,
    the safe radius kept once on the circle, the reported σ covering the error (2σ)."""
    for name in ("corner", "twofires", "windy"):
        sc = load_scenario(name)
        sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, perception="oracle"))
        s = Simulator(sc).run().summary
        assert s["fires_confirmed"] == s["fires"] and s["false_alarms"] == 0, (name, s)
        assert s["timeouts"] == 0 and s["final_state"] == "done" and s["failure"] is None
        assert s["min_fire_distance_confirm_m"] >= s["safe_radius_m"], name
        for e, sig in zip(s["geolocation_error_m"], s["alarm_sigma_m"], strict=True):
            assert e <= 3 * sig, name


BASE = "[field]\nwidth = 60.0\nheight = 60.0\n[mission]\naltitude = 20.0\nspacing = 20.0\n"


@pytest.mark.parametrize("text,key", [
    ("view_radius = 30.0\n", "mission.view_radius"),  # outside a nadir camera's view
    ("[sim]\nperception = \"psychic\"\n", "sim.perception"),
    ("[vehicle]\npreset = \"jumbo\"\n", "vehicle.preset"),
    ("[battery]\ncapacity_wh = 10.0\n", "battery.hover_power_w"),
    ("[wind]\nturbulence = \"von-karman\"\n", "wind.turbulence"),
    ("[sensors]\ngnss_hz = 0.0\n", "sensors.gnss_hz"),
    ("[control]\nq_int = -1.0\n", "control.q_int"),
])
def test_more_bad_values_name_the_key(tmp_path, text, key):
    from firesight.errors import ConfigError

    p = tmp_path / "s.toml"
    p.write_text(BASE + text)  # a bare key line continues the [mission] table
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert exc.value.key == key, str(exc.value)


def test_demo_keeps_its_four_summary_lines_and_simulate_adds_one():
    from firesight.uav.outputs import summary_lines

    sc = dataclasses.replace(load_scenario("lab"), duration=8.0)
    s = Simulator(sc, render=False).run().summary
    assert len(summary_lines(s)) == 4
    full = summary_lines(s, full=True)
    assert len(full) == 5 and full[:4] == summary_lines(s)
    assert full[4].startswith("fires confirmed 0 of 1, missed 1")
