"""Model (26)–(28) and the RK4 integrator."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from firesight.uav.dynamics import (
    derivative,
    hover_state,
    mix,
    mixer_matrix,
    rk4_step,
    rk4_step_generic,
    thrusts_to_commands,
    unmix,
)
from firesight.uav.params import VEHICLE_PRESETS, VehicleParams

P = VehicleParams()


def test_rk4_matches_solve_ivp_with_tight_tolerances():
    # a tumbling, climbing flight under constant unequal commands (smooth: no saturation change)
    s0 = (0.0, 0.0, 1.0, 0.1, -0.05, 0.2, 0.3, -0.2, 0.1, 0.2, -0.1, 0.05, 3.0, 3.6, 3.2, 3.5)
    uc = (0.031, 0.029, 0.030, 0.0295)
    wind = (0.5, -0.3, 0.0)

    def f(_t, y):
        return derivative(y, uc, P, wind)

    ref = solve_ivp(f, (0.0, 2.0), s0, method="DOP853", rtol=1e-12, atol=1e-12)
    s = s0
    dt = 0.005
    for _ in range(400):
        s = rk4_step(s, uc, dt, P, wind)
    err = np.abs(np.array(s) - ref.y[:, -1])
    assert err.max() < 1e-7, err
    # and the error is 4th order: halving dt shrinks it ~16×
    s2 = s0
    for _ in range(200):
        s2 = rk4_step(s2, uc, 2 * dt, P, wind)
    err2 = np.abs(np.array(s2) - ref.y[:, -1]).max()
    assert 8 < err2 / err.max() < 32


def test_hover_is_an_equilibrium():
    s = hover_state(P, 1.0, -2.0, 1.5, psi=0.3)
    uc = (P.hover_command,) * 4
    assert np.allclose(derivative(s, uc, P), 0.0, atol=1e-12)
    for _ in range(2000):
        s = rk4_step(s, uc, 0.005, P)
    assert np.allclose(s, hover_state(P, 1.0, -2.0, 1.5, psi=0.3), atol=1e-9)


def test_free_fall_and_vertical_lift():
    s = hover_state(P, 0, 0, 10.0)
    s = s[:12] + (0.0,) * 4
    d = derivative(s, (0, 0, 0, 0), P)
    assert d[8] == pytest.approx(-P.g)
    # full throttle, motors settled: z̈ = 4·Km/m − g
    s = s[:12] + (P.Km,) * 4
    assert derivative(s, (1, 1, 1, 1), P)[8] == pytest.approx(4 * P.Km / P.mass - P.g)


def test_tilt_accelerates_as_the_hover_linearisation_36():
    s = list(hover_state(P))
    s[4] = 0.01  # pitch
    d = derivative(s, (P.hover_command,) * 4, P)
    assert d[6] == pytest.approx(P.g * 0.01, rel=1e-3)  # ẍ = gθ
    s[4], s[3] = 0.0, 0.01  # roll
    d = derivative(s, (P.hover_command,) * 4, P)
    assert d[7] == pytest.approx(-P.g * 0.01, rel=1e-3)  # ÿ = −gφ


def test_motor_first_order_lag_and_saturation():
    s = hover_state(P)[:12] + (0.0,) * 4
    # after one time constant 1/ω_m a step reaches 1 − e⁻¹ of K_m·u_c
    tau = 1.0 / P.omega_m
    n = 200
    for _ in range(n):
        s = rk4_step(s, (0.02,) * 4, tau / n, P)
    assert s[12] == pytest.approx(P.Km * 0.02 * (1 - np.exp(-1)), rel=1e-6)
    # commands are saturated to [0, 1]
    s = hover_state(P)
    assert derivative(s, (1.7, -0.5, 1.0, 0.0), P) == derivative(s, (1.0, 0.0, 1.0, 0.0), P)
    assert thrusts_to_commands(P, (-3.0, 500.0, 12.0, 0.0)) == (0.0, 1.0, 0.1, 0.0)


def test_mixer_matrix_is_27():
    L, c = P.arm, P.Cm
    want = np.array([[1, 1, 1, 1], [L, -L, 0, 0], [0, 0, L, -L], [c, c, -c, -c]])
    assert np.allclose(mixer_matrix(P), want)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-50, 50), min_size=4, max_size=4))
def test_mixer_inversion(u):
    demands = mix(P, u)
    assert np.allclose(demands, mixer_matrix(P) @ np.array(u))
    assert np.allclose(unmix(P, *demands), u, atol=1e-9)
    assert np.allclose(np.linalg.inv(mixer_matrix(P)) @ np.array(demands), unmix(P, *demands))


_f = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(st.lists(_f, min_size=12, max_size=12), st.lists(st.floats(0.0, 60.0), min_size=4,
                                                         max_size=4),
       st.lists(st.floats(-0.5, 1.5), min_size=4, max_size=4), st.lists(_f, min_size=3,
                                                                       max_size=3),
       st.lists(_f, min_size=3, max_size=3), st.sampled_from([0.005, 0.0025, 0.01]),
       st.sampled_from(sorted(VEHICLE_PRESETS)))
def test_unrolled_rk4_is_bit_identical_to_the_textbook_form(s12, thrusts, uc, wind, force, dt,
                                                             preset):
    # the simulator's unrolled step performs the same floating-point operations as four calls
    # of derivative(): equal to the last bit, for any state, saturated commands, wind and force
    s = (*s12, *thrusts)
    p = VEHICLE_PRESETS[preset]
    got = rk4_step(s, uc, dt, p, tuple(wind), tuple(force))
    want = rk4_step_generic(s, uc, dt, p, tuple(wind), tuple(force))
    assert np.array(got).tobytes() == np.array(want).tobytes()  # bits, also of ±0.0
    assert all(type(v) is float for v in got)
