"""LQR outer loop (39)–(41) and sliding-mode inner loops (32)–(35), (42)–(43)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.uav.control import Controller, Reference, double_integrator, lqr_gain, switch
from firesight.uav.dynamics import hover_state, rk4_step
from firesight.uav.params import CONTROL_PRESETS, VEHICLE_PRESETS, ControlParams, VehicleParams

P = VehicleParams()


def kleinman(A, B, Q, R, K0, iterations=30):
    """Kleinman's Newton iteration on the CARE, with Lyapunov solves only (independent of the
    Riccati solver): (A−BK)ᵀP + P(A−BK) + Q + KᵀRK = 0, K ← R⁻¹BᵀP."""
    K = K0
    for _ in range(iterations):
        Ac = A - B @ K
        P_ = scipy.linalg.solve_continuous_lyapunov(Ac.T, -(Q + K.T @ R @ K))
        K = np.linalg.solve(R, B.T @ P_)
    return K


@pytest.mark.parametrize("q_pos,q_vel,r", [(4.0, 1.0, 1.0), (1.0, 0.1, 10.0), (20.0, 5.0, 0.5)])
def test_lqr_gain_matches_kleinman_iteration(q_pos, q_vel, r):
    cp = ControlParams(q_pos=q_pos, q_vel=q_vel, r_att=r)
    K = lqr_gain(cp, P.g)
    A, B = double_integrator(P.g)
    Q = np.diag([q_pos, q_vel, q_pos, q_vel])
    R = np.diag([r, r])
    K0 = np.array([[1.0, 1.0, 0, 0], [0, 0, -1.0, -1.0]])  # stabilising (B has ±g)
    assert np.all(np.linalg.eigvals(A - B @ K0).real < 0)
    assert np.allclose(K, kleinman(A, B, Q, R, K0), atol=1e-9)
    # the double integrator's known closed form per axis: k_p = √(q/r)/… — check via the CARE
    kp = math.sqrt(q_pos / r)
    kv = math.sqrt(q_vel / r + 2 * kp / P.g)
    assert K[0, 0] == pytest.approx(kp, rel=1e-9)
    assert K[0, 1] == pytest.approx(kv, rel=1e-9)
    assert K[1, 2] == pytest.approx(-kp, rel=1e-9)
    assert np.all(np.linalg.eigvals(A - B @ K).real < 0)


def test_switch_functions():
    assert switch(0.05, 0.1) == pytest.approx(0.5)
    assert switch(3.0, 0.1) == 1.0 and switch(-3.0, 0.1) == -1.0
    assert switch(0.05, 0.1, "sgn") == 1.0 and switch(-1e-9, 0.1, "sgn") == -1.0
    assert switch(0.0, 0.1, "sgn") == 0.0


def fly(ctl, s, ref, seconds, force=lambda k: (0.0, 0.0, 0.0), dt=0.005):
    out = []
    for k in range(int(round(seconds / dt))):
        o = ctl(s, ref)
        s = rk4_step(s, o.commands, dt, P, force=force(k))
        out.append(s)
    return np.array(out)


@pytest.mark.parametrize("mode,bound", [("sat", 0.005), ("sgn", 0.005)])
def test_smc_tracks_an_altitude_step(mode, bound):
    ctl = Controller(P, ControlParams(switching=mode))
    traj = fly(ctl, hover_state(P, 0, 0, 1.0), Reference((0, 0, 2.0)), 8.0)
    t = np.arange(1, len(traj) + 1) * 0.005
    z = traj[:, 2]
    assert z.max() < 2.0 + 0.01  # overshoot < 1 cm
    assert np.abs(z[t > 4] - 2.0).max() < bound  # within 5 mm after 4 s
    assert np.abs(traj[:, :2]).max() < 1e-6  # no lateral coupling


@pytest.mark.parametrize("mode", ["sat", "sgn"])
def test_smc_tracks_a_yaw_step(mode):
    ctl = Controller(P, ControlParams(switching=mode))
    traj = fly(ctl, hover_state(P, 0, 0, 1.0), Reference((0, 0, 1.0), yaw=0.5), 8.0)
    t = np.arange(1, len(traj) + 1) * 0.005
    psi = traj[:, 5]
    assert psi.max() < 0.5 + 0.005
    assert np.abs(psi[t > 4] - 0.5).max() < 0.002  # within 0.002 rad after 4 s
    assert np.abs(traj[:, 2] - 1.0).max() < 5e-3  # sgn chatters by a few mm


def test_position_step_and_tilt_clipping():
    cp = ControlParams(max_tilt=0.2)
    ctl = Controller(P, cp)
    s = hover_state(P, 0, 0, 1.5)
    refs = []
    for _ in range(int(8 / 0.005)):
        o = ctl(s, Reference((2.0, -1.0, 1.5)))
        refs.append((o.theta_r, o.phi_r))
        s = rk4_step(s, o.commands, 0.005, P)
    assert np.abs(refs).max() <= 0.2 + 1e-12
    assert math.hypot(s[0] - 2.0, s[1] + 1.0) < 0.01


def test_position_loop_with_yaw_rotates_the_demand():
    ctl = Controller(P)
    s = hover_state(P, 0, 0, 1.5, psi=math.pi / 2)
    for _ in range(int(8 / 0.005)):
        o = ctl(s, Reference((1.0, 0.5, 1.5), yaw=math.pi / 2))
        s = rk4_step(s, o.commands, 0.005, P)
    assert math.hypot(s[0] - 1.0, s[1] - 0.5) < 0.01


def test_hover_under_disturbance_stays_within_10_cm_rms():
    rng = np.random.default_rng(0)
    forces = [(0.3 * math.sin(0.7 * k * 0.005) + 0.1 * rng.standard_normal(),
               0.2 + 0.1 * rng.standard_normal(), 0.05 * rng.standard_normal())
              for k in range(4000)]
    ctl = Controller(P)
    traj = fly(ctl, hover_state(P, 1, 1, 1.5), Reference((1, 1, 1.5)), 20.0,
               force=lambda k: forces[k])
    err = np.hypot(traj[:, 0] - 1, traj[:, 1] - 1)
    assert np.sqrt(np.mean(err ** 2)) < 0.1
    assert np.abs(traj[:, 2] - 1.5).max() < 0.05


_x = st.floats(-5.0, 5.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(st.lists(_x, min_size=12, max_size=12), st.lists(_x, min_size=10, max_size=10),
       st.sampled_from(["qball-x4", "survey-4kg"]), st.floats(0.05, 1.0))
def test_inlined_controller_is_bit_identical_to_the_reference_form(s12, r10, preset, tilt):
    # the physics-rate controller inlines switch(), unmix() and the saturation: the same
    # operations in the same order as reference_call (clipped tilts, saturated commands and the
    # LQI integrator included), so the same bits, for several steps in a row
    veh = VEHICLE_PRESETS[preset]
    cp = dataclasses.replace(CONTROL_PRESETS[preset], max_tilt=tilt)
    fast, ref_ctl = Controller(veh, cp, dt=0.005), Controller(veh, cp, dt=0.005)
    s = (*s12, 1.0, 2.0, 3.0, 4.0)
    ref = Reference(tuple(r10[:3]), tuple(r10[3:6]), tuple(r10[6:9]), r10[9])
    for _ in range(3):
        a, b = fast(s, ref), ref_ctl.reference_call(s, ref)
        assert np.array(dataclasses.astuple(a)[0] + dataclasses.astuple(a)[1:]).tobytes() == \
            np.array(dataclasses.astuple(b)[0] + dataclasses.astuple(b)[1:]).tobytes()
        assert fast.integral == ref_ctl.integral
        s = (s[0] + 0.1, *s[1:])


def test_sgn_switching_takes_the_reference_form():
    cp = ControlParams(switching="sgn")
    ctl = Controller(P, cp)
    s = hover_state(P, 0.0, 0.0, 1.0)
    ref = Reference((0.2, -0.1, 1.3))
    assert ctl(s, ref) == ctl.reference_call(s, ref)
    assert ctl(s, ref).u_z != Controller(P, ControlParams())(s, ref).u_z
