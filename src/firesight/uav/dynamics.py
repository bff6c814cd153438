"""Quadrotor model (26), mixer (27), first-order motors (28) and a fixed-step RK4 integrator.

State vector (16 floats, earth frame ENU, z up, angles in rad)::

    0–2  x, y, z            3–5  φ (roll), θ (pitch), ψ (yaw)
    6–8  ẋ, ẏ, ż            9–11 φ̇, θ̇, ψ̇
    12–15 u1 … u4           motor thrusts [N] (the outputs of (28))

Written with scalar ``math`` on tuples, not NumPy: at 16 states the array overhead would cost
more than the arithmetic, and the simulator must run ≥ 50× real time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .params import VehicleParams

__all__ = [
    "N_STATE",
    "mixer_matrix",
    "mix",
    "unmix",
    "thrusts_to_commands",
    "derivative",
    "rk4_step",
    "rk4_step_generic",
    "hover_state",
]

N_STATE = 16


def mixer_matrix(p: VehicleParams) -> np.ndarray:
    """The 4×4 matrix of (27): ``[u_z, u_θ, u_φ, u_ψ]ᵀ = M·[u1, u2, u3, u4]ᵀ``."""
    L, c = p.arm, p.Cm
    return np.array([[1.0, 1.0, 1.0, 1.0],
                     [L, -L, 0.0, 0.0],
                     [0.0, 0.0, L, -L],
                     [c, c, -c, -c]])


def mix(p: VehicleParams, thrusts: Sequence[float]) -> tuple[float, float, float, float]:
    """(27): motor thrusts ``u1..u4`` [N] → ``(u_z, u_θ, u_φ, u_ψ)`` (lift [N], torques [N·m])."""
    u1, u2, u3, u4 = thrusts
    L, c = p.arm, p.Cm
    return (u1 + u2 + u3 + u4, L * (u1 - u2), L * (u3 - u4), c * (u1 + u2 - u3 - u4))


def unmix(p: VehicleParams, u_z: float, u_theta: float, u_phi: float,
          u_psi: float) -> tuple[float, float, float, float]:
    """Inverse of (27) in closed form: ``(u_z, u_θ, u_φ, u_ψ)`` → motor thrusts ``u1..u4`` [N]."""
    a = 0.25 * u_z
    b = 0.25 * u_psi / p.Cm
    dth = 0.5 * u_theta / p.arm
    dph = 0.5 * u_phi / p.arm
    return (a + b + dth, a + b - dth, a - b + dph, a - b - dph)


def thrusts_to_commands(p: VehicleParams, thrusts: Sequence[float]) -> tuple[float, ...]:
    """PWM commands ``u_ci`` holding ``thrusts`` in steady state of (28), saturated to [0, 1]."""
    k = 1.0 / p.Km
    return tuple(min(1.0, max(0.0, t * k)) for t in thrusts)


def _consts(p: VehicleParams) -> tuple[float, ...]:
    return (1.0 / p.mass, p.K1, p.K2, p.K3, p.g, p.K4, p.K5, p.K6, 1.0 / p.Ix, 1.0 / p.Iy,
            1.0 / p.Iz, p.omega_m, p.Km, p.arm, p.Cm)


def _clip01(uc: Sequence[float]) -> tuple[float, float, float, float]:
    c1, c2, c3, c4 = uc
    return (0.0 if c1 < 0.0 else (1.0 if c1 > 1.0 else c1),
            0.0 if c2 < 0.0 else (1.0 if c2 > 1.0 else c2),
            0.0 if c3 < 0.0 else (1.0 if c3 > 1.0 else c3),
            0.0 if c4 < 0.0 else (1.0 if c4 > 1.0 else c4))


def _f(s: Sequence[float], c: tuple[float, float, float, float], k: tuple[float, ...],
       wind: tuple[float, float, float], force: tuple[float, float, float]) -> tuple[float, ...]:
    """(26)–(28) with pre-clipped commands ``c`` and the constants of :func:`_consts`."""
    im, k1, k2, k3, g, k4, k5, k6, iix, iiy, iiz, wm, km, L, cm = k
    phi, th, psi = s[3], s[4], s[5]
    vx, vy, vz = s[6], s[7], s[8]
    p_, q_, r_ = s[9], s[10], s[11]
    u1, u2, u3, u4 = s[12], s[13], s[14], s[15]
    uz = u1 + u2 + u3 + u4
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(th), math.cos(th)
    sp, cp = math.sin(psi), math.cos(psi)
    return (
        vx, vy, vz, p_, q_, r_,
        ((sp * sf + cp * st * cf) * uz - k1 * (vx - wind[0]) + force[0]) * im,
        ((sp * st * cf - cp * sf) * uz - k2 * (vy - wind[1]) + force[1]) * im,
        (ct * cf * uz - k3 * (vz - wind[2]) + force[2]) * im - g,
        (L * (u3 - u4) - k4 * p_) * iix,
        (L * (u1 - u2) - k5 * q_) * iiy,
        (cm * (u1 + u2 - u3 - u4) - k6 * r_) * iiz,
        wm * (km * c[0] - u1), wm * (km * c[1] - u2), wm * (km * c[2] - u3),
        wm * (km * c[3] - u4),
    )


def derivative(
    s: Sequence[float],
    uc: Sequence[float],
    p: VehicleParams,
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
    force: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[float, ...]:
    """Time derivative of the 16-state vector under PWM commands ``uc`` (each clipped to [0, 1]).

    ``ẍ, ÿ, z̈`` and ``φ̈, θ̈, ψ̈`` are (26) with ``(u_z, u_θ, u_φ, u_ψ)`` from the mixer (27) applied
    to the motor thrusts; ``u̇_i = ω_m·(K_m·sat(u_ci) − u_i)`` is (28). Translational drag acts
    on the air-relative velocity ``v − wind``; ``force`` is an extra earth-frame force [N] (gusts,
    disturbance tests). With zero wind and force this is exactly (26)–(28).
    """
    return _f(s, _clip01(uc), _consts(p), wind, force)


_CACHE: dict[int, tuple[VehicleParams, tuple[float, ...]]] = {}


def rk4_step_generic(
    s: Sequence[float],
    uc: Sequence[float],
    dt: float,
    p: VehicleParams,
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
    force: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[float, ...]:
    """:func:`rk4_step` written as the textbook four calls of :func:`derivative` — the
    reference the unrolled step is tested against (bit-identical)."""
    k1 = derivative(s, uc, p, wind, force)
    h = 0.5 * dt
    k2 = derivative([a + h * b for a, b in zip(s, k1)], uc, p, wind, force)  # noqa: B905
    k3 = derivative([a + h * b for a, b in zip(s, k2)], uc, p, wind, force)  # noqa: B905
    k4 = derivative([a + dt * b for a, b in zip(s, k3)], uc, p, wind, force)  # noqa: B905
    d6 = dt / 6.0
    return tuple(a + d6 * (b1 + b2 + b2 + b3 + b3 + b4)
                 for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4))  # noqa: B905


def rk4_step(
    s: Sequence[float],
    uc: Sequence[float],
    dt: float,
    p: VehicleParams,
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
    force: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[float, ...]:
    """One classical fourth-order Runge–Kutta step of :func:`derivative` (commands held).

    Unrolled on scalars (the simulator's hottest function): the four stages of (26)–(28) in
    one loop, positions left out of the intermediate stages (no derivative depends on them),
    the weighted sum ``k1 + 2·k2 + 2·k3 + k4`` accumulated in the order of
    :func:`rk4_step_generic` — the same floating-point operations, so the same bits
    (tests/uav/test_dynamics.py)."""
    hit = _CACHE.get(id(p))
    if hit is None or hit[0] is not p:
        hit = (p, _consts(p))
        _CACHE[id(p)] = hit
    im, kx, ky, kz, g, kp, kq, kr, iix, iiy, iiz, wm, km, L, cm = hit[1]
    c1, c2, c3, c4 = _clip01(uc)
    kc1, kc2, kc3, kc4 = km * c1, km * c2, km * c3, km * c4
    w0, w1, w2 = wind
    f0, f1, f2 = force
    (x0, y0, z0, phi0, th0, psi0, vx0, vy0, vz0, p0, q0, r0,
     u10, u20, u30, u40) = s
    phi, th, psi, vx, vy, vz, pr, qr, rr = phi0, th0, psi0, vx0, vy0, vz0, p0, q0, r0
    u1, u2, u3, u4 = u10, u20, u30, u40
    sin, cos = math.sin, math.cos
    h = 0.5 * dt
    ax = ay = az = aphi = ath = apsi = avx = avy = avz = ap = aq = ar = 0.0
    au1 = au2 = au3 = au4 = 0.0
    for j in range(4):
        uz = u1 + u2 + u3 + u4
        sf, cf = sin(phi), cos(phi)
        st, ct = sin(th), cos(th)
        sp, cp = sin(psi), cos(psi)
        dvx = ((sp * sf + cp * st * cf) * uz - kx * (vx - w0) + f0) * im
        dvy = ((sp * st * cf - cp * sf) * uz - ky * (vy - w1) + f1) * im
        dvz = (ct * cf * uz - kz * (vz - w2) + f2) * im - g
        dp = (L * (u3 - u4) - kp * pr) * iix
        dq = (L * (u1 - u2) - kq * qr) * iiy
        dr = (cm * (u1 + u2 - u3 - u4) - kr * rr) * iiz
        du1, du2, du3, du4 = wm * (kc1 - u1), wm * (kc2 - u2), wm * (kc3 - u3), wm * (kc4 - u4)
        if j == 0:  # k1
            ax, ay, az, aphi, ath, apsi = vx, vy, vz, pr, qr, rr
            avx, avy, avz, ap, aq, ar = dvx, dvy, dvz, dp, dq, dr
            au1, au2, au3, au4 = du1, du2, du3, du4
        elif j == 3:  # + k4
            ax, ay, az = ax + vx, ay + vy, az + vz
            aphi, ath, apsi = aphi + pr, ath + qr, apsi + rr
            avx, avy, avz = avx + dvx, avy + dvy, avz + dvz
            ap, aq, ar = ap + dp, aq + dq, ar + dr
            au1, au2, au3, au4 = au1 + du1, au2 + du2, au3 + du3, au4 + du4
            break
        else:  # + k2 + k2, + k3 + k3
            ax, ay, az = ax + vx + vx, ay + vy + vy, az + vz + vz
            aphi, ath, apsi = aphi + pr + pr, ath + qr + qr, apsi + rr + rr
            avx, avy, avz = avx + dvx + dvx, avy + dvy + dvy, avz + dvz + dvz
            ap, aq, ar = ap + dp + dp, aq + dq + dq, ar + dr + dr
            au1, au2, au3, au4 = au1 + du1 + du1, au2 + du2 + du2, au3 + du3 + du3, au4 + du4 + du4
        m = dt if j == 2 else h  # the next stage's state s + m·k
        phi, th, psi = phi0 + m * pr, th0 + m * qr, psi0 + m * rr
        vx, vy, vz = vx0 + m * dvx, vy0 + m * dvy, vz0 + m * dvz
        pr, qr, rr = p0 + m * dp, q0 + m * dq, r0 + m * dr
        u1, u2, u3, u4 = u10 + m * du1, u20 + m * du2, u30 + m * du3, u40 + m * du4
    d6 = dt / 6.0
    return (x0 + d6 * ax, y0 + d6 * ay, z0 + d6 * az, phi0 + d6 * aphi, th0 + d6 * ath,
            psi0 + d6 * apsi, vx0 + d6 * avx, vy0 + d6 * avy, vz0 + d6 * avz, p0 + d6 * ap,
            q0 + d6 * aq, r0 + d6 * ar, u10 + d6 * au1, u20 + d6 * au2, u30 + d6 * au3,
            u40 + d6 * au4)


def hover_state(p: VehicleParams, x: float = 0.0, y: float = 0.0, z: float = 0.0,
                psi: float = 0.0) -> tuple[float, ...]:
    """The equilibrium at ``(x, y, z, ψ)``: at rest, level, each motor at thrust m·g/4."""
    t = p.mass * p.g / 4.0
    return (x, y, z, 0.0, 0.0, psi, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, t, t, t, t)
