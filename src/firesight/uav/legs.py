"""Reference generators for the mission's flight legs (issue 16).

- :class:`Trapezoid`: the rest-to-rest speed profile every straight or polyline leg follows.
- :class:`PathLeg`: a 3-D polyline flown from rest to rest with a trapezoidal speed profile along
  its arc length (position, velocity and acceleration feed-forward). Arcs around a fire are
  polylines of 3° steps (:func:`arc_points`).
- :class:`BrakeLeg`: the first leg of a confirmation, starting from the vehicle's *current*
  position and velocity: decelerate along the velocity while (optionally) side-stepping away
  from the candidate, so the vehicle stops outside the safe circle whenever it can
  (:func:`plan_brake`).
- :func:`route_around`: a path from a point to another that does not enter a circle (tangent,
  arc, tangent).

Every generator is a pure function of time once built: ``reference(t)`` never changes a state.
References hold Python floats (``tolist``: the same values as the NumPy arithmetic that made
them), so the physics-rate controller never computes on NumPy scalars.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .control import Reference

__all__ = ["PathLeg", "BrakeLeg", "Hold", "plan_brake", "arc_points", "route_around",
           "segment_distance", "bearing"]


def bearing(c: Sequence[float], p: Sequence[float]) -> float:
    """Direction [rad] from ``c`` to ``p`` in the horizontal plane."""
    return math.atan2(p[1] - c[1], p[0] - c[0])


def segment_distance(a: Sequence[float], b: Sequence[float], c: Sequence[float]) -> float:
    """Least horizontal distance from ``c`` to the segment ``a``–``b``."""
    ax, ay, bx, by = a[0], a[1], b[0], b[1]
    dx, dy = bx - ax, by - ay
    n = dx * dx + dy * dy
    f = 0.0 if n <= 0 else max(0.0, min(1.0, ((c[0] - ax) * dx + (c[1] - ay) * dy) / n))
    return math.hypot(ax + f * dx - c[0], ay + f * dy - c[1])


@dataclass(frozen=True)
class Trapezoid:
    """Rest-to-rest speed profile over ``length`` [m]: accelerate at ``accel`` to ``v_peak``,
    cruise ``t_cruise`` s, decelerate to rest (a triangle when the leg is too short to reach the
    requested speed)."""

    length: float
    accel: float
    v_peak: float
    t_acc: float
    t_cruise: float

    @classmethod
    def plan(cls, length: float, speed: float, accel: float) -> Trapezoid:
        if length * accel < speed * speed:  # triangular profile
            v = math.sqrt(length * accel)
            return cls(length, accel, v, v / accel, 0.0)
        return cls(length, accel, speed, speed / accel, (length - speed * speed / accel) / speed)

    def end(self, t0: float) -> float:
        """The time the leg started at ``t0`` comes to rest."""
        return t0 + 2 * self.t_acc + self.t_cruise

    def at(self, tau: float) -> tuple[float, float, float]:
        """Arc length, speed and acceleration along the leg ``tau`` s after its start."""
        a, vp, ta, tc = self.accel, self.v_peak, self.t_acc, self.t_cruise
        if tau <= 0:
            return 0.0, 0.0, 0.0
        if tau < ta:
            return 0.5 * a * tau * tau, a * tau, a
        if tau < ta + tc:
            return 0.5 * a * ta * ta + vp * (tau - ta), vp, 0.0
        r = 2 * ta + tc - tau
        return self.length - 0.5 * a * r * r, a * r, -a


class Hold:
    """Stay at one point (at rest)."""

    def __init__(self, p: Sequence[float], t0: float = 0.0):
        self.b = np.asarray(p, float)
        self.t_end = t0

    def reference(self, t: float) -> Reference:
        return Reference(tuple(self.b.tolist()))  # type: ignore[arg-type]


class PathLeg:
    """Rest-to-rest flight along the polyline ``points`` (N×3) at up to ``speed`` [m/s],
    accelerating and braking at ``accel`` [m/s²]; the speed is also capped at
    ``√(lat_accel · r_min)`` when ``r_min`` (the tightest arc radius on the path) is given."""

    def __init__(self, points: Sequence[Sequence[float]], speed: float, t0: float,
                 accel: float = 0.5, r_min: float | None = None, lat_accel: float = 1.0):
        pts = np.asarray(points, float).reshape(-1, 3)
        keep = [0] + [i for i in range(1, len(pts))
                      if np.linalg.norm(pts[i] - pts[i - 1]) > 1e-9]
        self.pts = pts[keep]
        self.a = self.pts[0]
        self.b = self.pts[-1]
        seg = np.linalg.norm(np.diff(self.pts, axis=0), axis=1)
        self._cum = [0.0] + [float(v) for v in np.cumsum(seg)]
        self.length = self._cum[-1]
        # du/ds per segment (central difference of the unit directions): the centripetal
        # feed-forward v²·du/ds on arcs (zero on straight legs and at the ends)
        u = np.diff(self.pts, axis=0) / np.maximum(seg, 1e-12)[:, None]
        self._dus = np.zeros_like(u)
        for k in range(1, len(u) - 1):
            if np.dot(u[k - 1], u[k + 1]) > 0.5:  # a smooth turn, not a corner
                ds = 0.5 * seg[k - 1] + seg[k] + 0.5 * seg[k + 1]
                self._dus[k] = (u[k + 1] - u[k - 1]) / ds
        if r_min is not None and r_min > 0:
            speed = min(speed, math.sqrt(lat_accel * r_min))
        self.profile = Trapezoid.plan(self.length, speed, accel)
        self.t0 = t0
        self.t_end = self.profile.end(t0)

    def _at(self, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cum = self._cum
        if len(cum) < 2:
            return self.b, np.zeros(3), np.zeros(3)
        k = min(max(bisect.bisect_right(cum, s) - 1, 0), len(cum) - 2)
        n = cum[k + 1] - cum[k]
        f = (s - cum[k]) / n if n > 0 else 0.0
        d = self.pts[k + 1] - self.pts[k]
        return self.pts[k] + f * d, d / n if n > 0 else np.zeros(3), self._dus[k]

    def reference(self, t: float) -> Reference:
        tau = t - self.t0
        if tau >= self.t_end - self.t0 or self.length <= 0:
            return Reference(tuple(self.b.tolist()))  # type: ignore[arg-type]
        s, v, acc = self.profile.at(tau)
        p, u, dus = self._at(s)
        return Reference(tuple(p.tolist()), tuple((u * v).tolist()),
                         tuple((u * acc + dus * v * v).tolist()))  # type: ignore[arg-type]


class BrakeLeg:
    """From ``p0`` moving at horizontal velocity ``v0`` to rest: constant deceleration
    ``a_along`` along the velocity, and a bang-bang side-step of peak ``a_side`` [m/s²] to the
    left (``side`` = +1) or right (−1) of it over the same time. Altitude held."""

    def __init__(self, p0: Sequence[float], v0: Sequence[float], a_along: float,
                 a_side: float, side: int, t0: float):
        self.p0 = np.asarray(p0, float)
        v = np.array([v0[0], v0[1], 0.0])
        self.speed = float(np.hypot(v[0], v[1]))
        self.u = v / self.speed if self.speed > 1e-9 else np.zeros(3)
        self.n = np.array([-self.u[1], self.u[0], 0.0]) * side
        self.a_l = a_along
        self.a_p = a_side
        self.T = self.speed / a_along if self.speed > 1e-9 else 0.0
        self.t0 = t0
        self.t_end = t0 + self.T
        self.b = self._state(self.T)[0]

    def _state(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = self.T
        tau = min(max(tau, 0.0), T)
        s = self.speed * tau - 0.5 * self.a_l * tau * tau
        vs = self.speed - self.a_l * tau
        if tau < T / 2:
            lat, vl, al = 0.5 * self.a_p * tau * tau, self.a_p * tau, self.a_p
        else:
            r = T - tau
            lat, vl, al = self.a_p * T * T / 4 - 0.5 * self.a_p * r * r, self.a_p * r, -self.a_p
        if tau >= T:
            vs, vl, al = 0.0, 0.0, 0.0
            acc_s = 0.0
        else:
            acc_s = -self.a_l
        p = self.p0 + self.u * s + self.n * lat
        return p, self.u * vs + self.n * vl, self.u * acc_s + self.n * al

    def reference(self, t: float) -> Reference:
        p, v, a = self._state(t - self.t0)
        return Reference(tuple(p.tolist()), tuple(v.tolist()),
                         tuple(a.tolist()))  # type: ignore[arg-type]

    def min_distance(self, c: Sequence[float], n: int = 40) -> float:
        """Least horizontal distance of the reference to ``c`` over the leg."""
        ts = np.linspace(0.0, self.T, n) if self.T > 0 else np.zeros(1)
        return min(math.hypot(*(self._state(float(t))[0][:2] - np.asarray(c[:2]))) for t in ts)


def plan_brake(p0: Sequence[float], v0: Sequence[float], c: Sequence[float], radius: float,
               accel: float, max_accel: float, t0: float,
               inside: Callable[[float, float], bool] | None = None) -> tuple[BrakeLeg, float]:
    """The gentlest :class:`BrakeLeg` that never comes closer to ``c`` than ``radius`` (or than
    the vehicle already is, when it is inside) and stops inside the geofence ``inside``;
    when none does, the one that keeps the largest distance. Returns the leg and its least
    distance to ``c``."""
    max_accel = max(max_accel, accel)
    d0 = math.hypot(p0[0] - c[0], p0[1] - c[1])
    need = min(radius, d0) - 1e-6
    best: tuple[float, BrakeLeg, float] | None = None
    fallback: tuple[float, BrakeLeg, float] | None = None
    for a_l in np.linspace(accel, max_accel, 6):
        room = math.sqrt(max(0.0, max_accel ** 2 - a_l ** 2))
        for frac in (0.0, 0.5, 1.0):
            a_p = frac * room
            for side in ((1,) if a_p == 0 else (1, -1)):
                leg = BrakeLeg(p0, v0, float(a_l), a_p, side, t0)
                dmin = leg.min_distance(c)
                ok_fence = inside is None or inside(float(leg.b[0]), float(leg.b[1]))
                cost = float(a_l) + a_p
                if dmin >= need and ok_fence:
                    if best is None or cost < best[0]:
                        best = (cost, leg, dmin)
                score = dmin - (0.0 if ok_fence else 1e6)
                if fallback is None or score > fallback[0]:
                    fallback = (score, leg, dmin)
            if room == 0:
                break
    pick = best or fallback
    assert pick is not None
    return pick[1], pick[2]


def arc_points(c: Sequence[float], b0: float, b1: float, r0: float, r1: float, z0: float,
               z1: float, step_deg: float = 3.0) -> np.ndarray:
    """Points around ``c`` from bearing ``b0`` to ``b1`` (signed sweep ``b1 − b0``), the radius
    going linearly from ``r0`` to ``r1`` and the altitude from ``z0`` to ``z1``."""
    sweep = b1 - b0
    n = max(1, int(math.ceil(abs(math.degrees(sweep)) / step_deg)))
    f = np.linspace(0.0, 1.0, n + 1)
    ang = b0 + sweep * f
    r = r0 + (r1 - r0) * f
    return np.column_stack([c[0] + r * np.cos(ang), c[1] + r * np.sin(ang), z0 + (z1 - z0) * f])


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def route_around(q: Sequence[float], p: Sequence[float], c: Sequence[float],
                 radius: float) -> np.ndarray:
    """A polyline from ``q`` to ``p`` (3-D, altitude linear in the horizontal progress) that does
    not enter the circle of ``radius`` around ``c``: straight when the segment keeps clear,
    else tangent from ``q`` → arc → tangent to ``p``. An end inside the circle is joined radially
    (it already is inside; the route leaves or enters on the shortest line)."""
    q = np.asarray(q, float)
    p = np.asarray(p, float)
    if segment_distance(q, p, c) >= radius - 1e-9:
        return np.array([q, p])
    R = radius

    def tangent_bearings(x: np.ndarray) -> tuple[float, float, bool]:
        d = math.hypot(x[0] - c[0], x[1] - c[1])
        b = bearing(c, x)
        if d <= R:
            return b, b, False
        a = math.acos(R / d)
        return b + a, b - a, True

    qa, qb, q_out = tangent_bearings(q)
    pa, pb, p_out = tangent_bearings(p)
    best = None
    for bq in (qa, qb):
        for bp in (pa, pb):
            sweep = _wrap(bp - bq)
            for sw in (sweep, sweep - math.copysign(2 * math.pi, sweep)):
                length = abs(sw) * R
                if best is None or length < best[0]:
                    best = (length, bq, sw)
    assert best is not None
    _, bq, sw = best
    arc = arc_points(c, bq, bq + sw, R, R, 0.0, 0.0)
    pts = [q, *arc, p]
    xy = np.array([[v[0], v[1]] for v in pts])
    dist = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    f = dist / dist[-1] if dist[-1] > 0 else np.zeros(len(dist))
    z = q[2] + (p[2] - q[2]) * f
    return np.column_stack([xy, z])
