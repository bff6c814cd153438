"""The simulation loop: physics + control at ``physics_hz``, camera + detector at the frame rate.

Every rendered frame goes through the real detector (:func:`firesight.methods.registry.
make_detector` with the scenario's ``sim.method``); its detections are geolocated
(:mod:`firesight.uav.geo`) and drive the :class:`~firesight.uav.mission.Mission`. Alarms go to
every alarm sink (callables taking :class:`firesight.types.Alarm` — e.g. a ground-station
client). Frame sinks (callables taking ``(FrameResult, annotated RGB image, Mission)``) receive
every processed frame (the onboard video writer is one).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from ..config import Config
from ..flow.camera_motion import fit_homography_features
from ..io.draw import annotate
from ..methods.registry import make_detector
from ..pipeline.detector import Detector
from ..types import Frame, FrameResult
from .camera import Camera, Pose
from .control import Controller
from .dynamics import rk4_step
from .estimation import Navigation
from .front import ground_hull
from .geo import geolocate, with_extent
from .mission import AlarmSink, Mission, Sighting, State
from .oracle import Oracle
from .planner import lawnmower
from .scenario import Scenario
from .scene import Scene
from .wind import DrydenTurbulence

__all__ = ["Simulator", "SimResult", "LOG_COLUMNS", "FrameSink", "build_scene"]

FrameSink = Callable[[FrameResult, np.ndarray, Mission], None]

LOG_COLUMNS = ("t", "x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz",
               "x_ref", "y_ref", "z_ref", "theta_ref", "phi_ref", "uc1", "uc2", "uc3", "uc4",
               "state", "hover")
STATES = ("takeoff", "search", "confirm", "observe", "return", "done")
_NEAR_FIRE = (State.APPROACH, State.SETTLE, State.HOVER, State.OBSERVE)
"""Phases that must keep the safe radius from the fire being confirmed / observed — once the
first viewpoint is reached (a candidate found closer than the radius is left first on the
shortest line; counted apart). Circling a distractor near an unknown fire is not counted, as
the search passing over a fire is not."""
_PERCEIVE = (State.SEARCH, State.SETTLE, State.HOVER, State.OBSERVE)
"""``sim.detect = "mission"``: the states whose frames are rendered and detected (the mission
reads sightings in search, hover and observe; settle warms the motion detector up)."""


@dataclass
class SimResult:
    """What one run produced: the trajectory log, the mission log, alarms and the summary."""

    scenario: Scenario
    log: np.ndarray
    records: list[dict[str, Any]]
    alarms: list
    summary: dict[str, Any]
    path_waypoints: np.ndarray
    detector_ms: list[float] = field(default_factory=list)


def build_scene(sc: Scenario) -> Scene:
    """The :class:`Scene` of a scenario."""
    return Scene(sc.field, sc.fires, sc.distractors, ground=sc.ground, wind=sc.wind.vector,
                 seed=sc.seed, px_per_m=sc.sim.px_per_m or None, noise=sc.sim.noise,
                 smoke=sc.sim.smoke)


class Simulator:
    """Runs one scenario.

    Parameters
    ----------
    scenario:
        What to fly.
    render:
        False skips the camera, the detector and the mission's perception (dynamics, control and
        the search only: the speed case of ≥ 50× real time).
    method, config:
        Override the scenario's detector method / give its :class:`~firesight.config.Config`.
    alarm_sinks, frame_sinks:
        Receive alarms / processed frames.
    """

    def __init__(self, scenario: Scenario, render: bool = True, method: str | None = None,
                 config: Config | None = None, alarm_sinks: Sequence[AlarmSink] = (),
                 frame_sinks: Sequence[FrameSink] = (), detector: Detector | None = None):
        self.sc = scenario
        self.render = render
        self.method = method or scenario.sim.method
        self.camera = Camera(scenario.camera)
        self.controller = Controller(scenario.vehicle, scenario.control,
                                     dt=1.0 / scenario.sim.physics_hz)
        m = scenario.mission
        self.home = (*scenario.home_xy, 0.0)
        self.path = lawnmower(scenario.field, m.spacing, m.altitude, m.speed, m.path_margin,
                              start=scenario.home_xy)
        self.mission = Mission(self.path, m, self.home, alarm_sinks, fence=scenario.field)
        self.frame_sinks = list(frame_sinks)
        self.oracle = None
        if scenario.sim.perception == "oracle":
            render = self.render = False
            self.oracle = Oracle(self.camera, scenario.fires, scenario.distractors,
                                 scenario.sim.pixel_sigma, scenario.seed,
                                 frame_period=1.0 / scenario.camera.fps)
        self.scene = build_scene(scenario) if render else None
        self.detector = detector or (make_detector(self.method, config) if render else None)
        self._rng = np.random.default_rng(scenario.seed + 5)
        self.nav: Navigation | None = None
        self._front_ref: tuple[Any, np.ndarray, np.ndarray] | None = None
        self._front_seg = 0
        self._idle = False  # sim.detect = "mission": frames are being skipped
        self._skipped = 0

    # ------------------------------------------------------------------ perception
    def _measured_pose(self, s: Sequence[float]) -> Pose:
        sp = self.sc.sim
        pose = Pose.from_state(tuple(s))
        if sp.position_sigma > 0 or sp.attitude_sigma > 0:
            n = self._rng.standard_normal(6)
            pose = Pose(pose.x + sp.position_sigma * n[0], pose.y + sp.position_sigma * n[1],
                        pose.z + sp.position_sigma * n[2], pose.roll + sp.attitude_sigma * n[3],
                        pose.pitch + sp.attitude_sigma * n[4], pose.yaw + sp.attitude_sigma * n[5])
        return pose

    def _sightings(self, result: FrameResult, pose: Pose) -> tuple[FrameResult, list[Sighting]]:
        """Geolocate every detection: the result with positions filled in, and the sightings.

        σ per frame: the pixel noise (independent between frames) ⊕ the pose σ (the filter's
        covariance with ``sim.estimator = "kf"``, correlated between frames) ⊕ the blob's extent
        (``extent_sigma`` × its equivalent diameter, correlated)."""
        sp = self.sc.sim
        nav = self.nav
        pose_sig: tuple[float, ...] | None = None
        if nav is not None:
            e = nav.estimate
            a = e.att_sigma
            pose_sig = (*(math.sqrt(v) for v in e.pos_var), a, a, a)
        cam = self.camera
        out = []
        depth = max(1e-3, cam.center(pose)[2])
        px_area = (depth / cam.params.fx) * (depth / cam.params.fy) / max(
            1e-3, math.cos(math.radians(cam.params.tilt_deg))) ** 2
        dets = []
        h_inv = None
        if (sp.perception == "detector" and self.sc.mission.estimate_spread
                and self.mission.phase in (State.HOVER, State.OBSERVE) and result.detections):
            h_inv = self._front_projection(result, pose)
        for det in result.detections:
            try:
                geo = geolocate(cam, pose, det.centroid[0], det.centroid[1],
                                pixel_sigma=sp.pixel_sigma, position_sigma=sp.position_sigma,
                                attitude_sigma=sp.attitude_sigma, pose_sigmas=pose_sig,
                                pose_correlated=nav is not None)
            except Exception:  # a ray above the horizon: not on the ground
                dets.append(det)
                continue
            det = dataclasses.replace(det, position=(geo.x, geo.y), position_sigma=geo.sigma)
            dets.append(det)
            x, y, w, h = det.bbox
            clipped = x <= 0 or y <= 0 or x + w >= cam.params.width or y + h >= cam.params.height
            area = det.area * px_area
            if sp.extent_sigma > 0:
                geo = with_extent(geo, sp.extent_sigma * 2.0 * math.sqrt(area / math.pi))
            hull = ground_hull(result.mask, det.bbox, h_inv) if h_inv is not None else None
            out.append(Sighting(det, geo, area, clipped, hull))
        return dataclasses.replace(result, detections=tuple(dets)), out

    def _front_projection(self, result: FrameResult, pose: Pose) -> np.ndarray | None:
        """Image → ground homography for the front's masks: through the pose of the first frame
        of this hover (the *segment*'s reference) composed with this frame's registration to
        it (corners tracked on the static ground, :func:`firesight.flow.camera_motion.
        fit_homography_features`). The navigation error drifts (GNSS bias, time-correlated
        noise) and would move the front with it; registered, it is frozen at the reference's,
        a constant offset per hover that the rate fit absorbs (:func:`~firesight.uav.front.
        estimate_spread`). None when the registration fails (the frame is skipped)."""
        m = self.mission
        key = (m.phase, m.phase_started)  # one segment per hover / observation hold
        gray = cv2.cvtColor(result.frame.image, cv2.COLOR_RGB2GRAY)
        ref = self._front_ref
        if ref is None or ref[0] != key:
            h_inv = np.linalg.inv(self.camera.ground_homography(pose))
            self._front_seg += 1
            self._front_ref = (key, gray, h_inv)
            m.front_segment = self._front_seg
            return h_inv
        fit = fit_homography_features(ref[1], gray)
        if fit.map is None:
            return None
        m.front_segment = self._front_seg
        return ref[2] @ fit.map

    # ------------------------------------------------------------------ loop
    def run(self, progress: Callable[[float], None] | None = None) -> SimResult:
        sc, mission, ctl = self.sc, self.mission, self.controller
        veh = sc.vehicle
        dt = 1.0 / sc.sim.physics_hz
        n_steps = int(math.ceil(sc.duration / dt))
        frame_period = 1.0 / sc.camera.fps
        log_every = max(1, int(round(sc.sim.physics_hz / sc.sim.log_hz)))
        wx, wy = sc.wind.vector
        gust = sc.wind.gust
        gx = gy = 0.0
        tau_g = 2.0
        state: tuple[float, ...] = (self.home[0], self.home[1], 0.0) + (0.0,) * 13
        turb = (DrydenTurbulence(sc.wind.direction, sc.wind.w20 if sc.wind.w20 >= 0
                                 else sc.wind.speed, dt, np.random.default_rng(sc.seed + 77))
                if sc.wind.turbulence == "dryden" else None)
        tx = ty = tz = 0.0
        n_delay = int(round(veh.motor_delay / dt))
        cmd_queue: deque[tuple[float, ...]] = deque()
        bat = sc.battery
        energy_j = bat.capacity_wh * 3600.0
        used_j = 0.0
        u_hover = veh.mass * veh.g / 4.0
        bat_on, bat_avionics, bat_hover = bat.enabled, bat.avionics_power_w, bat.hover_power_w
        rth_t: float | None = None
        nav = self.nav = (Navigation(sc.sensors, dt, sc.seed, state)
                          if sc.sim.estimator == "kf" else None)
        est = state
        rows: list[tuple[float, ...]] = []
        records: list[dict[str, Any]] = []
        n_events = 0
        next_frame = 0.0
        frame_idx = 0
        det_ms: list[float] = []
        first_fire_t: float | None = None
        hover_err: list[float] = []
        wall0 = time.perf_counter()
        cpu0 = time.process_time()
        t = 0.0
        state_code = {s: i for i, s in enumerate(STATES)}
        done_at: float | None = None
        fires_xy = [(f.x, f.y) for f in sc.fires]
        match = max(sc.mission.reject_radius, 2 * sc.mission.gate)
        near_min: float | None = None
        hover_phase = State.HOVER
        for k in range(n_steps):
            t = k * dt
            mission.step(t, est[:3], est[6:9])
            ref = mission.reference(t)
            out = ctl(est, ref)
            prev = state
            if gust > 0:
                a = dt / tau_g
                n1, n2 = self._rng.standard_normal(2)
                gx += -a * gx + gust * math.sqrt(2 * a) * n1
                gy += -a * gy + gust * math.sqrt(2 * a) * n2
            if turb is not None:
                air = math.hypot(state[6] - wx, state[7] - wy)
                tx, ty, tz = turb.step(state[2], air)
            cmds = out.commands
            if n_delay:
                cmd_queue.append(cmds)
                cmds = cmd_queue.popleft() if len(cmd_queue) > n_delay else (0.0,) * 4
            state = rk4_step(state, cmds, dt, veh, (wx + gx + tx, wy + gy + ty, tz))
            if bat_on:
                # Σ_i (max(u_i, 0)/u_hover)^1.5, summed left to right as sum() did
                u1, u2, u3, u4 = state[12:16]
                used_j += dt * (bat_avionics + bat_hover * 0.25 * (
                    (max(u1, 0.0) / u_hover) ** 1.5 + (max(u2, 0.0) / u_hover) ** 1.5
                    + (max(u3, 0.0) / u_hover) ** 1.5 + (max(u4, 0.0) / u_hover) ** 1.5))
                if rth_t is None and k % 200 == 0 and mission.state not in ("return", "done") \
                        and mission.state != "takeoff":
                    home_d = math.hypot(est[0] - self.home[0], est[1] - self.home[1])
                    need = (home_d / sc.mission.transit_speed + est[2] / max(
                        sc.mission.takeoff_speed, 0.1)) * bat.hover_power_w * bat.rth_factor
                    if energy_j - used_j - need < bat.reserve * energy_j:
                        rth_t = t
                        mission.return_home(t, "battery")
            if state[2] < 0.0:  # ground contact
                st = list(state)
                st[2] = 0.0
                st[8] = max(0.0, st[8])
                state = tuple(st)
            if nav is not None:
                acc = ((state[6] - prev[6]) / dt, (state[7] - prev[7]) / dt,
                       (state[8] - prev[8]) / dt)
                est = nav.step(state, acc, t + dt).state
            else:
                est = state
            phase = mission.phase
            hovering = phase is hover_phase
            if phase in _NEAR_FIRE and fires_xy and (
                    mission.on_circle or mission.phase is State.OBSERVE):
                # the true fire(s) the vehicle knows of: the one it is confirming, or observing
                known = ([(mission.candidate.x, mission.candidate.y)]
                         if mission.candidate is not None else mission.confirmed[-1:])
                d = min((math.hypot(state[0] - fx, state[1] - fy) for fx, fy in fires_xy
                         if any(math.hypot(fx - kx, fy - ky) <= match for kx, ky in known)),
                        default=None)
                if d is not None:
                    near_min = d if near_min is None else min(near_min, d)
            if hovering:
                hover_err.append((state[0] - ref.pos[0]) ** 2 + (state[1] - ref.pos[1]) ** 2)
            if k % log_every == 0:
                rows.append((t + dt, *state[:9], *ref.pos, out.theta_r, out.phi_r,
                             *out.commands, state_code[mission.state], float(hovering)))
            if (self.render or self.oracle is not None) and t + dt >= next_frame - 1e-9:
                next_frame += frame_period
                if not self._skip_frame():
                    ms, fire_seen = (self._frame(t + dt, frame_idx, state, records)
                                     if self.render
                                     else self._oracle_frame(t + dt, frame_idx, state, records))
                    det_ms.append(ms)
                    if fire_seen and first_fire_t is None:
                        first_fire_t = t + dt
                frame_idx += 1
            if len(mission.events) > n_events:
                records.extend(mission.events[n_events:])
                n_events = len(mission.events)
            if progress is not None and k % 2000 == 0:
                progress(t)
            if mission.done:
                done_at = done_at if done_at is not None else t
                if t - done_at > 1.0:
                    break
        wall = time.perf_counter() - wall0
        self._cpu = time.process_time() - cpu0
        log = np.array(rows, float)
        self._near_min = near_min
        self._battery = (used_j / 3600.0, (1 - used_j / energy_j) if energy_j > 0 else None,
                         rth_t)
        summary = self._summary(log, t + dt, wall, frame_idx, det_ms, first_fire_t, hover_err)
        records.append({"t": round(t + dt, 4), "type": "summary", **summary})
        return SimResult(sc, log, records, mission.alarms, summary, self.path.waypoints, det_ms)

    def _skip_frame(self) -> bool:
        """``sim.detect = "mission"``: skip this camera frame (neither rendered nor detected)
        outside :data:`_PERCEIVE`; the detector is reset when detection resumes (its previous
        frame is then seconds old). Never with a frame sink or without rendering."""
        if self.sc.sim.detect != "mission" or self.frame_sinks or not self.render:
            return False
        if self.mission.phase in _PERCEIVE:
            if self._idle:
                assert self.detector is not None
                self.detector.reset()
                self._idle = False
            return False
        self._idle = True
        self._skipped += 1
        return True

    def _point_gimbal(self, est: Pose) -> None:
        """A gimbal camera looks at the candidate / confirmed fire while confirming/observing,
        straight down otherwise; commanded from the estimated pose."""
        if not self.camera.params.gimbal:
            return
        m = self.mission
        c = m.candidate
        aim: tuple[float, float, float] | None = None
        if m.state == "confirm" and c is not None:
            aim = (c.x, c.y, 0.0)
        elif m.state == "observe" and m.confirmed:
            aim = (*m.confirmed[-1], 0.0)
        self.camera.point(est, aim)

    def _frame(self, t: float, idx: int, state: tuple[float, ...],
               records: list[dict[str, Any]]) -> tuple[float, bool]:
        assert self.scene is not None and self.detector is not None
        true_pose = Pose.from_state(state)
        pose = (Pose.from_state(self.nav.estimate.state) if self.nav is not None
                else self._measured_pose(state))
        self._point_gimbal(pose)
        img, ir = self.scene.render(self.camera, true_pose, t, ir=self.sc.sim.ir)
        frame = Frame(img, idx, t, f"{idx:06d}", self.sc.name, ir, pose)
        t0 = time.perf_counter()
        result = self.detector.process(frame)
        ms = (time.perf_counter() - t0) * 1e3
        result, sightings = self._sightings(result, pose)
        # the annotated view is drawn only when something keeps it: a frame sink (the video)
        # draws every frame; a confirmation hover's evidence only for the frames an alarm keeps
        # (a deferred drawing, its text taken now)
        annotated: np.ndarray | None = None
        if self.frame_sinks:
            annotated = self._overlay(result, sightings)
            self.mission.on_frame(t, sightings, annotated)
        elif self.mission.phase is State.HOVER:
            text = self._overlay_text(result)
            self.mission.on_frame(t, sightings,
                                  lambda: self._overlay(result, sightings, text))
        else:
            self.mission.on_frame(t, sightings, None)
        fire_seen = False
        gate = self.sc.mission.gate
        for s in sightings:
            for f in self.sc.fires:
                fx, fy = f.center(t)
                if f.diameter(t) > 0 and math.hypot(s.geo.x - fx, s.geo.y - fy) <= gate:
                    fire_seen = True
        if result.detections:
            records.append({"t": round(t, 4), "type": "detection", "frame": idx,
                            "pose": {k: round(v, 4) for k, v in pose.to_json().items()},
                            "detections": [d.to_json() for d in result.detections]})
        for sink in self.frame_sinks:
            sink(result, annotated, self.mission)
        return ms, fire_seen

    def _oracle_frame(self, t: float, idx: int, state: tuple[float, ...],
                      records: list[dict[str, Any]]) -> tuple[float, bool]:
        """:mod:`firesight.uav.oracle` sightings instead of rendering + detection."""
        assert self.oracle is not None
        pose = (Pose.from_state(self.nav.estimate.state) if self.nav is not None
                else self._measured_pose(state))
        self._point_gimbal(pose)
        dets = self.oracle.detections(Pose.from_state(state), t)
        w, h = self.camera.size
        frame = Frame(np.zeros((1, 1, 3), np.uint8), idx, t, f"{idx:06d}", self.sc.name, None,
                      pose)
        result = FrameResult(frame, np.zeros((1, 1), bool), tuple(dets))
        result, sightings = self._sightings(result, pose)
        self.mission.on_frame(t, sightings, None)
        gate = self.sc.mission.gate
        seen = any(f.diameter(t) > 0 and math.hypot(s.geo.x - f.center(t)[0],
                                                     s.geo.y - f.center(t)[1]) <= gate
                   for s in sightings for f in self.sc.fires)
        return 0.0, seen

    def _overlay_text(self, result: FrameResult) -> str:
        """The status line of the annotated view (the mission's state at this frame)."""
        m = self.mission
        p = result.frame.pose
        text = f"t={result.frame.t:6.2f}s  {m.state.upper()}"
        if m.state == "confirm":
            text += f" view {m.view_index + 1}/{m.p.n_views} {m.phase.value}"
        if p is not None:
            text += f"  pos ({p.x:.2f}, {p.y:.2f}, {p.z:.2f})"
        return text

    def _overlay(self, result: FrameResult, sightings: list[Sighting],
                 text: str | None = None) -> np.ndarray:
        """The annotated view: boxes, ground positions and the status line (``text``, taken
        when the frame was processed; default: the mission's state now)."""
        img = annotate(result)
        for s in sightings:
            x, y, w, h = s.detection.bbox
            cv2.putText(img, f"({s.geo.x:.2f}, {s.geo.y:.2f}) m", (x, min(img.shape[0] - 4,
                        y + h + 14)), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 0), 1,
                        cv2.LINE_AA)
        if text is None:
            text = self._overlay_text(result)
        cv2.putText(img, text, (6, img.shape[0] - 24), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (255, 255, 255), 1, cv2.LINE_AA)
        return img

    def _summary(self, log: np.ndarray, t_end: float, wall: float, frames: int,
                 det_ms: list[float], first_fire_t: float | None,
                 hover_err: list[float]) -> dict[str, Any]:
        m = self.mission
        sc = self.sc
        geo_err = []
        false_alarms = 0
        match = max(sc.mission.reject_radius, 2 * sc.mission.gate)
        fire_alarm_t: dict[int, float] = {}
        for a in m.alarms:
            d = [math.hypot(a.position[0] - f.center(a.t)[0], a.position[1] - f.center(a.t)[1])
                 for f in sc.fires]
            if d and min(d) <= match:
                geo_err.append(min(d))
                i = int(np.argmin(d))
                fire_alarm_t.setdefault(i, a.t)
            else:
                false_alarms += 1
        true_cand = [c["t"] for c in m.candidates
                     if any(math.hypot(c["x"] - f.x, c["y"] - f.y) <= match for f in sc.fires)]
        near = getattr(self, "_near_min", None)
        search = log[log[:, LOG_COLUMNS.index("state")] == STATES.index("search")] \
            if len(log) else log
        track_rms = float(np.sqrt(np.mean((search[:, 1] - search[:, 10]) ** 2
                                          + (search[:, 2] - search[:, 11]) ** 2))) \
            if len(search) else None

        def r(v: float | None, nd: int = 3) -> float | None:
            return None if v is None else round(float(v), nd)

        return {
            "scenario": sc.name,
            "method": self.method if self.render else None,
            "perception": sc.sim.perception,
            "rendered": self.render,
            "sim_time_s": r(t_end, 2),
            "wall_time_s": r(wall, 2),
            "realtime_factor": r(t_end / wall if wall > 0 else float("inf"), 2),
            "frames": frames,
            "detector_ms_mean": r(float(np.mean(det_ms)) if det_ms else None, 2),
            "fires": len(sc.fires),
            "time_to_first_detection_s": r(first_fire_t, 2),
            "time_to_first_candidate_s": r(m.candidate_t, 2),
            "time_to_confirmation_s": r(m.confirmed_t, 2),
            "alarms": len(m.alarms),
            "false_alarms": false_alarms,
            "rejected_candidates": len(m.rejected),
            "geolocation_error_m": [r(e, 4) for e in geo_err],
            "alarm_positions": [[r(a.position[0], 4), r(a.position[1], 4)] for a in m.alarms],
            "alarm_sigma_m": [r(a.position_sigma, 4) for a in m.alarms],
            "hover_rms_m": r(math.sqrt(np.mean(hover_err)) if hover_err else None, 4),
            "search_tracking_rms_m": r(track_rms, 4),
            "final_state": m.state,
            "fires_confirmed": len(fire_alarm_t),
            "fires_missed": len(sc.fires) - len(fire_alarm_t),
            "time_to_first_true_detection_s": r(first_fire_t, 2),
            "time_to_first_true_candidate_s": r(min(true_cand) if true_cand else None, 2),
            "time_to_first_true_confirmation_s": r(min(fire_alarm_t.values())
                                                    if fire_alarm_t else None, 2),
            "confirmation_times_s": [r(fire_alarm_t.get(i)) for i in range(len(sc.fires))],
            "candidates": len(m.candidates),
            "false_alarms_per_hour": r(false_alarms / (t_end / 3600.0) if t_end > 0 else None, 3),
            "safe_radius_m": sc.mission.view_radius,
            "min_fire_distance_confirm_m": r(near, 3),
            "timeouts": sum(1 for e in m.events if e["type"] == "timeout"),
            "candidates_found_inside_radius": sum(
                1 for e in m.events if e["type"] == "brake"
                and e["start_distance"] < sc.mission.circle),
            "failure": m.failure,
            "time_in_state_s": {k: r(v, 2) for k, v in m.time_in.items() if v > 0},
            "battery_used_wh": r(self._battery[0], 2) if sc.battery.enabled else None,
            "battery_left": r(self._battery[1], 3) if sc.battery.enabled else None,
            "return_home_battery_s": r(self._battery[2], 2),
            "estimator": sc.sim.estimator,
            "cpu_time_s": r(self._cpu, 2),
            "realtime_factor_cpu": r(t_end / self._cpu if self._cpu > 0 else None, 2),
            **self._spread_summary(),
            **({"detect": "mission", "frames_skipped": self._skipped}
               if sc.sim.detect == "mission" else {}),
            **({"smoke": sc.sim.smoke} if sc.sim.smoke != "exact" else {}),
        }

    def _spread_summary(self) -> dict[str, Any]:
        """Rate of spread of each confirmed fire (its front observations) against the
        simulated truth of the nearest true fire (:meth:`Spread.truth`; 0 for a fire that does
        not spread)."""
        m, sc = self.mission, self.sc
        if not sc.mission.estimate_spread:
            return {}
        rows = []
        for k, (cx, cy) in enumerate(m.confirmed):
            est = m.spread_estimate(k)
            t_c = m.alarms[k].t if k < len(m.alarms) else 0.0
            d = [math.hypot(cx - f.center(t_c)[0], cy - f.center(t_c)[1]) for f in sc.fires]
            row: dict[str, Any] = {"confirmed": k, "front_frames": len(m.fronts[k]),
                                   "estimate": est.to_json() if est is not None else None}
            if d:
                i = int(np.argmin(d))
                f = sc.fires[i]
                truth = f.spread.truth() if f.spread is not None else {
                    "ros_m_s": 0.0, "radius_rate_m_s": f.growth / 2.0}
                row["fire"] = i
                row["truth"] = {k2: round(v, 5) for k2, v in truth.items()}
                if est is not None and truth["ros_m_s"] > 0:
                    row["ros_error_pct"] = round(100.0 * (est.ros / truth["ros_m_s"] - 1), 2)
                    row["radius_rate_error_pct"] = round(
                        100.0 * (est.radius_rate / truth["radius_rate_m_s"] - 1), 2)
                    if not est.direction_given and "direction_deg" in truth:
                        row["direction_error_deg"] = round(
                            (est.direction - truth["direction_deg"] + 180.0) % 360.0 - 180.0, 2)
            rows.append(row)
        errs = [row["ros_error_pct"] for row in rows if "ros_error_pct" in row]
        return {"rate_of_spread": rows, "ros_error_pct": errs[0] if errs else None,
                "ros_sigma_note": "σ: least-squares standard error, frames taken as "
                                  "independent (a lower bound)"}
