"""Lawnmower coverage of a rectangular field (the lab experiment's search path, spec §9).

Tracks run along x, ``spacing`` apart in y, alternating direction ("boustrophedon"), inset by
``margin`` (default half a spacing) from the field edges, all at one ``altitude``. A
:class:`Path` is followed by arc length at a constant ``speed``.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .scene import Field

__all__ = ["Path", "lawnmower", "coverage", "footprint_half_sizes"]


@dataclass(frozen=True, eq=False)
class Path:
    """A polyline of 3-D waypoints (N×3) flown at ``speed`` [m/s]."""

    waypoints: np.ndarray
    speed: float

    def __post_init__(self) -> None:
        w = np.asarray(self.waypoints, float)
        if w.ndim != 2 or w.shape[1] != 3 or len(w) < 1:
            raise InputError("path", f"waypoints must be N×3 with N ≥ 1, got {w.shape}")
        if not self.speed > 0:
            raise InputError("path.speed", f"must be > 0, got {self.speed}")
        object.__setattr__(self, "waypoints", w)
        seg = np.linalg.norm(np.diff(w, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        object.__setattr__(self, "_cum", cum)
        object.__setattr__(self, "_cum_list", [float(v) for v in cum])
        object.__setattr__(self, "_wp", [tuple(float(v) for v in p) for p in w])

    @property
    def length(self) -> float:
        """Total length [m]."""
        return float(self._cum[-1])  # type: ignore[attr-defined]

    @property
    def duration(self) -> float:
        """Time to fly it [s]."""
        return self.length / self.speed

    def segment(self, s: float) -> int:
        """Index ``k`` of the segment ``waypoints[k] → waypoints[k+1]`` holding arc length ``s``."""
        cum = self._cum_list  # type: ignore[attr-defined]
        if len(cum) < 2:
            return 0
        return min(max(bisect.bisect_right(cum, s) - 1, 0), len(cum) - 2)

    def segment_end(self, s: float) -> float:
        """Arc length at the end of the segment holding ``s``."""
        cum = self._cum_list  # type: ignore[attr-defined]
        return cum[min(self.segment(s) + 1, len(cum) - 1)]

    def sample(self, s: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Position and velocity (speed along the path; zero at the end) at arc length ``s``."""
        w = self._wp  # type: ignore[attr-defined]
        cum = self._cum_list  # type: ignore[attr-defined]
        if len(w) == 1 or s >= cum[-1]:
            return w[-1], (0.0, 0.0, 0.0)
        s = max(0.0, s)
        k = self.segment(s)
        a, b = w[k], w[k + 1]
        n = cum[k + 1] - cum[k]
        if n <= 0:
            return a, (0.0, 0.0, 0.0)
        f = (s - cum[k]) / n
        v = self.speed / n
        return ((a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])),
                ((b[0] - a[0]) * v, (b[1] - a[1]) * v, (b[2] - a[2]) * v))


def lawnmower(field: Field, spacing: float, altitude: float, speed: float,
              margin: float | None = None, start: tuple[float, float] | None = None) -> Path:
    """Boustrophedon tracks over ``field``; ``start`` (x, y) prepends a waypoint (the take-off
    point) at the altitude."""
    if not spacing > 0:
        raise InputError("mission.spacing", f"must be > 0, got {spacing}")
    if not altitude > 0:
        raise InputError("mission.altitude", f"must be > 0, got {altitude}")
    m = spacing / 2.0 if margin is None else margin
    x0, x1 = field.x + min(m, field.width / 2), field.x + field.width - min(m, field.width / 2)
    y_first = field.y + min(m, field.height / 2)
    y_last = field.y + field.height - min(m, field.height / 2)
    n = max(1, int(math.floor((y_last - y_first) / spacing + 1e-9)) + 1)
    ys = y_first + spacing * np.arange(n)
    if ys[-1] < y_last - 1e-9:  # a last track on the far edge when the spacing does not divide
        ys = np.append(ys, y_last)
    pts = []
    if start is not None:
        pts.append((start[0], start[1], altitude))
    for k, y in enumerate(ys):
        a, b = (x0, x1) if k % 2 == 0 else (x1, x0)
        pts.append((a, y, altitude))
        pts.append((b, y, altitude))
    return Path(np.array(pts), speed)


def footprint_half_sizes(altitude: float, focal_mm: float, sensor_w_mm: float,
                         sensor_h_mm: float) -> tuple[float, float]:
    """Ground half-sizes (across-track, along-track) [m] of a level nadir camera at yaw 0."""
    return (altitude * sensor_w_mm / 2 / focal_mm, altitude * sensor_h_mm / 2 / focal_mm)


def coverage(path: Path, field: Field, half_across: float, half_along: float,
             cell: float | None = None) -> float:
    """Fraction of the field's grid points seen by a level, yaw-0 nadir camera along ``path``.

    ``half_across`` is the footprint half-size in y, ``half_along`` in x (yaw 0).
    """
    cell = cell or min(field.width, field.height) / 100
    gx = np.arange(field.x, field.x + field.width + 1e-9, cell)
    gy = np.arange(field.y, field.y + field.height + 1e-9, cell)
    seen = np.zeros((gy.size, gx.size), bool)
    step = min(half_across, half_along) / 4
    for s in np.arange(0.0, path.length + step, step):
        p, _ = path.sample(min(s, path.length))
        ix = np.abs(gx - p[0]) <= half_along
        iy = np.abs(gy - p[1]) <= half_across
        seen[np.ix_(iy, ix)] = True
    return float(seen.mean())
