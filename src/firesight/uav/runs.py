"""Many missions per scenario (issue 16 item 4): ``firesight simulate --runs N``.

Each run draws its own seed, fire positions and distractor positions (uniformly in the field,
inset by ``inset`` of its size; sizes, start times, growth and kinds from the scenario) and flies
the whole mission. The draw depends on the run index and ``--seed`` only, so run k of two
scenarios with fields of the same size puts the fires at the same places (paired comparison).
Runs are Dask tasks on the same clusters as ``firesight eval`` (a local
cluster, ``--scheduler tcp://…`` or ``serial``). Outputs in DIR: ``runs.csv`` (one row per run),
``runs.json`` (per scenario aggregates and every run), ``runs.md`` (the table), ``runs/`` (each
run's summary as it finishes: a rerun of the same command resumes) and plots:
``runs_detection.png`` (detection probability, false alarms per hour), ``runs_confirmation.png``
(time to confirmation), ``runs_geolocation.png`` (error against reported σ, with the 2σ line).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .scenario import Scenario
from .scene import Distractor, Fire

__all__ = ["RunSpec", "draw_run", "run_one", "run_many", "aggregate", "write_runs"]


@dataclass(frozen=True)
class RunSpec:
    """One run: the (already drawn) scenario, its label and index, the method, rendering."""

    scenario: Scenario
    label: str
    index: int
    method: str | None = None
    render: bool = True


def draw_run(sc: Scenario, index: int, base_seed: int = 0, inset: float = 0.1) -> Scenario:
    """``sc`` with a new seed and fires/distractors placed at random (reproducible by index)."""
    rng = np.random.default_rng([base_seed, index, 16])
    f = sc.field

    def place() -> tuple[float, float]:
        return (float(f.x + f.width * (inset + (1 - 2 * inset) * rng.random())),
                float(f.y + f.height * (inset + (1 - 2 * inset) * rng.random())))

    fires = tuple(dataclasses.replace(fi, x=p[0], y=p[1]) for fi, p in
                  ((fi, place()) for fi in sc.fires))
    dis: list[Distractor] = []
    for d in sc.distractors:
        for _ in range(50):  # keep distractors off the fires (a roof on a fire is a fire)
            x, y = place()
            if all(math.hypot(x - q.x, y - q.y) > d.size + q.size + sc.mission.gate
                   for q in fires):
                break
        dis.append(dataclasses.replace(d, x=x, y=y, angle=float(rng.uniform(0, 180))))
    fires = _separate(fires, sc, rng)
    return dataclasses.replace(sc, seed=int(rng.integers(0, 2 ** 31)), fires=fires,
                               distractors=tuple(dis), name=f"{sc.name}#{index}")


def _separate(fires: tuple[Fire, ...], sc: Scenario, rng: np.random.Generator) -> tuple[Fire, ...]:
    """Re-draw fires closer than twice the match radius to another (they would be one)."""
    out: list[Fire] = []
    f = sc.field
    far = 2 * max(sc.mission.reject_radius, 2 * sc.mission.gate)
    for fi in fires:
        for _ in range(100):
            if all(math.hypot(fi.x - q.x, fi.y - q.y) > far for q in out):
                break
            fi = dataclasses.replace(fi, x=float(f.x + f.width * (0.1 + 0.8 * rng.random())),
                                     y=float(f.y + f.height * (0.1 + 0.8 * rng.random())))
        out.append(fi)
    return tuple(out)


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Fly one drawn scenario; its summary plus the per-alarm error/σ pairs."""
    from .sim import Simulator

    sim = Simulator(spec.scenario, render=spec.render, method=spec.method)
    res = sim.run()
    s = dict(res.summary)
    sc = spec.scenario
    pairs = []  # the true alarms (within the summary's match radius of a fire)
    match = max(sc.mission.reject_radius, 2 * sc.mission.gate)
    for a in res.alarms:
        d = [math.hypot(a.position[0] - f.center(a.t)[0], a.position[1] - f.center(a.t)[1])
             for f in sc.fires]  # a spreading fire's centre moves downwind
        if d and min(d) <= match:
            pairs.append({"error_m": min(d), "sigma_m": a.position_sigma})
    s.update(label=spec.label, index=spec.index, alarm_errors=pairs,
             fires_xy=[[f.x, f.y] for f in sc.fires])
    return s


def _run_path(folder: Path, spec: RunSpec) -> Path:
    return folder / f"{spec.label}-{spec.index:04d}.json"


def run_many(specs: Sequence[RunSpec], scheduler: str | None = None,
             workers: int | None = None, folder: Path | None = None) -> list[dict[str, Any]]:
    """Every spec as a Dask task (``scheduler``: None → local cluster, ``"serial"`` → here).

    With ``folder``, each finished run is written there at once (``<label>-<k>.json``) and runs
    already there — with the same drawn scenario — are not flown again (a rerun resumes)."""
    out: list[dict[str, Any] | None] = [None] * len(specs)
    todo = []
    for k, spec in enumerate(specs):
        if folder is not None and _run_path(folder, spec).is_file():
            try:
                data = json.loads(_run_path(folder, spec).read_text())
            except ValueError:
                data = None
            if data is not None and data.get("key") == _key(spec):
                out[k] = data
                continue
        todo.append(k)

    def store(k: int, res: dict[str, Any]) -> None:
        out[k] = res
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)
            res["key"] = _key(specs[k])
            tmp = _run_path(folder, specs[k]).with_suffix(".partial")
            tmp.write_text(json.dumps(res, default=str))
            tmp.replace(_run_path(folder, specs[k]))

    if scheduler == "serial" or not todo:
        for k in todo:
            store(k, run_one(specs[k]))
        return [o for o in out if o is not None]
    from distributed import as_completed

    from ..eval.runner import close_client, open_client

    client = open_client(scheduler, workers)
    try:
        futs = {client.submit(run_one, specs[k], pure=False,
                              key=f"firesight-uav-{specs[k].label}-{specs[k].index}"): k
                for k in todo}
        for fut in as_completed(list(futs)):
            store(futs[fut], fut.result())
    finally:
        close_client(client)
    return [o for o in out if o is not None]


def _key(spec: RunSpec) -> str:
    """What makes a stored run reusable: the drawn scenario, method and rendering."""
    import hashlib

    text = repr((spec.scenario, spec.method, spec.render))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _q(v: Sequence[float], q: float) -> float | None:
    return float(np.quantile(v, q)) if len(v) else None


def aggregate(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per-scenario figures: detection probability, confirmation time, geolocation error vs σ
    (share within 2σ), false alarms per hour, safe radius, timeouts, failures."""
    by: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault(r["label"], []).append(r)
    out = {}
    for label, rs in by.items():
        fires = sum(r["fires"] for r in rs)
        conf = sum(r["fires_confirmed"] for r in rs)
        t_conf = [t for r in rs for t in r["confirmation_times_s"] if t is not None]
        true_pairs = [p for r in rs for p in r["alarm_errors"]]
        errs = [p["error_m"] for p in true_pairs]
        inside = [p["error_m"] <= 2 * p["sigma_m"] for p in true_pairs if p["sigma_m"]]
        hours = sum(r["sim_time_s"] for r in rs) / 3600.0
        fa = sum(r["false_alarms"] for r in rs)
        near = [r["min_fire_distance_confirm_m"] for r in rs
                if r["min_fire_distance_confirm_m"] is not None]
        radius = rs[0]["safe_radius_m"]
        out[label] = {
            "perception": rs[0].get("perception", "detector"),
            "runs": len(rs),
            "fires": fires,
            "detection_probability": conf / fires if fires else None,
            "fires_missed": fires - conf,
            "time_to_confirmation_median_s": _q(t_conf, 0.5),
            "time_to_confirmation_p90_s": _q(t_conf, 0.9),
            "geolocation_error_median_m": _q(errs, 0.5),
            "geolocation_error_p90_m": _q(errs, 0.9),
            "sigma_median_m": _q([p["sigma_m"] for p in true_pairs if p["sigma_m"]], 0.5),
            "within_2sigma": (sum(inside) / len(inside)) if inside else None,
            "false_alarms": fa,
            "false_alarms_per_hour": fa / hours if hours > 0 else None,
            "safe_radius_m": radius,
            "min_fire_distance_m": min(near) if near else None,
            "safe_radius_violations": sum(d < radius - 0.05 * radius for d in near),
            "timeouts": sum(r["timeouts"] for r in rs),
            "failures": sum(1 for r in rs if r.get("failure")),
            "not_done": sum(1 for r in rs if r["final_state"] != "done"),
            "sim_hours": hours,
        }
    return out


_COLS = ("label", "index", "fires", "fires_confirmed", "fires_missed", "false_alarms",
         "rejected_candidates", "time_to_first_true_detection_s",
         "time_to_first_true_confirmation_s", "min_fire_distance_confirm_m", "timeouts",
         "final_state", "failure", "sim_time_s", "wall_time_s")


def _fmt(v: Any, nd: int = 2) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def table_lines(agg: dict[str, dict[str, Any]]) -> list[str]:
    """The per-scenario table (Markdown)."""
    lines = ["| scenario | runs | P(detect) | missed | t_confirm median / p90 [s] | "
             "geoloc. error median / p90 [m] | σ median [m] | error ≤ 2σ | false alarms / h | "
             "closest to a fire [m] (safe radius) | timeouts | failures |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for label, a in agg.items():
        lines.append(
            f"| {label} ({a.get('perception', 'detector')}) | {a['runs']} | "
            f"{_fmt(a['detection_probability'], 3)} | "
            f"{a['fires_missed']} | {_fmt(a['time_to_confirmation_median_s'], 1)} / "
            f"{_fmt(a['time_to_confirmation_p90_s'], 1)} | "
            f"{_fmt(a['geolocation_error_median_m'], 3)} / {_fmt(a['geolocation_error_p90_m'], 3)}"
            f" | {_fmt(a['sigma_median_m'], 3)} | {_fmt(a['within_2sigma'], 3)} | "
            f"{_fmt(a['false_alarms_per_hour'], 2)} | {_fmt(a['min_fire_distance_m'], 2)} "
            f"({a['safe_radius_m']}) | {a['timeouts']} | {a['failures']} |")
    return lines


def write_runs(out: Path, rows: Sequence[dict[str, Any]], plots: bool = True) -> dict[str, Path]:
    """``runs.csv``, ``runs.json``, ``runs.md`` and the plots; returns name → path."""
    out.mkdir(parents=True, exist_ok=True)
    agg = aggregate(rows)
    paths = {"runs_csv": out / "runs.csv", "runs_json": out / "runs.json",
             "runs_md": out / "runs.md"}
    with open(paths["runs_csv"], "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow([*_COLS, "alarm_errors_m", "alarm_sigmas_m"])
        for r in rows:
            w.writerow([_fmt(r.get(c), 3) for c in _COLS]
                       + [";".join(_fmt(p["error_m"], 4) for p in r["alarm_errors"]),
                          ";".join(_fmt(p["sigma_m"], 4) for p in r["alarm_errors"])])
    paths["runs_json"].write_text(json.dumps({"scenarios": agg, "runs": list(rows)}, indent=1,
                                             default=str) + "\n")
    paths["runs_md"].write_text("\n".join(table_lines(agg)) + "\n")
    if plots and rows:
        paths.update(_plots(out, rows, agg))
    return paths


def _plots(out: Path, rows: Sequence[dict[str, Any]],
           agg: dict[str, dict[str, Any]]) -> dict[str, Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(agg)
    paths = {}
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.4))
    pd = [agg[k]["detection_probability"] or 0.0 for k in labels]
    a1.bar(labels, pd, color="tab:red")
    a1.set_ylim(0, 1.05)
    a1.set_ylabel("detection probability (fires confirmed / fires)")
    for i, k in enumerate(labels):
        a1.text(i, pd[i] + 0.02, f"n={agg[k]['fires']}", ha="center", fontsize=8)
    fa = [agg[k]["false_alarms_per_hour"] or 0.0 for k in labels]
    a2.bar(labels, fa, color="tab:gray")
    a2.set_ylabel("false alarms per flight hour")
    for ax in (a1, a2):
        ax.tick_params(axis="x", rotation=20)
        ax.grid(alpha=0.3, axis="y")
    kinds = sorted({str(a.get("perception", "detector")) for a in agg.values()})
    fig.suptitle(f"{len(rows)} missions (perception: {', '.join(kinds)})")
    p = out / "runs_detection.png"
    fig.savefig(p, dpi=110, bbox_inches="tight")
    plt.close(fig)
    paths["runs_detection"] = p

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for k in labels:
        t = sorted(tc for r in rows if r["label"] == k for tc in r["confirmation_times_s"]
                   if tc is not None)
        if t:
            ax.step(t, np.arange(1, len(t) + 1) / agg[k]["fires"], where="post", label=k)
    ax.set_xlabel("time to confirmation [s]")
    ax.set_ylabel("share of fires confirmed")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    p = out / "runs_confirmation.png"
    fig.savefig(p, dpi=110, bbox_inches="tight")
    plt.close(fig)
    paths["runs_confirmation"] = p

    fig, ax = plt.subplots(figsize=(5, 4.4))
    mx = 0.0
    for k in labels:
        pr = [(pp["sigma_m"], pp["error_m"]) for r in rows if r["label"] == k
              for pp in r["alarm_errors"] if pp["error_m"] is not None and pp["sigma_m"]]
        if pr:
            s, e = zip(*pr, strict=True)
            ax.scatter(s, e, s=14, label=f"{k} ({_fmt(agg[k]['within_2sigma'], 2)} ≤ 2σ)")
            mx = max(mx, max(s), max(e) / 2)
    if mx > 0:
        xs = np.linspace(0, mx * 1.05, 10)
        ax.plot(xs, 2 * xs, "k--", lw=1, label="error = 2σ")
        ax.plot(xs, xs, "k:", lw=1, label="error = σ")
    ax.set_title("geolocation error against the alarm's σ", fontsize=9)
    ax.set_xlabel("reported σ [m]")
    ax.set_ylabel("geolocation error [m]")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    p = out / "runs_geolocation.png"
    fig.savefig(p, dpi=110, bbox_inches="tight")
    plt.close(fig)
    paths["runs_geolocation"] = p
    return paths
