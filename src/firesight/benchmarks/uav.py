"""Speed of the UAV simulator: dynamics + control alone (also with the Kalman filter and
turbulence of the field scenario), the oracle mission loop, rendering, rendering + detection,
and the whole mission loop — against the targets ≥ 50× real time without rendering and ≥ 1× real
time with rendering + detection at the camera's frame rate (issue 7; issue 16 asks ≥ 100× and
≥ 5×).

The camera is always the Table 3.2 one (752 × 582); the ``sizes`` argument is not used.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..methods.registry import make_detector
from ..types import Frame
from ..uav.camera import Pose
from ..uav.scenario import load_scenario
from ..uav.sim import Simulator, build_scene
from . import Row

__all__ = ["run"]


def _loop(scenario: str, seconds: float, render: bool,
          **sim_kw: object) -> tuple[float, float, int]:
    sc = dataclasses.replace(load_scenario(scenario), duration=seconds)
    if sim_kw:
        sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, **sim_kw))
    sim = Simulator(sc, render=render)
    w0, c0 = time.perf_counter(), time.process_time()
    res = sim.run()
    return time.perf_counter() - w0, time.process_time() - c0, res.summary["frames"]


def run(sizes: list[tuple[int, int]], frames: int) -> list[Row]:
    rows = []
    sim_s = 30.0
    wall, cpu, _ = _loop("lab", sim_s, render=False)
    rows.append(Row("dynamics+control (200 Hz)", "-", wall / sim_s * 1e3,
                    f"ms per simulated s: {sim_s / wall:.0f}× real time "
                    f"({sim_s / cpu:.0f}× by CPU time)"))
    wall, cpu, _ = _loop("field", sim_s, render=False)
    rows.append(Row("dynamics+control+KF+Dryden (field)", "-", wall / sim_s * 1e3,
                    f"ms per simulated s: {sim_s / wall:.0f}× real time "
                    f"({sim_s / cpu:.0f}× by CPU time)"))
    wall, cpu, _ = _loop("field", 60.0, render=False, perception="oracle")
    rows.append(Row("mission loop field (oracle)", "-", wall / 60.0 * 1e3,
                    f"ms per simulated s: {60.0 / wall:.0f}× real time "
                    f"({60.0 / cpu:.0f}× by CPU time)"))
    cam_size = "752x582"
    for name in ("lab", "forest"):
        sc = load_scenario(name)
        scene = build_scene(sc)
        sim = Simulator(sc, render=False)
        fire = sc.fires[0]
        pose = Pose(fire.x - 0.2 * sc.mission.altitude, fire.y, sc.mission.altitude, 0.02, -0.03)
        det = make_detector("colour")
        times_r, times_d = [], []
        for k in range(frames + 1):
            t0 = time.perf_counter()
            img, _ = scene.render(sim.camera, pose, 1.0 + k / sc.camera.fps)
            t1 = time.perf_counter()
            det.process(Frame(img, k, k / sc.camera.fps, f"{k}"))
            t2 = time.perf_counter()
            if k:
                times_r.append(t1 - t0)
                times_d.append(t2 - t1)
        rows.append(Row(f"render {name}", cam_size, float(np.median(times_r)) * 1e3,
                        "smoke plume" if fire.smoke else ""))
        rows.append(Row(f"render+colour {name}", cam_size,
                        float(np.median(times_r) + np.median(times_d)) * 1e3))
    seconds = 20.0
    wall, cpu, n = _loop("lab", seconds, render=True)
    lab = load_scenario("lab")
    fps = lab.camera.fps
    rows.append(Row(f"mission loop lab ({lab.sim.method})", cam_size, wall / max(n, 1) * 1e3,
                    f"{seconds:.0f} s at {fps} fps: {seconds / wall:.2f}× real time "
                    f"({seconds / cpu:.2f}× by CPU time)"))
    return rows
