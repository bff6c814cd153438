"""The mission state machine (spec §9, thesis §1.2.1 and §3.3.1): search → confirm → observe.

Restructured for issue 16: the states are :class:`State` members, each with one handler;
:meth:`Mission.step` advances the machine from the vehicle's (estimated) position *and
velocity*, :meth:`Mission.reference` only evaluates the current leg's reference (pure), and
:meth:`Mission.on_frame` feeds the camera's geolocated sightings (it never touches the control
clock). The coarse stages of the logs (``takeoff``, ``search``, ``confirm``, ``observe``,
``return``, ``done``) are :attr:`State.stage`.

- ``TAKEOFF``: climb at the home point.
- ``SEARCH``: follow the lawnmower path. Fire sightings (ground area in ``[min_area_m2,
  max_area_m2]``) are clustered *on the ground* (within ``gate`` of a cluster's mean); a cluster
  seen in ``candidate_frames`` frames, none more than ``cluster_memory`` s apart, away from places
  confirmed or rejected, becomes a *candidate* at its mean position. A place rejected once is
  investigated once more (``revisits``) when it is seen again after the search has moved on by
  ``revisit_gap`` metres of path.
- ``BRAKE`` (confirm): from the current position and velocity, stop — side-stepping if needed —
  without coming closer to the candidate than ``view_radius`` (the safe radius) or than the
  vehicle already is (:func:`firesight.uav.legs.plan_brake`).
- ``APPROACH`` / ``SETTLE`` / ``HOVER`` (confirm): ``n_views`` viewpoints on the safe circle,
  inside the geofence (the field grown by ``geofence_margin``); legs between them are arcs of the
  circle (never inside it); settle ``settle_time`` once near and slow, hover ``hover_time`` (three
  6-s hovers in the lab). A view is positive when a detection near the candidate is seen in at
  least ``view_min_fraction`` of its hover frames and — ``flicker_min`` > 0 — its ground area
  varies (coefficient of variation ≥ ``flicker_min``), as a flame does and a red roof does not.
  A negative view rejects at once when every view is required.
- ``OBSERVE`` (confirmed): raise the alarm, hold on the safe circle (at its edge, never over the
  fire) for ``observe_time`` s, then resume the search or return home (``resume_after_observe``),
  routing around the fire.
- ``REJOIN``: fly back to the path where the search left off.
- ``RETURN``: back to the home point; then ``DONE``.

**Timeouts and fallbacks** (every waiting state; ``wait_timeout`` s after the leg's planned end):
TAKEOFF → DONE with ``failure = "takeoff_timeout"`` (the vehicle cannot climb); REJOIN → SEARCH
from where the path was left; BRAKE/APPROACH → SETTLE (the view is flagged ``late``); SETTLE →
HOVER (the hover starts unsettled, flagged); OBSERVE → resume/return; RETURN → DONE with
``failure = "return_timeout"``. Each fallback is logged as a ``timeout`` event.
"""

from __future__ import annotations

import enum
import math
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from ..errors import ConfigError
from ..types import Alarm, Detection
from .control import Reference
from .front import FrontObservation, SpreadEstimate, estimate_spread
from .geo import GeoEstimate, fuse
from .legs import Hold, PathLeg, Trapezoid, arc_points, bearing, plan_brake, route_around
from .planner import Path
from .scene import Field

__all__ = ["MissionParams", "Sighting", "Mission", "Leg", "AlarmSink", "State"]

AlarmSink = Callable[[Alarm], None]


class State(enum.Enum):
    """Mission states; :attr:`stage` is the coarse name used in logs and trajectory.csv."""

    TAKEOFF = "takeoff"
    SEARCH = "search"
    REJOIN = "rejoin"
    BRAKE = "brake"
    APPROACH = "approach"
    SETTLE = "settle"
    HOVER = "hover"
    OBSERVE = "observe"
    RETURN = "return"
    DONE = "done"

    @property
    def stage(self) -> str:
        return _STAGE[self]


_STAGE = {State.TAKEOFF: "takeoff", State.SEARCH: "search", State.REJOIN: "search",
          State.BRAKE: "confirm", State.APPROACH: "confirm", State.SETTLE: "confirm",
          State.HOVER: "confirm", State.OBSERVE: "observe", State.RETURN: "return",
          State.DONE: "done"}


@dataclass(frozen=True)
class MissionParams:
    """Mission settings; the defaults are the thesis's lab experiment (§3.3.1) where it gives
    them (4 m field, tracks 1 m apart, three 6-s hovers) and *chosen* otherwise."""

    altitude: float = 1.5
    speed: float = 0.3
    spacing: float = 1.0
    margin: float = -1.0
    takeoff_speed: float = 0.5
    transit_speed: float = 0.5
    accel: float = 0.5
    max_accel: float = 2.0
    n_views: int = 3
    hover_time: float = 6.0
    settle_time: float = 1.0
    view_radius: float = 0.5
    confirm_altitude: float = -1.0
    views_required: int = 3
    view_min_fraction: float = 0.5
    flicker_min: float = 0.05
    candidate_frames: int = 3
    cluster_memory: float = 2.0
    revisits: int = 1
    revisit_gap: float = -1.0
    min_area_m2: float = 0.005
    max_area_m2: float = 1e6
    gate: float = 0.5
    reject_radius: float = 0.5
    observe_time: float = 8.0
    resume_after_observe: bool = True
    arrive_tol: float = 0.1
    wait_timeout: float = 20.0
    geofence_margin: float = 0.0
    safety_margin: float = 0.0
    return_home: bool = True
    uav_id: str = "uav-1"
    estimate_spread: bool = False
    front_radius: float = -1.0
    spread_axis: float = -1.0
    spread_min_frames: int = 10
    spread_min_span: float = 20.0

    def __post_init__(self) -> None:
        for name in ("altitude", "speed", "spacing", "takeoff_speed", "transit_speed", "accel",
                     "max_accel", "hover_time", "gate", "reject_radius", "arrive_tol",
                     "wait_timeout", "cluster_memory"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v)
                                           and v > 0):
                raise ConfigError(f"mission.{name}", f"must be a positive number, got {v!r}")
        for name in ("settle_time", "view_radius", "observe_time", "flicker_min", "min_area_m2",
                     "max_area_m2", "geofence_margin", "safety_margin"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v)
                                           and v >= 0):
                raise ConfigError(f"mission.{name}", f"must be ≥ 0, got {v!r}")
        if not (isinstance(self.n_views, int) and self.n_views >= 1):
            raise ConfigError("mission.n_views", f"must be an integer ≥ 1, got {self.n_views!r}")
        if not (isinstance(self.views_required, int)
                and 1 <= self.views_required <= self.n_views):
            raise ConfigError("mission.views_required",
                              f"must be an integer in [1, n_views], got {self.views_required!r}")
        if not (0 <= self.view_min_fraction <= 1):
            raise ConfigError("mission.view_min_fraction", "must be in [0, 1]")
        if not (isinstance(self.candidate_frames, int) and self.candidate_frames >= 1):
            raise ConfigError("mission.candidate_frames", "must be an integer ≥ 1")
        if not (isinstance(self.revisits, int) and self.revisits >= 0):
            raise ConfigError("mission.revisits", "must be an integer ≥ 0")
        if self.min_area_m2 > self.max_area_m2:
            raise ConfigError("mission.min_area_m2", "must be ≤ max_area_m2")
        if not (self.front_radius == -1.0 or self.front_radius > 0):
            raise ConfigError("mission.front_radius", f"must be > 0 (or -1: 3 × gate), got "
                              f"{self.front_radius}")
        if not (self.spread_axis == -1.0 or 0 <= self.spread_axis < 360):
            raise ConfigError("mission.spread_axis", f"must be in [0, 360) deg (or -1: "
                              f"estimated), got {self.spread_axis}")
        if not (isinstance(self.spread_min_frames, int) and self.spread_min_frames >= 3):
            raise ConfigError("mission.spread_min_frames", "must be an integer ≥ 3")
        if not self.spread_min_span > 0:
            raise ConfigError("mission.spread_min_span", "must be > 0 [s]")

    @property
    def confirm_z(self) -> float:
        return self.altitude if self.confirm_altitude <= 0 else self.confirm_altitude

    @property
    def path_margin(self) -> float | None:
        return None if self.margin < 0 else self.margin

    @property
    def circle(self) -> float:
        """The radius the confirmation flies: ``view_radius`` + ``safety_margin``."""
        return self.view_radius + self.safety_margin

    @property
    def front_r(self) -> float:
        """Radius [m] around the fire within which sightings make its front observation."""
        return 3.0 * self.gate if self.front_radius < 0 else self.front_radius

    @property
    def revisit_after(self) -> float:
        """Path length [m] the search must cover after a rejection before a revisit."""
        return 2.0 * self.spacing if self.revisit_gap < 0 else self.revisit_gap


@dataclass(frozen=True, eq=False)
class Sighting:
    """A detection in one frame with its ground position (from :mod:`firesight.uav.geo`)."""

    detection: Detection
    geo: GeoEstimate
    area_m2: float
    clipped: bool = False
    """True when the blob touches the image border (its area is then not the object's)."""
    hull: np.ndarray | None = None
    """Ground convex hull (N×2) of the blob's mask pixels (front estimation; None when not
    computed)."""


class Leg:
    """Straight flight from ``a`` to ``b`` with a trapezoidal speed profile: accelerate at
    ``accel`` to ``speed``, cruise, decelerate to rest at ``b`` (so hovers start without a
    braking jerk); position, velocity and acceleration feed-forward for the controller."""

    def __init__(self, a: Sequence[float], b: Sequence[float], speed: float, t0: float,
                 accel: float = 0.5):
        self.a = np.asarray(a, float)
        self.b = np.asarray(b, float)
        d = self.b - self.a
        self.length = float(np.linalg.norm(d))
        self.u = d / self.length if self.length > 0 else np.zeros(3)
        self.profile = Trapezoid.plan(self.length, speed, accel)
        self.speed = speed
        self.t0 = t0
        self.t_end = self.profile.end(t0)

    def reference(self, t: float) -> Reference:
        tau = t - self.t0
        if tau >= self.t_end - self.t0:
            return Reference(tuple(self.b.tolist()))  # type: ignore[arg-type]
        s, v, acc = self.profile.at(tau)
        u = self.u
        # Python floats (the same values): NumPy scalars would slow every controller step
        return Reference(tuple((self.a + u * s).tolist()), tuple((u * v).tolist()),
                         tuple((u * acc).tolist()))  # type: ignore[arg-type]



@dataclass
class _View:
    target: np.ndarray
    bearing: float
    frames: int = 0
    matched: int = 0
    areas: list[float] = field(default_factory=list)
    areas_clipped: list[float] = field(default_factory=list)
    geos: list[GeoEstimate] = field(default_factory=list)
    detections: list[Detection] = field(default_factory=list)
    evidence: np.ndarray | Callable[[], np.ndarray] | None = None
    positive: bool = False
    flags: list[str] = field(default_factory=list)


@dataclass
class _Cluster:
    """Fire sightings grouped on the ground (search): frames seen, mean position, sightings."""

    x: float
    y: float
    t_first: float
    t_last: float
    frames: int = 1
    area_max: float = 0.0
    sightings: list[Sighting] = field(default_factory=list)

    def add(self, s: Sighting, t: float) -> None:
        self.sightings.append(s)
        n = len(self.sightings)
        self.x += (s.geo.x - self.x) / n
        self.y += (s.geo.y - self.y) / n
        if t > self.t_last:
            self.frames += 1
        self.t_last = t
        self.area_max = max(self.area_max, s.area_m2)


@dataclass
class _Place:
    """A rejected place: where, when (path arc length at the rejection) and revisits used."""

    x: float
    y: float
    s: float
    revisits: int = 0


class Mission:
    """Generates the controller's reference and reacts to the detector's sightings.

    Every control step: :meth:`step` (``t``, position, velocity) then :meth:`reference` (``t``).
    Every camera frame: :meth:`on_frame`. ``events`` collects the mission log (state changes,
    candidates, views, alarms, timeouts) as JSON-able dicts; ``alarms`` the alarms raised (also
    passed to each of ``alarm_sinks``). ``fence`` is the field the viewpoints must stay in.
    """

    def __init__(self, path: Path, params: MissionParams | None = None,
                 home: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 alarm_sinks: Sequence[AlarmSink] = (), fence: Field | None = None):
        self.path = path
        self.p = params or MissionParams()
        self.home = np.asarray(home, float)
        self.alarm_sinks = list(alarm_sinks)
        self.fence = fence
        self.events: list[dict[str, Any]] = []
        self.alarms: list[Alarm] = []
        self.phase = State.TAKEOFF
        self.s = 0.0
        self._v_path = 0.0
        self.resume_s = 0.0
        self.rejected: list[tuple[float, float]] = []
        self.confirmed: list[tuple[float, float]] = []
        self._places: list[_Place] = []
        self._clusters: list[_Cluster] = []
        self._leg: Any = Leg(self.home, (self.home[0], self.home[1], path.waypoints[0][2]),
                             self.p.takeoff_speed, 0.0, self.p.accel)
        self._search_ref = Reference(tuple(path.waypoints[0].tolist()))  # type: ignore
        self._t = 0.0
        self._t_step: float | None = None
        self._pos = np.asarray(home, float)
        self._vel = np.zeros(3)
        self._phase_t = 0.0
        self._last_obs = -1e9
        self._views: list[_View] = []
        self._view_k = 0
        self._view_dir = 1.0
        self._still_since: float | None = None
        self.on_circle = False
        """True once the current confirmation reached its first viewpoint (the safe radius is
        kept from then on; a candidate found closer than it is left on the shortest line)."""
        self.candidate: GeoEstimate | None = None
        self.failure: str | None = None
        self.first_detection_t: float | None = None
        self.candidate_t: float | None = None
        self.confirmed_t: float | None = None
        self.candidates: list[dict[str, Any]] = []
        self._front_obs: list[FrontObservation] = []
        self.front_segment = 0
        """Set by the perception (the simulator) to the registration segment of the frame's
        front hulls: hulls of one segment share a ground frame."""
        self.fronts: list[list[FrontObservation]] = []
        """Front observations of each confirmed fire (aligned with :attr:`confirmed`): its
        confirmation hovers, then its observation hold."""
        self.time_in: dict[str, float] = {s.value: 0.0 for s in State}
        self._handlers: dict[State, Callable[[float], None]] = {
            State.TAKEOFF: self._on_takeoff, State.SEARCH: self._on_search,
            State.REJOIN: self._on_rejoin, State.BRAKE: self._on_approach,
            State.APPROACH: self._on_approach, State.SETTLE: self._on_settle,
            State.HOVER: self._on_hover, State.OBSERVE: self._on_observe,
            State.RETURN: self._on_return, State.DONE: lambda t: None}
        self._log("state", state="takeoff")

    # ------------------------------------------------------------------ helpers
    @property
    def state(self) -> str:
        """The coarse stage (``takeoff`` … ``done``) of :attr:`phase`."""
        return self.phase.stage

    def _log(self, type_: str, **kw: Any) -> None:
        self.events.append({"t": round(self._t, 4), "type": type_, **kw})

    def _go(self, phase: State, **kw: Any) -> None:
        """Enter ``phase``; a ``state`` event when the coarse stage changes."""
        old = self.phase.stage
        force = kw.pop("force_log", False)
        self.phase = phase
        self._phase_t = self._t
        if phase.stage != old or force:
            self._log("state", state=phase.stage, **kw)

    @property
    def done(self) -> bool:
        return self.phase is State.DONE

    @property
    def waypoint_index(self) -> int:
        """The path segment the search is on (or will resume on)."""
        return self.path.segment(self.s)

    @property
    def phase_started(self) -> float:
        """When the current :attr:`phase` was entered [s]."""
        return self._phase_t

    @property
    def view_index(self) -> int:
        return self._view_k

    def _near(self, places: Sequence[tuple[float, float]], x: float, y: float, r: float) -> bool:
        return any(math.hypot(x - a, y - b) <= r for a, b in places)

    def _inside(self, x: float, y: float) -> bool:
        f, m = self.fence, self.p.geofence_margin
        if f is None:
            return True
        return f.x - m <= x <= f.x + f.width + m and f.y - m <= y <= f.y + f.height + m

    def _arrived(self, target: np.ndarray) -> bool:
        """Within ``arrive_tol`` of ``target`` and slower than ``arrive_tol`` per second (the
        speed is the state's velocity, not a difference of positions)."""
        tol = self.p.arrive_tol
        return (float(np.linalg.norm(self._pos - target)) < tol
                and float(np.linalg.norm(self._vel)) < tol)

    def _timed_out(self, t: float) -> bool:
        return t >= self._leg.t_end + self.p.wait_timeout

    def _timeout(self, fallback: str) -> None:
        self._log("timeout", phase=self.phase.value, fallback=fallback)

    # ------------------------------------------------------------------ step / reference
    def step(self, t: float, position: Sequence[float],
             velocity: Sequence[float] | None = None) -> None:
        """Advance the state machine to time ``t`` from the vehicle's position and velocity
        (the estimator's, or the truth). ``velocity`` defaults to the current reference's."""
        phase = self.phase
        if self._t_step is not None:
            self.time_in[phase._value_] += max(0.0, t - self._t_step)
        self._t = t
        # the arrays are made when a handler reads them (the search handler does not)
        self._pos_in, self._pos_arr = position, None
        if velocity is not None:
            self._vel_in, self._vel_arr = velocity, None
        else:
            self._vel_in, self._vel_arr = None, np.asarray(self.reference(t).vel, float)
        self._handlers[phase](t)
        self._t_step = t

    @property
    def _pos(self) -> np.ndarray:
        """The position given to the last :meth:`step` (float array)."""
        a = self._pos_arr
        if a is None:
            a = self._pos_arr = np.asarray(self._pos_in, float)
        return a

    @_pos.setter
    def _pos(self, value: Sequence[float]) -> None:
        self._pos_in, self._pos_arr = value, None

    @property
    def _vel(self) -> np.ndarray:
        """The velocity given to the last :meth:`step` (float array)."""
        a = self._vel_arr
        if a is None:
            a = self._vel_arr = np.asarray(self._vel_in, float)
        return a

    @_vel.setter
    def _vel(self, value: Sequence[float]) -> None:
        self._vel_in, self._vel_arr = value, None

    def reference(self, t: float) -> Reference:
        """The controller's reference at ``t`` (pure: evaluates the current leg)."""
        if self.phase is State.SEARCH:
            return self._search_ref
        return self._leg.reference(t)

    # ------------------------------------------------------------------ handlers
    def _on_takeoff(self, t: float) -> None:
        if t >= self._leg.t_end and abs(self._pos[2] - self._leg.b[2]) < self.p.arrive_tol:
            self._enter_search(t)
        elif self._timed_out(t):
            self._timeout("done")
            self.failure = "takeoff_timeout"
            self._leg = Hold(self._pos, t)
            self._go(State.DONE, failure=self.failure)

    def _enter_search(self, t: float) -> None:
        self._search_ref = Reference(tuple(self.path.sample(self.s)[0]))  # type: ignore[arg-type]
        self._go(State.SEARCH, waypoint=self.waypoint_index)

    def _on_search(self, t: float) -> None:
        dt = 0.0 if self._t_step is None else max(0.0, t - self._t_step)
        # speed along the path: ramp up at ``accel``, slow down into each corner so the vehicle
        # can turn (v ≤ √(2·accel·d) with d the distance to the segment's end)
        a = self.p.accel
        path = self.path
        d_end = path.segment_end(self.s) - self.s
        v_old = self._v_path
        v = min(path.speed, v_old + a * dt, math.sqrt(2.0 * a * max(d_end, 0.0))
                + 0.02 * path.speed)
        self._v_path = v
        self.s = min(self.s + v * dt, path.length)
        p, u = path.sample(self.s)
        k = v / path.speed
        acc = (v - v_old) / dt / path.speed if dt > 0 else 0.0
        self._search_ref = Reference(p, (u[0] * k, u[1] * k, u[2] * k),
                                     (u[0] * acc, u[1] * acc, u[2] * acc))
        if self.s >= path.length:
            self._finish(t)

    def _on_rejoin(self, t: float) -> None:
        if t >= self._leg.t_end:
            self._go(State.SEARCH)
        elif self._timed_out(t):
            self._timeout("search")
            self._go(State.SEARCH)

    def _on_approach(self, t: float) -> None:
        view = self._views[self._view_k]
        if self.phase is State.BRAKE:
            if t >= self._leg.t_end:
                self._plan_to_view(t, first=True)
            return
        if t >= self._leg.t_end and self._arrived(view.target):
            self.on_circle = True
            self._go(State.SETTLE)
        elif self._timed_out(t):
            self._timeout("settle")
            view.flags.append("late")
            self.on_circle = True
            self._go(State.SETTLE)

    def _on_settle(self, t: float) -> None:
        view = self._views[self._view_k]
        if not self._arrived(view.target):
            self._still_since = None
            if t - self._phase_t >= self.p.settle_time + self.p.wait_timeout:
                self._timeout("hover")
                view.flags.append("unsettled")
                self._start_hover()
            return
        if self._still_since is None:
            self._still_since = t
        if t - self._still_since >= self.p.settle_time:
            self._start_hover()

    def _start_hover(self) -> None:
        self._still_since = None
        view = self._views[self._view_k]
        self._go(State.HOVER)
        self._log("hover", view=self._view_k, target=[round(float(v), 3) for v in view.target])

    def _on_hover(self, t: float) -> None:
        if t - self._phase_t >= self.p.hover_time:
            self._end_view(t)

    def _on_observe(self, t: float) -> None:
        if self._still_since is None:  # not yet on the circle's edge
            if t >= self._leg.t_end and self._arrived(self._leg.b):
                self._still_since = t
            elif self._timed_out(t):
                self._timeout("observe")
                self._still_since = t  # observe from where it is
            return
        if t - self._still_since >= self.p.observe_time:
            self._still_since = None
            self._after_observe(t)

    def _on_return(self, t: float) -> None:
        if t >= self._leg.t_end and self._arrived(self._leg.b):
            self._go(State.DONE)
        elif self._timed_out(t):
            self._timeout("done")
            self.failure = "return_timeout"
            self._go(State.DONE, failure=self.failure)

    # ------------------------------------------------------------------ transitions
    def _finish(self, t: float) -> None:
        if self.p.return_home:
            end = self.path.waypoints[-1]
            self._leg = Leg(end, (self.home[0], self.home[1], end[2]), self.p.transit_speed, t,
                            self.p.accel)
            self._go(State.RETURN)
        else:
            self._leg = Hold(self.path.waypoints[-1], t)
            self._go(State.DONE)

    def return_home(self, t: float, reason: str) -> None:
        """Abort the mission and fly home now (e.g. low battery), around any confirmed fire."""
        if self.phase in (State.RETURN, State.DONE):
            return
        self._log("return_home", reason=reason)
        z = max(float(self._pos[2]), self.p.altitude)
        start = np.array([self._pos[0], self._pos[1], z])
        self._leg = self._routed_leg(start, np.array([self.home[0], self.home[1], z]), t)
        self._go(State.RETURN, reason=reason)

    def _routed_leg(self, a: np.ndarray, b: np.ndarray, t: float) -> PathLeg:
        pts = np.array([a, b])
        for cx, cy in self.confirmed:
            pts = _route_poly(pts, (cx, cy), self.p.circle)
        return PathLeg(pts, self.p.transit_speed, t, self.p.accel)

    def _resume(self, t: float) -> None:
        self.s = self.resume_s
        p, _ = self.path.sample(self.s)
        q = np.asarray(self._leg.reference(t).pos, float)
        self._leg = self._routed_leg(q, np.asarray(p, float), t)
        self._v_path = 0.0
        self._clusters.clear()
        self._go(State.REJOIN, waypoint=self.waypoint_index, s=round(self.s, 3), force_log=True)

    # ------------------------------------------------------------------ confirmation
    def _view_bearings(self, b0: float) -> tuple[list[float], float]:
        """``n_views`` bearings on the safe circle inside the geofence, starting nearest ``b0``,
        and the sweep direction (+1 counter-clockwise)."""
        p, c = self.p, self.candidate
        assert c is not None
        n = p.n_views
        ok = [self._inside(c.x + p.circle * math.cos(b0 + math.radians(d)),
                           c.y + p.circle * math.sin(b0 + math.radians(d)))
              for d in range(360)]
        if all(ok) or not any(ok):
            return [b0 + 2 * math.pi * k / n for k in range(n)], 1.0
        # the allowed interval holding b0 (or the nearest allowed bearing)
        i0 = min((i for i in range(360) if ok[i]), key=lambda i: min(i, 360 - i))
        lo = hi = i0
        while ok[(lo - 1) % 360] and (i0 - lo) < 359:
            lo -= 1
        while ok[(hi + 1) % 360] and (hi - lo) < 359:
            hi += 1
        lo_b, hi_b = math.radians(lo + 2), math.radians(hi - 2)
        if hi_b < lo_b:
            lo_b = hi_b = math.radians(i0)
        span = hi_b - lo_b
        start_lo = abs(math.radians(i0) - lo_b) <= abs(hi_b - math.radians(i0))
        fr = [k / (n - 1) if n > 1 else 0.0 for k in range(n)]
        if start_lo:
            return [b0 + lo_b + span * f for f in fr], 1.0
        return [b0 + hi_b - span * f for f in fr], -1.0

    def _start_confirm(self, t: float, cand: GeoEstimate) -> None:
        p = self.p
        self.candidate = cand
        self._front_obs = []
        self.resume_s = self.s
        self.candidate_t = self.candidate_t if self.candidate_t is not None else t
        self.candidates.append({"t": t, "x": cand.x, "y": cand.y})
        brake, dmin = plan_brake(self._pos, self._vel, (cand.x, cand.y), p.circle, p.accel,
                                 p.max_accel, t, self._inside)
        self._leg = brake
        stop = brake.b
        b0 = bearing((cand.x, cand.y), stop)
        bearings, self._view_dir = self._view_bearings(b0)
        z = p.confirm_z
        self._views = [_View(np.array([cand.x + p.circle * math.cos(a),
                                       cand.y + p.circle * math.sin(a), z]), a)
                       for a in bearings]
        self._view_k = 0
        self.on_circle = False
        self._go(State.BRAKE, candidate=cand.to_json(), waypoint=self.waypoint_index,
                 s=round(self.s, 3))
        d0 = math.hypot(self._pos[0] - cand.x, self._pos[1] - cand.y)
        self._log("brake", start_distance=round(d0, 3), min_distance=round(dmin, 3),
                  stop=[round(float(v), 3) for v in stop])

    def _plan_to_view(self, t: float, first: bool = False) -> None:
        """The leg from the current reference to the current viewpoint: radially onto the safe
        circle (first view) then along it; later views along the circle (a spiral when the
        re-centred estimate changed the radius)."""
        p, c = self.p, self.candidate
        assert c is not None
        view = self._views[self._view_k]
        q = np.asarray(self._leg.reference(t).pos, float)
        cxy = (c.x, c.y)
        R = p.circle
        z = view.target[2]
        bq = bearing(cxy, q)
        rq = math.hypot(q[0] - c.x, q[1] - c.y)
        pts: list[np.ndarray] = [q]
        if first:
            entry_r = R
            entry = np.array([c.x + entry_r * math.cos(bq), c.y + entry_r * math.sin(bq), z])
            if self._inside(entry[0], entry[1]) or not self._inside(q[0], q[1]):
                pts.append(entry)
                rq = R
            q_for_arc = pts[-1]
        else:
            q_for_arc = q
        b_from = bearing(cxy, q_for_arc)
        sweep = _wrap(view.bearing - b_from)
        if not first and self._view_dir * sweep < 0:  # keep going the planned way round
            sweep += self._view_dir * 2 * math.pi
        if first and not all(self._inside(c.x + R * math.cos(b_from + sweep * f),
                                          c.y + R * math.sin(b_from + sweep * f))
                             for f in np.linspace(0, 1, 24)):
            sweep -= math.copysign(2 * math.pi, sweep)
        arc = arc_points(cxy, b_from, b_from + sweep, rq, R, float(q_for_arc[2]), z)
        pts.extend(arc[1:])
        pts.append(view.target)
        self._leg = PathLeg(pts, p.transit_speed, t, p.accel, r_min=min(R, rq) or None,
                            lat_accel=p.max_accel / 2)
        self._go(State.APPROACH)

    def _end_view(self, t: float) -> None:
        p = self.p
        view = self._views[self._view_k]
        frac = view.matched / view.frames if view.frames else 0.0
        # flicker over the unclipped frames; when fewer than 3 (a blob larger than the view, or
        # always at the border) over all matched frames rather than not at all
        areas = view.areas if len(view.areas) > 2 else view.areas + view.areas_clipped
        cv = float(np.std(areas) / np.mean(areas)) if len(areas) > 2 else 0.0
        view.positive = frac >= p.view_min_fraction and (p.flicker_min <= 0 or cv >= p.flicker_min)
        if view.geos:
            est = _view_mean(view.geos)
            self.candidate = est if self.candidate is None else fuse(
                [v for v in (_view_mean(w.geos) for w in self._views[: self._view_k + 1]
                             if w.geos and w.positive)] or [est])
        self._log("view", view=self._view_k, frames=view.frames, matched=view.matched,
                  fraction=round(frac, 3), area_cv=round(cv, 4), positive=view.positive,
                  **({"flags": view.flags} if view.flags else {}))
        n_pos = sum(v.positive for v in self._views)
        n_left = p.n_views - self._view_k - 1
        if n_pos + n_left < p.views_required:
            self._reject(t)
            return
        if n_left == 0:
            self._confirm(t)
            return
        self._view_k += 1
        c = self.candidate
        if c is not None:  # re-centre the remaining viewpoints on the refined estimate
            for v in self._views[self._view_k:]:
                v.target = np.array([c.x + p.circle * math.cos(v.bearing),
                                     c.y + p.circle * math.sin(v.bearing), v.target[2]])
        self._plan_to_view(t)

    def _reject(self, t: float) -> None:
        c = self.candidate
        assert c is not None
        self.rejected.append((c.x, c.y))
        near = [q for q in self._places if math.hypot(q.x - c.x, q.y - c.y) <= self.p.reject_radius]
        if near:
            near[0].revisits += 1
            near[0].s = self.resume_s
        else:
            self._places.append(_Place(c.x, c.y, self.resume_s))
        self._log("rejected", position=[round(c.x, 4), round(c.y, 4)])
        self.candidate = None
        self._resume(t)

    def _confirm(self, t: float) -> None:
        views = [v for v in self._views if v.positive and v.geos]
        means = [_view_mean(v.geos) for v in views]
        est = fuse(means)
        spread = np.array([[m.x, m.y] for m in means])
        sigma = math.hypot(est.sigma, float(np.sqrt(np.mean(np.var(spread, axis=0)))))
        self.confirmed.append((est.x, est.y))
        self.fronts.append(self._front_obs)
        self._front_obs = []
        self.confirmed_t = self.confirmed_t if self.confirmed_t is not None else t
        dets = tuple(v.detections[-1] for v in views if v.detections)
        # evidence may be deferred (a callable drawing the annotated frame when it is kept)
        evidence = tuple(v.evidence() if callable(v.evidence) else v.evidence for v in views
                         if v.evidence is not None)
        alarm = Alarm(alarm_id=str(uuid.uuid4()), uav_id=self.p.uav_id, t=t, kind="fire",
                      state="confirmed", track_id=dets[-1].track_id if dets else None,
                      position=(est.x, est.y), position_sigma=sigma, detections=dets,
                      evidence=evidence,
                      message=f"fire confirmed from {len(views)} of {self.p.n_views} views at "
                              f"({est.x:.2f}, {est.y:.2f}) m ± {sigma:.2f} m")
        self.alarms.append(alarm)
        self._log("alarm", alarm_id=alarm.alarm_id, position=[round(est.x, 4), round(est.y, 4)],
                  sigma=round(sigma, 4), views=len(views), evidence=len(evidence))
        for sink in self.alarm_sinks:
            sink(alarm)
        self.candidate = None
        # observe from the edge of the safe circle around the fused estimate, at the bearing
        # the vehicle is on (a short spiral from where it is)
        R = self.p.circle
        q = np.asarray(self._leg.reference(t).pos, float)
        b = bearing((est.x, est.y), q)
        rq = math.hypot(q[0] - est.x, q[1] - est.y)
        target = np.array([est.x + R * math.cos(b), est.y + R * math.sin(b), self.p.confirm_z])
        self._leg = PathLeg([q, target], self.p.transit_speed, t, self.p.accel) if rq >= R \
            else PathLeg(arc_points((est.x, est.y), b, b, rq, R, q[2], target[2]),
                         self.p.transit_speed, t, self.p.accel)
        self._still_since = None
        self._go(State.OBSERVE, position=[round(est.x, 4), round(est.y, 4)])

    def spread_estimate(self, k: int = -1) -> SpreadEstimate | None:
        """Rate of spread of confirmed fire ``k`` from its front observations (None when
        too few: :func:`firesight.uav.front.estimate_spread`)."""
        if not self.fronts:
            return None
        p = self.p
        return estimate_spread(self.fronts[k], None if p.spread_axis < 0 else p.spread_axis,
                               p.spread_min_frames, p.spread_min_span)

    def _after_observe(self, t: float) -> None:
        if self.p.estimate_spread and self.fronts:
            est = self.spread_estimate()
            self._log("spread", fire=len(self.confirmed) - 1,
                      **(est.to_json() if est is not None else {"ros_m_s": None}))
        if self.p.resume_after_observe:
            self._resume(t)
        else:
            q = np.asarray(self._leg.reference(t).pos, float)
            self._leg = self._routed_leg(q, np.array([self.home[0], self.home[1], q[2]]), t)
            self._go(State.RETURN)

    # ------------------------------------------------------------------ perception
    def _revisit_ok(self, x: float, y: float) -> bool | None:
        """None when no rejected place is near; else whether this sighting may start a revisit."""
        for q in self._places:
            if math.hypot(x - q.x, y - q.y) <= self.p.reject_radius:
                return q.revisits < self.p.revisits and self.s - q.s >= self.p.revisit_after
        return None

    def on_frame(self, t: float, sightings: Sequence[Sighting],
                 image: np.ndarray | Callable[[], np.ndarray] | None = None) -> None:
        """Feed one camera frame's geolocated fire detections (and the frame, for evidence:
        an image, or a callable returning it — called only for the frames an alarm keeps)."""
        p = self.p
        fires = [s for s in sightings if s.detection.kind == "fire"
                 and p.min_area_m2 <= s.area_m2 <= p.max_area_m2]
        if fires and self.first_detection_t is None:
            self.first_detection_t = t
        if p.estimate_spread and self.phase in (State.HOVER, State.OBSERVE):
            self._front(t, sightings)
        if self.phase is State.SEARCH:
            self._cluster(t, fires)
        elif self.phase is State.HOVER:
            # the area gate makes candidates; looking again at one, half of it is enough (a
            # fire near the gate's size flickers across it)
            fires = [s for s in sightings if s.detection.kind == "fire"
                     and 0.5 * p.min_area_m2 <= s.area_m2 <= p.max_area_m2]
            view = self._views[self._view_k]
            view.frames += 1
            c = self.candidate
            assert c is not None
            near = [s for s in fires if math.hypot(s.geo.x - c.x, s.geo.y - c.y) <= p.gate]
            if near:
                best = min(near, key=lambda s: math.hypot(s.geo.x - c.x, s.geo.y - c.y))
                view.matched += 1
                (view.areas_clipped if best.clipped else view.areas).append(best.area_m2)
                view.geos.append(best.geo)
                view.detections.append(best.detection)
                if image is not None:
                    view.evidence = image
        elif self.phase is State.OBSERVE and t - self._last_obs >= 1.0:
            for s in fires:
                if self._near(self.confirmed, s.geo.x, s.geo.y, p.gate):
                    self._last_obs = t
                    self._log("observation", track_id=s.detection.track_id,
                              position=[round(s.geo.x, 4), round(s.geo.y, 4)],
                              area_m2=round(s.area_m2, 5))
                    break

    def _front(self, t: float, sightings: Sequence[Sighting]) -> None:
        """One front observation: the union hull of the fire sightings within ``front_r`` of
        the candidate (hover) or the last confirmed fire (observation); skipped when one of
        them is clipped by the image border (its extent is then not the fire's)."""
        if self.phase is State.HOVER:
            if self.candidate is None:
                return
            cx, cy, store = self.candidate.x, self.candidate.y, self._front_obs
        else:
            if not self.confirmed:
                return
            (cx, cy), store = self.confirmed[-1], self.fronts[-1]
        r = self.p.front_r
        near = [s for s in sightings if s.detection.kind == "fire" and s.hull is not None
                and math.hypot(s.geo.x - cx, s.geo.y - cy) <= r]
        if not near or any(s.clipped for s in near):
            return
        pts = np.vstack([s.hull for s in near]).astype(np.float32)
        store.append(FrontObservation(t, cv2.convexHull(pts)[:, 0, :].astype(float),
                                      self.front_segment))

    def _cluster(self, t: float, fires: Sequence[Sighting]) -> None:
        """Ground clustering of the search's sightings; a cluster seen in ``candidate_frames``
        frames becomes the candidate (the largest when several are ready)."""
        p = self.p
        self._clusters = [c for c in self._clusters if t - c.t_last <= p.cluster_memory]
        for s in fires:
            x, y = s.geo.x, s.geo.y
            if self._near(self.confirmed, x, y, p.reject_radius):
                continue
            if self._revisit_ok(x, y) is False:
                continue
            near = [c for c in self._clusters if math.hypot(c.x - x, c.y - y) <= p.gate]
            if near:
                min(near, key=lambda c: math.hypot(c.x - x, c.y - y)).add(s, t)
            else:
                self._clusters.append(_Cluster(x, y, t, t, 1, s.area_m2, [s]))
        ready = [c for c in self._clusters if c.frames >= p.candidate_frames]
        if not ready:
            return
        best = max(ready, key=lambda c: c.area_max)
        recent = best.sightings[-max(p.candidate_frames, 1):]
        geo = _view_mean([s.geo for s in recent])
        revisit = self._revisit_ok(geo.x, geo.y) is True
        self._log("candidate", track_id=recent[-1].detection.track_id, frames=best.frames,
                  area_m2=round(float(best.area_max), 5),
                  position=[round(geo.x, 4), round(geo.y, 4)],
                  **({"revisit": True} if revisit else {}))
        self._clusters.clear()
        self._start_confirm(t, geo)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _route_poly(pts: np.ndarray, c: tuple[float, float], radius: float) -> np.ndarray:
    """Reroute each segment of ``pts`` around the circle (see :func:`route_around`)."""
    out = [pts[0]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        out.extend(route_around(a, b, c, radius)[1:])
    return np.array(out)


def _view_mean(geos: Sequence[GeoEstimate]) -> GeoEstimate:
    """Mean of one view's per-frame estimates. σ: the independent part (pixel noise) of the mean
    covariance over n, floored by the frames' scatter over n, plus the correlated part (pose,
    extent) undiminished — a slowly wandering pose error does not average out over a hover."""
    xs = np.array([g.x for g in geos])
    ys = np.array([g.y for g in geos])
    n = len(geos)
    k = np.mean([np.array(g.cov_corr) for g in geos], axis=0)
    c = (np.mean([np.array(g.cov) for g in geos], axis=0) - k) / n
    scatter = np.cov(np.vstack([xs, ys])) / n if n > 1 else np.zeros((2, 2))
    c = c + scatter + k
    return GeoEstimate(float(xs.mean()), float(ys.mean()), ((c[0, 0], c[0, 1]),
                                                            (c[1, 0], c[1, 1])), n,
                       ((k[0, 0], k[0, 1]), (k[1, 0], k[1, 1])))
