"""Simulation outputs: trajectory.csv, plots like Figs. 3.17–3.19, onboard video, mission.jsonl,
alarm evidence images and summary.json.

matplotlib (Agg backend) is imported only here, and only when plots are written.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..errors import SourceError
from ..io.sinks import write_png
from ..types import Alarm, FrameResult
from .mission import Mission
from .sim import LOG_COLUMNS, STATES, SimResult

__all__ = ["OnboardVideo", "write_outputs", "write_trajectory", "write_plots", "write_jsonl",
           "summary_lines", "AlarmFolder"]


class OnboardVideo:
    """Frame sink writing the annotated onboard view to an MP4 (``mp4v``)."""

    def __init__(self, path: str | Path, fps: float):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self._writer: cv2.VideoWriter | None = None

    def __call__(self, result: FrameResult, annotated: np.ndarray, mission: Mission) -> None:
        h, w = annotated.shape[:2]
        if self._writer is None:
            self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"),
                                           self.fps, (w, h))
            if not self._writer.isOpened():
                raise SourceError(str(self.path), "cannot open video writer (mp4v)")
        self._writer.write(cv2.cvtColor(annotated, cv2.COLOR_RGB2BGR))

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None


class AlarmFolder:
    """Alarm sink saving each alarm's evidence images and record under ``folder``."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.records: list[dict[str, Any]] = []

    def __call__(self, alarm: Alarm) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        names = []
        for k, img in enumerate(alarm.evidence):
            name = f"{alarm.alarm_id[:8]}_view{k + 1}.png"
            write_png(self.folder / name, img)
            names.append(name)
        rec = {"alarm_id": alarm.alarm_id, "uav_id": alarm.uav_id, "t": alarm.t,
               "kind": alarm.kind, "state": alarm.state, "track_id": alarm.track_id,
               "position": list(alarm.position) if alarm.position else None,
               "position_sigma": alarm.position_sigma, "message": alarm.message,
               "detections": [d.to_json() for d in alarm.detections], "evidence": names}
        self.records.append(rec)
        (self.folder / f"{alarm.alarm_id[:8]}.json").write_text(json.dumps(rec, indent=1))


def write_trajectory(path: Path, log: np.ndarray) -> None:
    """``trajectory.csv``: one row per log sample, columns :data:`LOG_COLUMNS` (state by name)."""
    si = LOG_COLUMNS.index("state")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(LOG_COLUMNS) + "\n")
        for row in log:
            vals = [f"{v:.5f}" for v in row]
            vals[si] = STATES[int(row[si])]
            vals[-1] = str(int(row[-1]))
            fh.write(",".join(vals) + "\n")


def write_jsonl(path: Path, records: list[dict[str, Any]]) -> None:
    """``mission.jsonl``: state changes, candidates, views, detections, alarms, summary."""
    with open(path, "w", encoding="utf-8") as fh:
        for r in records:
            fh.write(json.dumps(r) + "\n")


def write_plots(folder: Path, res: SimResult) -> list[Path]:
    """Figs. 3.17–3.19 analogues: 3-D path, x(t) and y(t) (desired vs actual), plus z(t)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log = res.log
    c = {n: i for i, n in enumerate(LOG_COLUMNS)}
    t = log[:, c["t"]]
    out = []
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(log[:, c["x_ref"]], log[:, c["y_ref"]], log[:, c["z_ref"]], "r--", lw=1,
            label="desired")
    ax.plot(log[:, c["x"]], log[:, c["y"]], log[:, c["z"]], "b-", lw=1, label="actual")
    for f in res.scenario.fires:
        ax.scatter([f.x], [f.y], [0], c="orange", s=60, marker="^", label="fire (truth)")
    for a in res.alarms:
        ax.scatter([a.position[0]], [a.position[1]], [0], c="k", s=40, marker="x",
                   label="alarm position")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{res.scenario.name}: trajectory tracking in 3-D (cf. Fig. 3.17)")
    ax.legend(loc="upper left", fontsize=8)
    p = folder / "trajectory_3d.png"
    fig.savefig(p, dpi=110, bbox_inches="tight")
    plt.close(fig)
    out.append(p)
    # plan view: the field, the path, the true fires with the safe radius, the alarms
    fig, ax = plt.subplots(figsize=(6, 6))
    fld = res.scenario.field
    ax.add_patch(plt.Rectangle((fld.x, fld.y), fld.width, fld.height, fill=False, ec="0.5",
                               ls=":", label="field (geofence)"))
    ax.plot(log[:, c["x_ref"]], log[:, c["y_ref"]], "r--", lw=0.8, label="desired")
    ax.plot(log[:, c["x"]], log[:, c["y"]], "b-", lw=0.8, label="actual")
    m = res.scenario.mission
    for i, fi in enumerate(res.scenario.fires):
        ax.scatter([fi.x], [fi.y], c="orange", s=60, marker="^",
                   label="fire (truth)" if i == 0 else None)
        ax.add_patch(plt.Circle((fi.x, fi.y), m.view_radius, fill=False, ec="orange",
                                label="safe radius" if i == 0 else None))
    for d in res.scenario.distractors:
        ax.scatter([d.x], [d.y], c="brown", s=30, marker="s")
    for i, a in enumerate(res.alarms):
        ax.scatter([a.position[0]], [a.position[1]], c="k", s=40, marker="x",
                   label="alarm position" if i == 0 else None)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{res.scenario.name}: plan view (squares: distractors)")
    ax.legend(loc="best", fontsize=7)
    ax.grid(alpha=0.3)
    p = folder / "trajectory_xy.png"
    fig.savefig(p, dpi=110, bbox_inches="tight")
    plt.close(fig)
    out.append(p)
    for axis, fig_no in (("x", "3.18"), ("y", "3.19"), ("z", None)):
        fig, ax = plt.subplots(figsize=(8, 3.2))
        ax.plot(t, log[:, c[f"{axis}_ref"]], "r--", lw=1, label="desired")
        ax.plot(t, log[:, c[axis]], "b-", lw=1, label="actual")
        hov = log[:, c["hover"]] > 0
        if hov.any():
            ax.fill_between(t, *ax.get_ylim(), where=hov, color="orange", alpha=0.2,
                            label="confirmation hover")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{axis} [m]")
        title = f"{res.scenario.name}: {axis} against time"
        ax.set_title(title + (f" (cf. Fig. {fig_no})" if fig_no else ""))
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3)
        p = folder / f"trajectory_{axis}.png"
        fig.savefig(p, dpi=110, bbox_inches="tight")
        plt.close(fig)
        out.append(p)
    return out


def write_outputs(folder: Path, res: SimResult, plots: bool = True) -> dict[str, Path]:
    """Write every file of a run into ``folder``; returns name → path."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"trajectory": folder / "trajectory.csv", "mission": folder / "mission.jsonl",
             "summary": folder / "summary.json"}
    write_trajectory(paths["trajectory"], res.log)
    write_jsonl(paths["mission"], res.records)
    paths["summary"].write_text(json.dumps(res.summary, indent=1) + "\n")
    if plots and len(res.log):
        for p in write_plots(folder, res):
            paths[p.stem] = p
    return paths


def summary_lines(s: dict[str, Any], full: bool = False) -> list[str]:
    """The summary as short human-readable lines (``full``: one more line on fires confirmed /
    missed, the safe radius and timeouts — ``firesight simulate``; the demo prints the four)."""

    def f(v: Any, unit: str = "") -> str:
        return "—" if v is None else f"{v}{unit}"

    lines = [
        f"scenario {s['scenario']}: {s['sim_time_s']} s simulated in {s['wall_time_s']} s "
        f"({s['realtime_factor']}× real time), {s['frames']} frames"
        + (f", detector {s['method']} {s['detector_ms_mean']} ms/frame" if s["rendered"] else ""),
        f"time to first fire detection {f(s['time_to_first_detection_s'], ' s')}, to candidate "
        f"{f(s['time_to_first_candidate_s'], ' s')}, to confirmation "
        f"{f(s['time_to_confirmation_s'], ' s')}",
        f"alarms {s['alarms']} (false {s['false_alarms']}), rejected candidates "
        f"{s['rejected_candidates']}, geolocation error "
        + (", ".join(f"{e:.3f} m" for e in s["geolocation_error_m"]) or "—"),
        f"hover position error {f(s['hover_rms_m'], ' m')} RMS, search tracking "
        f"{f(s['search_tracking_rms_m'], ' m')} RMS; final state {s['final_state']}",
    ]
    if full and "fires_confirmed" in s:
        lines.append(
            f"fires confirmed {s['fires_confirmed']} of {s['fires']}, missed {s['fires_missed']}; "
            f"first true candidate {f(s['time_to_first_true_candidate_s'], ' s')}, "
            f"confirmation {f(s['time_to_first_true_confirmation_s'], ' s')}; closest to a fire "
            f"while confirming/observing {f(s['min_fire_distance_confirm_m'], ' m')} (safe "
            f"radius {s['safe_radius_m']} m); timeouts {s['timeouts']}"
            + (f"; FAILURE {s['failure']}" if s.get("failure") else ""))
    if full and "fires_confirmed" in s and s.get("realtime_factor_cpu") is not None:
        lines[-1] += f"; {s['realtime_factor_cpu']}× real time by CPU time"
    for row in s.get("rate_of_spread", []) if full else []:
        est, truth = row.get("estimate"), row.get("truth", {})
        if est is None:
            lines.append(f"rate of spread (confirmed fire {row['confirmed']}): too few front "
                         f"frames ({row['front_frames']})")
            continue
        err = row.get("ros_error_pct")
        lines.append(
            f"rate of spread (confirmed fire {row['confirmed']}): {est['ros_m_s']} m/s "
            f"(σ {est['ros_sigma_m_s']}) towards {est['direction_deg']}°, truth "
            f"{truth.get('ros_m_s')} m/s" + (f" → error {err:+.1f} %" if err is not None else "")
            + f"; {est['frames']} front frames over {est['span_s']} s")
    return lines
