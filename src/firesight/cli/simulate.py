"""``firesight simulate``: fly a scenario with the detector in the loop and write its outputs.

    firesight simulate [--scenario NAME|FILE] --out DIR [--method M] [--no-render] [--no-video]
                       [--gcs URL --token T]
    firesight simulate --scenario A,B,… --runs N --out DIR [--scheduler ADDR|serial]
                       [--workers K] [--seed S]       # many missions on Dask (docs/uav.md)
    firesight simulate --scenario NAME|FILE --check   # closed-loop poles with the motor lag

Outputs in DIR: ``trajectory.csv``, ``trajectory_{3d,x,y,z}.png`` (Figs. 3.17–3.19),
``onboard.mp4`` (annotated onboard view), ``mission.jsonl``, ``alarms/`` (evidence images and
records) and ``summary.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from ..errors import ConfigError

__all__ = ["register", "simulate", "run_scenario"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="fly a UAV mission scenario with the detector in the loop")
    p.add_argument("--scenario", default="lab",
                   help="built-in scenario name (lab, forest, nofire) or a TOML file "
                        "(default: lab)")
    p.add_argument("--out", type=Path, default=None, help="output folder (required unless "
                   "--check)")
    p.add_argument("--method", default=None,
                   help="detection method (default: the scenario's sim.method, visible)")
    p.add_argument("--config", type=Path, default=None, help="detector config TOML")
    p.add_argument("--no-render", action="store_true",
                   help="dynamics, control and the search path only (no camera, no detector)")
    p.add_argument("--no-video", action="store_true", help="do not write onboard.mp4")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    p.add_argument("--duration", type=float, default=None, help="override the scenario duration")
    p.add_argument("--gcs", metavar="URL", default=None,
                   help="also send each alarm to this ground station (firesight gcs)")
    p.add_argument("--token", default=None, help="ground-station upload token (with --gcs)")
    p.add_argument("--gcs-wait", type=float, default=15.0, metavar="S",
                   help="seconds to wait for queued alarms to be delivered at the end")
    p.add_argument("--runs", type=int, default=None, metavar="N",
                   help="fly N missions per scenario (comma-separated --scenario list), each "
                        "with its own seed, fire and distractor positions; writes runs.csv, "
                        "runs.json, runs.md and plots")
    p.add_argument("--scheduler", help="with --runs: Dask scheduler address (tcp://host:port) "
                   "of a running cluster; 'serial' runs in this process; default: a local "
                   "cluster (as firesight eval)")
    p.add_argument("--workers", type=int, help="with --runs: worker processes of the local "
                   "cluster (default: one per core)")
    p.add_argument("--seed", type=int, default=0, help="with --runs: base seed of the draws")
    p.add_argument("--oracle", action="store_true",
                   help="no rendering and no detector: sightings from the scene's truth "
                        "(sim.perception = oracle; for mission/estimation studies, not a "
                        "detector result)")
    p.add_argument("--fast", action="store_true",
                   help="the speed options for any scenario file: sim.detect = mission (render "
                        "and detect only where the mission reads the frames) and sim.smoke = "
                        "fast (float32 plume); docs/uav.md, 'Speed, fourth pass'")
    p.add_argument("--check", action="store_true",
                   help="print the closed-loop poles (motor lag included) and stability "
                        "margins of the scenario's vehicle and controller, then exit")
    p.set_defaults(func=simulate)


def _overridden(sc: Any, oracle: bool = False, fast: bool = False) -> Any:
    """The scenario with ``--oracle`` / ``--fast`` applied to its ``[sim]`` section."""
    sim = sc.sim
    if oracle:
        sim = dataclasses.replace(sim, perception="oracle")
    if fast:
        sim = dataclasses.replace(sim, detect="mission", smoke="fast")
    return sc if sim is sc.sim else dataclasses.replace(sc, sim=sim)


def run_scenario(scenario: str | Path, out: Path, method: str | None = None,
                 render: bool = True, video: bool = True, plots: bool = True,
                 duration: float | None = None, config_path: Path | None = None,
                 alarm_sinks: list | None = None, oracle: bool = False, fast: bool = False
                 ) -> tuple[Any, dict[str, Path]]:
    """Load, fly and write one scenario; returns the :class:`SimResult` and the output paths."""
    from ..config import Config, load_config
    from ..uav.outputs import AlarmFolder, OnboardVideo, write_outputs
    from ..uav.scenario import load_scenario
    from ..uav.sim import Simulator

    sc = _overridden(load_scenario(scenario), oracle, fast)
    if sc.sim.perception == "oracle":
        render = False  # nothing is rendered: no video
    if duration is not None:
        if not duration > 0:
            raise ConfigError("--duration", f"must be > 0, got {duration}")
        sc = dataclasses.replace(sc, duration=duration)
    config = load_config(config_path) if config_path else Config()
    out.mkdir(parents=True, exist_ok=True)
    alarms = AlarmFolder(out / "alarms")
    frame_sinks = []
    vid = None
    if render and video:
        vid = OnboardVideo(out / "onboard.mp4", sc.camera.fps)
        frame_sinks.append(vid)
    sim = Simulator(sc, render=render, method=method, config=config,
                    alarm_sinks=[alarms, *(alarm_sinks or [])], frame_sinks=frame_sinks)
    try:
        res = sim.run()
    finally:
        if vid is not None:
            vid.close()
    paths = write_outputs(out, res, plots=plots)
    if vid is not None:
        paths["video"] = vid.path
    if alarms.records:
        paths["alarms"] = alarms.folder
    return res, paths


def simulate_runs(args: argparse.Namespace) -> int:
    """``--runs N``: N drawn missions per scenario on Dask; the table and where the files are."""
    from ..uav.runs import RunSpec, draw_run, run_many, table_lines, write_runs
    from ..uav.scenario import load_scenario

    if args.runs < 1:
        raise ConfigError("--runs", f"must be ≥ 1, got {args.runs}")
    specs = []
    for name in [n for n in str(args.scenario).split(",") if n]:
        sc = load_scenario(name)
        if args.duration is not None:
            if not args.duration > 0:
                raise ConfigError("--duration", f"must be > 0, got {args.duration}")
            sc = dataclasses.replace(sc, duration=args.duration)
        sc = _overridden(sc, args.oracle, getattr(args, "fast", False))
        label = sc.name
        specs += [RunSpec(draw_run(sc, k, args.seed), label, k, args.method, not args.no_render)
                  for k in range(args.runs)]
    print(f"firesight simulate: {len(specs)} missions …", flush=True)
    rows = run_many(specs, args.scheduler, args.workers, folder=args.out / "runs")
    paths = write_runs(args.out, rows, plots=not args.no_plots)
    from ..uav.runs import aggregate

    for line in table_lines(aggregate(rows)):
        print(line)
    for name, p in paths.items():
        print(f"{name + ':':18s} {p}")
    return 0


def simulate_check(args: argparse.Namespace) -> int:
    from ..uav.scenario import load_scenario
    from ..uav.stability import check_lines

    sc = load_scenario(args.scenario)
    d = sc.vehicle.motor_delay
    lines, stable = check_lines(sc.vehicle, sc.control,
                                (0.0, d) if d > 0 else (0.0, 0.015))
    for line in lines:
        print(line)
    return 0 if stable else 1


def simulate(args: argparse.Namespace) -> int:
    from ..uav.outputs import summary_lines

    if args.check:
        return simulate_check(args)
    if args.out is None:
        raise ConfigError("--out", "an output folder is needed (or --check)")
    if args.runs is not None:
        return simulate_runs(args)

    sinks = []
    client = None
    if args.gcs:
        from ..errors import InputError
        from ..gcs.client import GcsClient

        if not args.token:
            raise InputError("--token", "--gcs needs an upload token")
        args.out.mkdir(parents=True, exist_ok=True)
        client = GcsClient(args.gcs, args.token, args.out / "gcs-outbox.sqlite")
        sinks.append(client)  # GcsClient is a callable alarm sink (Alarm -> queued upload)
    try:
        res, paths = run_scenario(args.scenario, args.out, args.method, not args.no_render,
                                  not args.no_video, not args.no_plots, args.duration,
                                  args.config, alarm_sinks=sinks, oracle=args.oracle,
                                  fast=getattr(args, "fast", False))
    finally:
        if client is not None:
            client.close(flush_timeout=args.gcs_wait)
    for line in summary_lines(res.summary, full=True):
        print(line)
    for name, p in paths.items():
        print(f"{name + ':':13s} {p}")
    return 0
