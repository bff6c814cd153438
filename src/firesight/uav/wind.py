"""Wind that loads the vehicle (issue 16 item 2): mean wind + Dryden-style turbulence.

The low-altitude model of MIL-F-8785C (§3.7.2.2; also MIL-HDBK-1797): with the altitude h in
feet (clamped to [10, 1000] ft) and W20 the wind speed at 20 ft,

    σ_w = 0.1·W20,   σ_u = σ_v = σ_w / (0.177 + 0.000823·h)^0.4,
    L_w = h,         L_u = L_v = h / (0.177 + 0.000823·h)^1.2      [ft],

u along the mean wind, v across it, w vertical. Each component here is a first-order
Gauss–Markov process with time constant L/V (V the airspeed, at least 1 m/s) and the σ above:
the Dryden form for u, and a first-order stand-in for the second-order v and w filters (same
variance and integral scale). The force on the vehicle is the model's (26) drag on the
air-relative velocity, so how much the wind loads the vehicle is set by K1…K3: negligible for
the thesis's Qball-X4 (K = 0.01), realistic for the ``survey-4kg`` preset.
"""

from __future__ import annotations

import math

import numpy as np

from .normals import NormalStream

__all__ = ["DrydenTurbulence", "dryden_parameters"]

FT = 0.3048


def dryden_parameters(h_m: float, w20: float) -> tuple[float, float, float, float]:
    """``(σ_uv, σ_w, L_uv, L_w)`` [m/s, m] of the low-altitude Dryden model at ``h_m`` metres."""
    h = min(max(h_m / FT, 10.0), 1000.0)
    s_w = 0.1 * w20
    d = 0.177 + 0.000823 * h
    s_uv = s_w / d ** 0.4
    return s_uv, s_w, h / d ** 1.2 * FT, h * FT


class DrydenTurbulence:
    """Turbulence velocities (earth frame) stepped at ``dt`` along with the simulation.

    ``rng`` is owned by the turbulence (its normals are drawn in blocks,
    :class:`~firesight.uav.normals.NormalStream`)."""

    def __init__(self, direction_deg: float, w20: float, dt: float, rng: np.random.Generator):
        self.dt = dt
        self.w20 = w20
        self.rng = rng
        self._normals = NormalStream(rng)
        a = math.radians(direction_deg)
        self.c, self.s = math.cos(a), math.sin(a)
        self.u = self.v = self.w = 0.0

    def step(self, altitude: float, airspeed: float) -> tuple[float, float, float]:
        """One step at ``altitude`` [m] and ``airspeed`` [m/s]: the earth-frame turbulence
        velocity. :func:`dryden_parameters` inlined and the u/v factor (equal inputs) formed
        once — the operations of :meth:`reference_step`, so the same bits."""
        h = min(max(altitude / FT, 10.0), 1000.0)
        s_w = 0.1 * self.w20
        d = 0.177 + 0.000823 * h
        s_uv = s_w / d ** 0.4
        l_uv, l_w = h / d ** 1.2 * FT, h * FT
        V = max(airspeed, 1.0)
        n0, n1, n2 = self._normals.take(3)
        exp, sqrt = math.exp, math.sqrt
        phi = exp(-self.dt * V / l_uv)
        g = s_uv * sqrt(1 - phi * phi)
        u = phi * self.u + g * n0
        v = phi * self.v + g * n1
        phi = exp(-self.dt * V / l_w)
        w = phi * self.w + s_w * sqrt(1 - phi * phi) * n2
        self.u, self.v, self.w = u, v, w
        return (self.c * u - self.s * v, self.s * u + self.c * v, w)

    def reference_step(self, altitude: float, airspeed: float) -> tuple[float, float, float]:
        """:meth:`step` in its plain form (one NumPy draw per step): the test reference. It
        draws from ``self.rng`` directly, so one turbulence must use one form only."""
        s_uv, s_w, l_uv, l_w = dryden_parameters(altitude, self.w20)
        V = max(airspeed, 1.0)
        n = self.rng.standard_normal(3)
        out = []
        for val, sig, L, k in ((self.u, s_uv, l_uv, 0), (self.v, s_uv, l_uv, 1),
                               (self.w, s_w, l_w, 2)):
            phi = math.exp(-self.dt * V / L)
            out.append(phi * val + sig * math.sqrt(1 - phi * phi) * n[k])
        self.u, self.v, self.w = out
        return (self.c * self.u - self.s * self.v, self.s * self.u + self.c * self.v, self.w)
