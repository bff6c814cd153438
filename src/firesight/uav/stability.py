"""Closed-loop stability check (issue 16 item 2): ``firesight simulate --check``.

The whole loop — model (26), mixer (27), first-order motors (28), the LQR + sliding-mode
controller (inside its boundary layers, where it is linear) and, optionally, a pure actuator
delay (first-order Padé per motor) — is linearised numerically at hover (central differences
of the closed-loop vector field) and its eigenvalues are listed with their natural frequency
and damping. The outer loop's design poles (the LQR on the double integrator alone, without
the inner loop and the motor lag) are printed beside them: comparing the two shows what the
motor lag costs.
"""

from __future__ import annotations

import math

import numpy as np

from .control import Controller, Reference, double_integrator, lqr_gain
from .dynamics import derivative, hover_state
from .params import ControlParams, VehicleParams

__all__ = ["closed_loop_matrix", "closed_loop_poles", "design_poles", "check_lines"]


def closed_loop_matrix(vehicle: VehicleParams, control: ControlParams,
                       delay: float = 0.0, eps: float = 1e-6) -> np.ndarray:
    """Jacobian of the closed-loop dynamics at hover (16 states, + 4 Padé states with a
    ``delay`` [s], + the controller's integrator states when integral action is on)."""
    ctl = Controller(vehicle, control, dt=None)
    n_int = 2 if control.q_int > 0 else 0
    n_pade = 4 if delay > 0 else 0
    n = 16 + n_pade + n_int
    ref = Reference((0.0, 0.0, 1.0))
    x0 = np.zeros(n)
    x0[:16] = hover_state(vehicle, 0.0, 0.0, 1.0)
    uh = vehicle.hover_command

    def f(x: np.ndarray) -> np.ndarray:
        s = tuple(float(v) for v in x[:16])
        if n_int:
            ctl.integral = [float(x[16 + n_pade]), float(x[17 + n_pade])]
        out = ctl(s, ref)
        cmd = np.array(out.commands)
        dx = np.zeros(n)
        if n_pade:
            z = x[16:20]
            a = 2.0 / delay
            # e^{-sτ} ≈ (2/τ − s)/(s + 2/τ): ż = −a·z + u, y = −u + 2a·z
            dx[16:20] = -a * z + cmd
            cmd = -cmd + 2 * a * z
        dx[:16] = derivative(s, tuple(cmd), vehicle)
        if n_int:
            dx[16 + n_pade] = s[0] - ref.pos[0]
            dx[17 + n_pade] = s[1] - ref.pos[1]
        return dx

    if n_pade:
        x0[16:20] = uh / (2.0 * 2.0 / delay)  # z* = u*/a  (y* = −u* + 2a·z* = u*)
    A = np.zeros((n, n))
    for j in range(n):
        d = np.zeros(n)
        d[j] = eps
        A[:, j] = (f(x0 + d) - f(x0 - d)) / (2 * eps)
    return A


def closed_loop_poles(vehicle: VehicleParams, control: ControlParams,
                      delay: float = 0.0) -> np.ndarray:
    """Eigenvalues of :func:`closed_loop_matrix`, sorted by real part (slowest last)."""
    ev = np.linalg.eigvals(closed_loop_matrix(vehicle, control, delay))
    return ev[np.argsort(-ev.real)][::-1]


def design_poles(control: ControlParams, g: float) -> np.ndarray:
    """Poles of the LQR position loop on the double integrator (36) alone (the design model)."""
    A, B = double_integrator(g)
    K = lqr_gain(control, g)
    return np.linalg.eigvals(A - B @ K)


def _fmt(p: complex) -> str:
    wn = abs(p)
    zeta = -p.real / wn if wn > 0 else 1.0
    im = f" ± {abs(p.imag):.3f}j" if abs(p.imag) > 1e-6 else ""
    return f"{p.real:9.3f}{im:14s}  ω_n {wn:7.3f} rad/s  ζ {zeta:6.3f}"


def check_lines(vehicle: VehicleParams, control: ControlParams,
                delays: tuple[float, ...] = (0.0, 0.015)) -> tuple[list[str], bool]:
    """Printable report; True when every pole at zero delay has a negative real part."""
    lines = [f"vehicle: m = {vehicle.mass} kg, L = {vehicle.arm} m, K_m = {vehicle.Km} N, "
             f"ω_m = {vehicle.omega_m} rad/s, thrust/weight = "
             f"{4 * vehicle.Km / (vehicle.mass * vehicle.g):.2f}, drag K1 = {vehicle.K1} N·s/m",
             "LQR design poles (double integrator (36), no inner loop, no motor lag):"]
    seen: set[tuple[float, float]] = set()
    for p in sorted(design_poles(control, vehicle.g), key=lambda c: c.real):
        k = (round(p.real, 6), round(abs(p.imag), 6))
        if k not in seen:
            seen.add(k)
            lines.append("  " + _fmt(complex(p)))
    stable = True
    for d in delays:
        ev = closed_loop_poles(vehicle, control, d)
        tag = f"closed loop with motor lag ω_m = {vehicle.omega_m} rad/s" + (
            f" and a {d * 1e3:.0f} ms actuator delay (Padé)" if d > 0 else "")
        lines.append(tag + ":")
        seen = set()
        for p in ev:
            k = (round(p.real, 5), round(abs(p.imag), 5))
            if k in seen:
                continue
            seen.add(k)
            lines.append("  " + _fmt(complex(p)))
        worst = max(ev.real)
        osc = [p for p in ev if abs(p.imag) > 1e-6]
        zmin = min((-p.real / abs(p) for p in osc), default=1.0)
        ok = worst < -1e-9
        lines.append(f"  → {'stable' if ok else 'UNSTABLE'}: slowest real part {worst:.3f}, "
                     f"least damping ζ = {zmin:.3f}")
        if d == 0:
            stable = ok
    return lines, stable


def margin_note(vehicle: VehicleParams, control: ControlParams) -> float:
    """Least damping ratio of the oscillatory closed-loop poles (no delay)."""
    ev = closed_loop_poles(vehicle, control)
    osc = [p for p in ev if abs(p.imag) > 1e-6]
    return min((-p.real / abs(p) for p in osc), default=1.0) if osc else math.inf
