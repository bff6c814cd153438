"""The thesis's combined controller (§3.2.2): LQR position loop + sliding-mode inner loops.

- Outer loop (39)–(41): LQR on the hover linearisation (36) ``ẍ = g·θ, ÿ = −g·φ``.
  **Choice (spec §8):** designed on the double integrator, state ``(x, ẋ, y, ẏ)``, input
  ``(θ_r, φ_r)``, gain from the continuous algebraic Riccati equation
  (:func:`scipy.linalg.solve_continuous_are`); the references are clipped to ``±max_tilt``.
- Inner loops (32)–(35), (42)–(43): sliding-mode control of altitude, yaw, roll and pitch on
  surfaces ``s = ė + λ·e`` with the equivalent control from the model (26) plus the switching term
  ``k·sat(s/ε)`` (boundary layer, default) or ``k·sgn(s)`` (35).
- The four demands go through the inverse mixer (27) to PWM commands saturated to [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .dynamics import thrusts_to_commands, unmix
from .params import ControlParams, VehicleParams

__all__ = ["Reference", "Controller", "ControlOutput", "double_integrator", "lqr_gain",
           "switch"]


@dataclass(frozen=True)
class Reference:
    """What the mission asks of the controller at one instant (earth frame, SI units)."""

    pos: tuple[float, float, float]
    vel: tuple[float, float, float] = (0.0, 0.0, 0.0)
    acc: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0


@dataclass(frozen=True)
class ControlOutput:
    """PWM commands and the intermediate demands (for logs and plots)."""

    commands: tuple[float, float, float, float]
    theta_r: float
    phi_r: float
    u_z: float
    u_theta: float
    u_phi: float
    u_psi: float


def double_integrator(g: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the hover model (36) for state ``(x, ẋ, y, ẏ)`` and input ``(θ, φ)``."""
    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[2, 3] = 1.0
    B = np.zeros((4, 2))
    B[1, 0] = g
    B[3, 1] = -g
    return A, B


def lqr_gain(params: ControlParams, g: float) -> np.ndarray:
    """The 2×4 LQR gain ``K = R⁻¹BᵀP`` minimising (41), ``P`` from the CARE."""
    A, B = double_integrator(g)
    Q = np.diag([params.q_pos, params.q_vel, params.q_pos, params.q_vel])
    R = np.diag([params.r_att, params.r_att])
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def lqi_gain(params: ControlParams, g: float) -> np.ndarray:
    """The 2×6 LQR gain on ``(∫x, x, ẋ, ∫y, y, ẏ)`` (integral action, ``q_int`` > 0)."""
    A = np.zeros((6, 6))
    A[0, 1] = A[1, 2] = A[3, 4] = A[4, 5] = 1.0
    B = np.zeros((6, 2))
    B[2, 0] = g
    B[5, 1] = -g
    Q = np.diag([params.q_int, params.q_pos, params.q_vel] * 2)
    R = np.diag([params.r_att, params.r_att])
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def switch(s: float, eps: float, mode: str = "sat") -> float:
    """Switching function of (34): ``sat(s/ε)`` (boundary layer) or ``sgn(s)`` (35)."""
    if mode == "sgn":
        return 1.0 if s > 0 else (-1.0 if s < 0 else 0.0)
    v = s / eps
    return 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Controller:
    """State + :class:`Reference` → motor commands (a pure function but for cached gains)."""

    def __init__(self, vehicle: VehicleParams | None = None, params: ControlParams | None = None,
                 dt: float | None = None):
        self.vehicle = vehicle or VehicleParams()
        self.params = params or ControlParams()
        self.K = lqr_gain(self.params, self.vehicle.g)
        self._k = [float(v) for v in self.K.ravel()]
        self.dt = dt
        """Control period [s]: the integrator's step (integral action only; None = frozen)."""
        self.integral = [0.0, 0.0]
        self._ki: tuple[float, float, float, float] | None = None
        if self.params.q_int > 0:
            k6 = lqi_gain(self.params, self.vehicle.g)
            # rows θ, φ; columns (∫x, x, ẋ, ∫y, y, ẏ) → the 4-state layout plus integral gains
            self._k = [float(k6[0, 1]), float(k6[0, 2]), float(k6[0, 4]), float(k6[0, 5]),
                       float(k6[1, 1]), float(k6[1, 2]), float(k6[1, 4]), float(k6[1, 5])]
            self._ki = (float(k6[0, 0]), float(k6[0, 3]), float(k6[1, 0]), float(k6[1, 3]))

    def __call__(self, s: tuple[float, ...], ref: Reference) -> ControlOutput:
        """Commands for state ``s`` (the 16-vector) and ``ref``.

        Written on local scalars with the switching function, the inverse mixer (27) and the
        saturation inlined (the controller runs at the physics rate): the same floating-point
        operations in the same order as :meth:`reference_call`, so the same bits
        (tests/uav/test_control.py)."""
        p, c = self.vehicle, self.params
        if c.switching != "sat":
            return self.reference_call(s, ref)
        g = p.g
        # outer loop: LQR on the position error, plus the reference acceleration feed-forward
        rp, rv, ra = ref.pos, ref.vel, ref.acc
        ex, evx = s[0] - rp[0], s[6] - rv[0]
        ey, evy = s[1] - rp[1], s[7] - rv[1]
        k0, k1, k2, k3, k4, k5, k6, k7 = self._k
        th0 = -(k0 * ex + k1 * evx + k2 * ey + k3 * evy) + ra[0] / g
        ph0 = -(k4 * ex + k5 * evx + k6 * ey + k7 * evy) - ra[1] / g
        ki = self._ki
        if ki is not None:
            ix, iy = self.integral
            th0 -= ki[0] * ix + ki[1] * iy
            ph0 -= ki[2] * ix + ki[3] * iy
        axd, ayd = g * th0, -g * ph0
        psi = s[5]
        cps, sps = math.cos(psi), math.sin(psi)
        tmax = c.max_tilt
        th_u = (cps * axd + sps * ayd) / g
        ph_u = (sps * axd - cps * ayd) / g
        v = th_u if th_u < tmax else tmax  # max(-tmax, min(tmax, ·)), argument order kept
        theta_r = v if v > -tmax else -tmax
        v = ph_u if ph_u < tmax else tmax
        phi_r = v if v > -tmax else -tmax
        if ki is not None and self.dt is not None and theta_r == th_u and phi_r == ph_u:
            self.integral[0] += ex * self.dt
            self.integral[1] += ey * self.dt
        # altitude (32) + (34), sat(s/ε) inlined as in switch()
        phi, th = s[3], s[4]
        cc = math.cos(th) * math.cos(phi)
        cc = cc if cc > 0.5 else 0.5
        ez = rp[2] - s[2]
        dez = rv[2] - s[8]
        sz = dez + c.lam_z * ez
        v = sz / c.eps_z
        v = 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)
        u_z = (p.mass * (g + ra[2] + c.lam_z * dez + c.k_z * v) + p.K3 * s[8]) / cc
        # yaw (33) + (34)
        epsi = _wrap(ref.yaw - psi)
        depsi = -s[11]
        spsi = depsi + c.lam_psi * epsi
        v = spsi / c.eps_psi
        v = 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)
        u_psi = p.Iz * (c.lam_psi * depsi + c.k_psi * v) + p.K6 * s[11]
        # roll (42) and pitch (43) + (34)
        la, ka, ea = c.lam_att, c.k_att, c.eps_att
        eph, deph = phi_r - phi, -s[9]
        v = (deph + la * eph) / ea
        v = 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)
        u_phi = p.Ix * (la * deph + ka * v) + p.K4 * s[9]
        eth, deth = theta_r - th, -s[10]
        v = (deth + la * eth) / ea
        v = 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)
        u_theta = p.Iy * (la * deth + ka * v) + p.K5 * s[10]
        # inverse mixer (27) and min(1, max(0, u/K_m)) as in unmix / thrusts_to_commands
        a = 0.25 * u_z
        b = 0.25 * u_psi / p.Cm
        dth = 0.5 * u_theta / p.arm
        dph = 0.5 * u_phi / p.arm
        kinv = 1.0 / p.Km
        t1, t2, t3, t4 = (a + b + dth) * kinv, (a + b - dth) * kinv, (a - b + dph) * kinv, \
            (a - b - dph) * kinv
        t1 = t1 if t1 > 0.0 else 0.0
        t2 = t2 if t2 > 0.0 else 0.0
        t3 = t3 if t3 > 0.0 else 0.0
        t4 = t4 if t4 > 0.0 else 0.0
        cmds = (t1 if t1 < 1.0 else 1.0, t2 if t2 < 1.0 else 1.0, t3 if t3 < 1.0 else 1.0,
                t4 if t4 < 1.0 else 1.0)
        return ControlOutput(cmds, theta_r, phi_r, u_z, u_theta, u_phi, u_psi)

    def reference_call(self, s: tuple[float, ...], ref: Reference) -> ControlOutput:
        """:meth:`__call__` written with :func:`switch`, :func:`unmix` and
        :func:`thrusts_to_commands` (the reference form; also the ``sgn`` switching path)."""
        p, c = self.vehicle, self.params
        g = p.g
        # outer loop: LQR on the position error, plus the reference acceleration feed-forward
        ex, evx = s[0] - ref.pos[0], s[6] - ref.vel[0]
        ey, evy = s[1] - ref.pos[1], s[7] - ref.vel[1]
        k = self._k
        th0 = -(k[0] * ex + k[1] * evx + k[2] * ey + k[3] * evy) + ref.acc[0] / g
        ph0 = -(k[4] * ex + k[5] * evx + k[6] * ey + k[7] * evy) - ref.acc[1] / g
        ki = self._ki
        if ki is not None:
            ix, iy = self.integral
            th0 -= ki[0] * ix + ki[1] * iy
            ph0 -= ki[2] * ix + ki[3] * iy
        # (θ0, φ0) are the demands at ψ = 0; rotate the demanded acceleration into the body yaw
        axd, ayd = g * th0, -g * ph0
        psi = s[5]
        cps, sps = math.cos(psi), math.sin(psi)
        tmax = c.max_tilt
        th_u = (cps * axd + sps * ayd) / g
        ph_u = (sps * axd - cps * ayd) / g
        theta_r = max(-tmax, min(tmax, th_u))
        phi_r = max(-tmax, min(tmax, ph_u))
        if ki is not None and self.dt is not None and theta_r == th_u and phi_r == ph_u:
            # conditional integration (anti-windup): only while the tilt is not clipped
            self.integral[0] += ex * self.dt
            self.integral[1] += ey * self.dt
        mode = c.switching
        # altitude (32) + (34)
        phi, th = s[3], s[4]
        cc = max(0.5, math.cos(th) * math.cos(phi))
        ez = ref.pos[2] - s[2]
        dez = ref.vel[2] - s[8]
        sz = dez + c.lam_z * ez
        u_z = (p.mass * (g + ref.acc[2] + c.lam_z * dez + c.k_z * switch(sz, c.eps_z, mode))
               + p.K3 * s[8]) / cc
        # yaw (33) + (34)
        epsi = _wrap(ref.yaw - psi)
        depsi = -s[11]
        spsi = depsi + c.lam_psi * epsi
        u_psi = p.Iz * (c.lam_psi * depsi + c.k_psi * switch(spsi, c.eps_psi, mode)) + p.K6 * s[11]
        # roll (42) and pitch (43) + (34); the references are treated as slowly varying
        la, ka, ea = c.lam_att, c.k_att, c.eps_att
        eph, deph = phi_r - phi, -s[9]
        u_phi = p.Ix * (la * deph + ka * switch(deph + la * eph, ea, mode)) + p.K4 * s[9]
        eth, deth = theta_r - th, -s[10]
        u_theta = p.Iy * (la * deth + ka * switch(deth + la * eth, ea, mode)) + p.K5 * s[10]
        cmds = thrusts_to_commands(p, unmix(p, u_z, u_theta, u_phi, u_psi))
        return ControlOutput(cmds, theta_r, phi_r, u_z, u_theta, u_phi, u_psi)  # type: ignore[arg-type]
