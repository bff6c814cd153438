"""The mission state machine (spec §9, thesis §1.2.1 and §3.3.1): search → confirm → observe.

- ``takeoff``: climb at the home point.
- ``search``: follow the lawnmower path. A track of fire detections that persists for
  ``candidate_frames`` frames, with a ground area in ``[min_area_m2, max_area_m2]`` and away from
  places already rejected or confirmed, becomes a *candidate* at its geolocated position.
- ``confirm``: fly to ``n_views`` viewpoints around the candidate at ``view_radius`` (the safe
  distance) and hover ``hover_time`` seconds at each (default three 6-s hovers, as in the lab
  experiment). A view is positive when a detection near the candidate is seen in at least
  ``view_min_fraction`` of its hover frames and — the option ``flicker_min`` > 0 — its ground area
  varies (coefficient of variation ≥ ``flicker_min`` over the frames where the blob does not
  touch the image border), as a flame does and a red roof does not.
  A negative view rejects at once when every view is required.
- ``observe`` (confirmed): raise the alarm (evidence images, fused position) to every alarm sink,
  hover over the fire for ``observe_time`` seconds, then resume the search (or, with
  ``resume_after_observe = false``, return home as in the lab experiment).
- rejected: remember the place and resume the search at the arc length where it was left.
- ``return``: back to the home point at the end of the path; then ``done``.
"""

from __future__ import annotations

import math
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..types import Alarm, Detection
from .control import Reference
from .geo import GeoEstimate, fuse
from .planner import Path

__all__ = ["MissionParams", "Sighting", "Mission", "Leg", "AlarmSink"]

AlarmSink = Callable[[Alarm], None]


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
    n_views: int = 3
    hover_time: float = 6.0
    settle_time: float = 1.0
    view_radius: float = 0.5
    confirm_altitude: float = -1.0
    views_required: int = 3
    view_min_fraction: float = 0.5
    flicker_min: float = 0.05
    candidate_frames: int = 3
    min_area_m2: float = 0.005
    max_area_m2: float = 1e6
    gate: float = 0.5
    reject_radius: float = 0.5
    observe_time: float = 8.0
    resume_after_observe: bool = True
    arrive_tol: float = 0.1
    return_home: bool = True
    uav_id: str = "uav-1"

    def __post_init__(self) -> None:
        for name in ("altitude", "speed", "spacing", "takeoff_speed", "transit_speed", "accel",
                     "hover_time", "gate", "reject_radius", "arrive_tol"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"mission.{name}", f"must be a positive number, got {v!r}")
        for name in ("settle_time", "view_radius", "observe_time", "flicker_min", "min_area_m2",
                     "max_area_m2"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v >= 0):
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

    @property
    def confirm_z(self) -> float:
        return self.altitude if self.confirm_altitude <= 0 else self.confirm_altitude

    @property
    def path_margin(self) -> float | None:
        return None if self.margin < 0 else self.margin


@dataclass(frozen=True, eq=False)
class Sighting:
    """A detection in one frame with its ground position (from :mod:`firesight.uav.geo`)."""

    detection: Detection
    geo: GeoEstimate
    area_m2: float
    clipped: bool = False
    """True when the blob touches the image border (its area is then not the object's)."""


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
        self.accel = accel
        if self.length * accel < speed * speed:  # triangular profile
            self.v_peak = math.sqrt(self.length * accel)
            self.t_acc = self.v_peak / accel
            self.t_cruise = 0.0
        else:
            self.v_peak = speed
            self.t_acc = speed / accel
            self.t_cruise = (self.length - speed * speed / accel) / speed
        self.speed = speed
        self.t0 = t0
        self.t_end = t0 + 2 * self.t_acc + self.t_cruise

    def reference(self, t: float) -> Reference:
        tau = t - self.t0
        if tau >= self.t_end - self.t0:
            return Reference(tuple(self.b))  # type: ignore[arg-type]
        a, vp, ta, tc = self.accel, self.v_peak, self.t_acc, self.t_cruise
        if tau <= 0:
            s, v, acc = 0.0, 0.0, 0.0
        elif tau < ta:
            s, v, acc = 0.5 * a * tau * tau, a * tau, a
        elif tau < ta + tc:
            s, v, acc = 0.5 * a * ta * ta + vp * (tau - ta), vp, 0.0
        else:
            r = 2 * ta + tc - tau
            s, v, acc = self.length - 0.5 * a * r * r, a * r, -a
        u = self.u
        return Reference(tuple(self.a + u * s), tuple(u * v), tuple(u * acc))  # type: ignore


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
    evidence: np.ndarray | None = None
    positive: bool = False


class Mission:
    """Generates the controller's reference and reacts to the detector's sightings.

    Call :meth:`reference` every control step and :meth:`on_frame` for every camera frame.
    ``events`` collects the mission log (state changes, candidates, views, alarms) as JSON-able
    dicts; ``alarms`` the alarms raised (also passed to each of ``alarm_sinks``).
    """

    def __init__(self, path: Path, params: MissionParams | None = None,
                 home: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 alarm_sinks: Sequence[AlarmSink] = ()):
        self.path = path
        self.p = params or MissionParams()
        self.home = np.asarray(home, float)
        self.alarm_sinks = list(alarm_sinks)
        self.events: list[dict[str, Any]] = []
        self.alarms: list[Alarm] = []
        self.state = "takeoff"
        self.s = 0.0
        self._v_path = 0.0
        self.resume_s = 0.0
        self.rejected: list[tuple[float, float]] = []
        self.confirmed: list[tuple[float, float]] = []
        self._streak: dict[int, int] = {}
        self._leg = Leg(self.home, (self.home[0], self.home[1], path.waypoints[0][2]),
                        self.p.takeoff_speed, 0.0, self.p.accel)
        self._t = 0.0
        self._pos: tuple[float, ...] = tuple(float(v) for v in self.home)
        self._speed = 0.0
        self._phase = ""
        self._phase_t = 0.0
        self._last_obs = -1e9
        self._views: list[_View] = []
        self._view_k = 0
        self.candidate: GeoEstimate | None = None
        self.first_detection_t: float | None = None
        self.candidate_t: float | None = None
        self.confirmed_t: float | None = None
        self._log("state", state="takeoff")

    # ------------------------------------------------------------------ helpers
    def _log(self, type_: str, **kw: Any) -> None:
        self.events.append({"t": round(self._t, 4), "type": type_, **kw})

    def _set_state(self, state: str, **kw: Any) -> None:
        self.state = state
        self._log("state", state=state, **kw)

    @property
    def done(self) -> bool:
        return self.state == "done"

    @property
    def waypoint_index(self) -> int:
        """The path segment the search is on (or will resume on)."""
        return self.path.segment(self.s)

    def _near(self, places: list[tuple[float, float]], x: float, y: float, r: float) -> bool:
        return any(math.hypot(x - a, y - b) <= r for a, b in places)

    # ------------------------------------------------------------------ reference
    def reference(self, t: float, position: Sequence[float]) -> Reference:
        """The reference at time ``t`` given the vehicle ``position`` (advances the state)."""
        dt = max(0.0, t - self._t)
        self._t = t
        new = tuple(float(v) for v in position)
        if dt > 0:
            self._speed = math.dist(new, self._pos) / dt
        self._pos = new
        st = self.state
        if st == "takeoff":
            if t >= self._leg.t_end and abs(position[2] - self._leg.b[2]) < self.p.arrive_tol:
                self._set_state("search", waypoint=self.waypoint_index)
            return self._leg.reference(t)
        if st == "search":
            if self._phase == "rejoin":
                if t < self._leg.t_end:
                    return self._leg.reference(t)
                self._phase = ""
            # speed along the path: ramp up at ``accel``, slow down into each corner so the
            # vehicle can turn (v ≤ √(2·accel·d) with d the distance to the segment's end)
            a = self.p.accel
            d_end = self.path.segment_end(self.s) - self.s
            v_old = self._v_path
            v = min(self.path.speed, v_old + a * dt, math.sqrt(2.0 * a * max(d_end, 0.0))
                    + 0.02 * self.path.speed)
            self._v_path = v
            self.s = min(self.s + v * dt, self.path.length)
            if self.s >= self.path.length:
                self._finish(t)
            p, u = self.path.sample(self.s)
            k = v / self.path.speed
            acc = (v - v_old) / dt / self.path.speed if dt > 0 else 0.0
            return Reference(p, (u[0] * k, u[1] * k, u[2] * k),
                             (u[0] * acc, u[1] * acc, u[2] * acc))
        if st == "confirm":
            return self._confirm_reference(t, position)
        if st == "observe":
            if t - self._phase_t >= self.p.observe_time and t >= self._leg.t_end:
                if self.p.resume_after_observe:
                    self._resume(t, position)
                else:
                    self._leg = Leg(position, (self.home[0], self.home[1], position[2]),
                                    self.p.transit_speed, t, self.p.accel)
                    self._set_state("return")
            return self._leg.reference(t)
        return self._leg.reference(t)  # return / done

    def _finish(self, t: float) -> None:
        if self.p.return_home:
            end = self.path.waypoints[-1]
            self._leg = Leg(end, (self.home[0], self.home[1], end[2]), self.p.transit_speed, t,
                            self.p.accel)
            self._set_state("return")
        else:
            self._leg = Leg(self.path.waypoints[-1], self.path.waypoints[-1], 1.0, t)
            self._set_state("done")

    def _resume(self, t: float, position: Sequence[float]) -> None:
        self.s = self.resume_s
        p, _ = self.path.sample(self.s)
        self._leg = Leg(position, p, self.p.transit_speed, t, self.p.accel)
        self._phase = "rejoin"
        self._v_path = 0.0
        self._streak.clear()
        self._set_state("search", waypoint=self.waypoint_index, s=round(self.s, 3))

    def update_done(self, t: float, position: Sequence[float]) -> None:
        """Mark the return leg finished once the vehicle is home."""
        if self.state == "return" and t >= self._leg.t_end:
            if float(np.linalg.norm(np.asarray(position) - self._leg.b)) < self.p.arrive_tol:
                self._set_state("done")

    # ------------------------------------------------------------------ confirmation
    def _start_confirm(self, t: float, cand: GeoEstimate, position: Sequence[float]) -> None:
        self.candidate = cand
        self.resume_s = self.s
        self.candidate_t = self.candidate_t if self.candidate_t is not None else t
        bearing = math.atan2(position[1] - cand.y, position[0] - cand.x)
        z = self.p.confirm_z
        n = self.p.n_views
        angles = [bearing + 2 * math.pi * k / n for k in range(n)]
        self._views = [
            _View(np.array([cand.x + self.p.view_radius * math.cos(a),
                            cand.y + self.p.view_radius * math.sin(a), z]), a)
            for a in angles
        ]
        self._view_k = 0
        self._leg = Leg(position, self._views[0].target, self.p.transit_speed, t, self.p.accel)
        self._phase = "transit"
        self._set_state("confirm", candidate=cand.to_json(), waypoint=self.waypoint_index,
                        s=round(self.s, 3))

    def _confirm_reference(self, t: float, position: Sequence[float]) -> Reference:
        view = self._views[self._view_k]
        # arrived: the reference is at rest on the viewpoint, the vehicle within arrive_tol of it
        # and slower than arrive_tol per second (it may still be braking from the search speed)
        near = float(np.linalg.norm(np.asarray(position) - view.target)) < self.p.arrive_tol
        still = near and self._speed < self.p.arrive_tol
        if self._phase == "transit":
            if t >= self._leg.t_end and still:
                self._phase = "settle"
                self._phase_t = t
        elif self._phase == "settle":
            if not still:
                self._phase_t = t
            elif t - self._phase_t >= self.p.settle_time:
                self._phase = "hover"
                self._phase_t = t
                self._log("hover", view=self._view_k, target=[round(float(v), 3)
                                                               for v in view.target])
        elif self._phase == "hover" and t - self._phase_t >= self.p.hover_time:
            self._end_view(t, position)
        return self._leg.reference(t)

    def _end_view(self, t: float, position: Sequence[float]) -> None:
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
                  fraction=round(frac, 3), area_cv=round(cv, 4), positive=view.positive)
        n_pos = sum(v.positive for v in self._views)
        n_left = p.n_views - self._view_k - 1
        if n_pos + n_left < p.views_required:
            self._reject(t, position)
            return
        if n_left == 0:
            self._confirm(t, position)
            return
        self._view_k += 1
        nxt = self._views[self._view_k]
        c = self.candidate
        if c is not None:  # re-centre the remaining viewpoints on the refined estimate
            for v in self._views[self._view_k:]:
                v.target = np.array([c.x + p.view_radius * math.cos(v.bearing),
                                     c.y + p.view_radius * math.sin(v.bearing), v.target[2]])
        self._leg = Leg(position, nxt.target, p.transit_speed, t, self.p.accel)
        self._phase = "transit"

    def _reject(self, t: float, position: Sequence[float]) -> None:
        c = self.candidate
        assert c is not None
        self.rejected.append((c.x, c.y))
        self._log("rejected", position=[round(c.x, 4), round(c.y, 4)])
        self.candidate = None
        self._resume(t, position)

    def _confirm(self, t: float, position: Sequence[float]) -> None:
        views = [v for v in self._views if v.positive and v.geos]
        est = fuse([_view_mean(v.geos) for v in views])
        spread = np.array([[_view_mean(v.geos).x, _view_mean(v.geos).y] for v in views])
        sigma = math.hypot(est.sigma, float(np.sqrt(np.mean(np.var(spread, axis=0)))))
        self.confirmed.append((est.x, est.y))
        self.confirmed_t = self.confirmed_t if self.confirmed_t is not None else t
        dets = tuple(v.detections[-1] for v in views if v.detections)
        evidence = tuple(v.evidence for v in views if v.evidence is not None)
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
        z = self.p.confirm_z
        self._leg = Leg(position, (est.x, est.y, z), self.p.transit_speed, t, self.p.accel)
        self._phase_t = t
        self._set_state("observe", position=[round(est.x, 4), round(est.y, 4)])

    # ------------------------------------------------------------------ perception
    def on_frame(self, t: float, sightings: Sequence[Sighting],
                 image: np.ndarray | None = None) -> None:
        """Feed one camera frame's geolocated fire detections (and the frame, for evidence)."""
        self._t = max(self._t, t)
        p = self.p
        fires = [s for s in sightings if s.detection.kind == "fire"
                 and p.min_area_m2 <= s.area_m2 <= p.max_area_m2]
        if fires and self.first_detection_t is None:
            self.first_detection_t = t
        if self.state == "search" and self._phase != "rejoin":
            seen: dict[int, Sighting] = {}
            for s in fires:
                if self._near(self.rejected, s.geo.x, s.geo.y, p.reject_radius):
                    continue
                if self._near(self.confirmed, s.geo.x, s.geo.y, p.reject_radius):
                    continue
                seen[s.detection.track_id] = s
            self._streak = {k: self._streak.get(k, 0) + 1 for k in seen}
            ready = [seen[k] for k, n in self._streak.items() if n >= p.candidate_frames]
            if ready:
                best = max(ready, key=lambda s: s.area_m2)
                self._log("candidate", track_id=best.detection.track_id, area_m2=round(
                    best.area_m2, 5), position=[round(best.geo.x, 4), round(best.geo.y, 4)])
                self._start_confirm(t, best.geo, self._pos)
        elif self.state == "confirm" and self._phase == "hover":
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
                det = best.detection
                view.detections.append(det)
                if image is not None:
                    view.evidence = image
        elif self.state == "observe" and t - self._last_obs >= 1.0:
            for s in fires:
                if self._near(self.confirmed, s.geo.x, s.geo.y, p.gate):
                    self._last_obs = t
                    self._log("observation", track_id=s.detection.track_id,
                              position=[round(s.geo.x, 4), round(s.geo.y, 4)],
                              area_m2=round(s.area_m2, 5))
                    break


def _view_mean(geos: Sequence[GeoEstimate]) -> GeoEstimate:
    """Mean of one view's per-frame estimates; σ from the mean covariance over √n, floored by the
    scatter of the frames."""
    xs = np.array([g.x for g in geos])
    ys = np.array([g.y for g in geos])
    n = len(geos)
    c = np.mean([np.array(g.cov) for g in geos], axis=0) / n
    scatter = np.cov(np.vstack([xs, ys])) / n if n > 1 else np.zeros((2, 2))
    c = c + scatter
    return GeoEstimate(float(xs.mean()), float(ys.mean()), ((c[0, 0], c[0, 1]),
                                                            (c[1, 0], c[1, 1])), n)
