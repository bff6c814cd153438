"""Scenario files (TOML): field, fires, distractors, wind, vehicle, camera, control, mission.

Example (every section and key optional except ``[field]``; see ``scenarios/*.toml``)::

    name = "lab"
    duration = 150.0          # longest simulated time [s]
    seed = 0
    home = [0.0, 0.0]         # take-off point (default: the field's corner)

    [field]
    x = 0.0
    y = 0.0
    width = 4.0
    height = 4.0
    ground = "lab"            # "lab" | "forest"

    [[fires]]
    x = 2.6
    y = 1.7
    start = 0.0               # [s]
    size = 0.3                # diameter [m]
    growth = 0.0              # [m/s]
    smoke = false
    # a spreading fire (firesight.uav.spread): ros = head rate of spread [m/s], or
    # fuel = "C2" (FBP fuel type, needs firesight[spread]) with ffmc, bui, slope, aspect;
    # back_ros, lb, spread_direction, residence optional

    [[distractors]]
    kind = "roof"             # "roof" | "autumn_tree" | "tarp"
    x = 30.0
    y = 60.0
    size = 10.0
    angle = 20.0

    [wind]
    speed = 1.0               # [m/s]
    direction = 45.0          # [deg] the direction it blows towards, counter-clockwise from east
    gust = 0.0                # σ of the gust speed [m/s]

    [vehicle]   # VehicleParams keys     [control]  # ControlParams keys
    [camera]    # CameraParams keys      [mission]  # MissionParams keys
    [sim]       # SimParams keys

Unknown keys, wrong types, a fire or distractor outside the field and negative sizes raise
:class:`~firesight.errors.ConfigError` naming the key (e.g. ``fires[0].x``).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .estimation import SensorParams
from .mission import MissionParams
from .params import (
    BATTERY_PRESETS,
    CONTROL_PRESETS,
    VEHICLE_PRESETS,
    BatteryParams,
    CameraParams,
    ControlParams,
    VehicleParams,
)
from .scene import DISTRACTOR_KINDS, GROUNDS, Distractor, Field, Fire
from .spread import DEFAULT_BACK_RATIO, Spread, fbp_spread, length_to_breadth

__all__ = ["Scenario", "SimParams", "Wind", "load_scenario", "parse_scenario",
           "builtin_scenarios", "resolve_spread"]


@dataclass(frozen=True)
class Wind:
    """Wind: ``speed`` [m/s] towards ``direction`` [deg, CCW from east]; ``gust`` σ [m/s] of a
    first-order gust (τ = 2 s, the original model); ``turbulence = "dryden"`` adds the
    low-altitude Dryden model of MIL-F-8785C (:mod:`firesight.uav.wind`) with ``w20`` the wind
    speed at 20 ft [m/s] (default: ``speed``)."""

    speed: float = 0.0
    direction: float = 0.0
    gust: float = 0.0
    turbulence: str = "none"
    w20: float = -1.0

    def __post_init__(self) -> None:
        if self.turbulence not in ("none", "dryden"):
            raise ConfigError("wind.turbulence", f"must be 'none' or 'dryden', got "
                              f"{self.turbulence!r}")
        if self.speed > 30:
            raise ConfigError("wind.speed", f"{self.speed} m/s: beyond any small UAV's limit")

    @property
    def vector(self) -> tuple[float, float]:
        a = math.radians(self.direction)
        return (self.speed * math.cos(a), self.speed * math.sin(a))


@dataclass(frozen=True)
class SimParams:
    """Simulation settings.

    ``physics_hz``: RK4 and control rate (≥ 200, spec §8). ``log_hz``: trajectory.csv rate.
    ``method``: the detector (a name of :func:`firesight.methods.registry.make_detector`).
    ``ir``: also render the IR view into ``Frame.ir``. ``noise``: sensor noise σ [grey levels].
    ``px_per_m``: ground-raster resolution (0 = automatic). ``position_sigma`` [m] and
    ``attitude_sigma`` [rad]: noise on the pose the geolocation uses (the true pose when 0).
    ``pixel_sigma``: centroid uncertainty [px] in the geolocation's error budget.
    ``estimator``: ``"truth"`` (the controller, mission and geolocation see the true state — the
    thesis's lab under motion capture) or ``"kf"`` (the IMU/GNSS/AHRS models of ``[sensors]`` and
    the Kalman filter of :mod:`firesight.uav.estimation`; the geolocation's pose σ is then the
    filter's). ``extent_sigma``: σ of where the fire's position lies inside its blob, as a
    fraction of the blob's equivalent diameter (*chosen* 0.1; correlated over frames).
    ``perception``: ``"detector"`` (render every frame and run the detector) or ``"oracle"`` (no
    rendering: sightings from the truth, :mod:`firesight.uav.oracle` — for mission/estimation
    studies over many runs).
    ``detect``: ``"every"`` (render and detect every camera frame, the default) or ``"mission"``
    (render and detect only in the states whose frames the mission reads — search, hover and
    observe — and in settle, which warms the detector up before the hover; the detector is
    reset when detection resumes. Frames are skipped only without a frame sink: with the
    onboard video every frame is processed. A speed option: it changes the run's outputs —
    detections in take-off, transit, approach and return are no longer made or logged, and the
    scene's per-frame random draws shift).
    ``smoke``: how the smoke plume is drawn — ``"exact"`` (the default: float64, truncated) or
    ``"fast"`` (a speed option: the plume's opacity in float32 over its constant colour by
    ``cv2.blendLinear``, rounded; the frames change by about one grey level where the plume
    is; :class:`~firesight.uav.scene.Scene`).
    """

    physics_hz: float = 200.0
    log_hz: float = 50.0
    method: str = "visible"
    ir: bool = False
    noise: float = 2.0
    px_per_m: float = 0.0
    position_sigma: float = 0.0
    attitude_sigma: float = 0.0
    pixel_sigma: float = 2.0
    estimator: str = "truth"
    extent_sigma: float = 0.1
    perception: str = "detector"
    detect: str = "every"
    smoke: str = "exact"

    def __post_init__(self) -> None:
        if self.estimator not in ("truth", "kf"):
            raise ConfigError("sim.estimator", f"must be 'truth' or 'kf', got {self.estimator!r}")
        if self.perception not in ("detector", "oracle"):
            raise ConfigError("sim.perception", f"must be 'detector' or 'oracle', got "
                              f"{self.perception!r}")
        if self.detect not in ("every", "mission"):
            raise ConfigError("sim.detect", f"must be 'every' or 'mission', got {self.detect!r}")
        if self.smoke not in ("exact", "fast"):
            raise ConfigError("sim.smoke", f"must be 'exact' or 'fast', got {self.smoke!r}")
        if not 0 <= self.extent_sigma <= 1:
            raise ConfigError("sim.extent_sigma", f"must be in [0, 1], got {self.extent_sigma}")
        if not self.physics_hz >= 200:
            raise ConfigError("sim.physics_hz", f"must be ≥ 200 (spec §8), got {self.physics_hz}")
        for name in ("log_hz",):
            if not getattr(self, name) > 0:
                raise ConfigError(f"sim.{name}", "must be > 0")
        for name in ("noise", "px_per_m", "position_sigma", "attitude_sigma", "pixel_sigma"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"sim.{name}", f"must be ≥ 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class Scenario:
    """A complete simulation set-up (see the module docstring for the file format)."""

    name: str = "scenario"
    description: str = ""
    duration: float = 150.0
    seed: int = 0
    field: Field = dataclasses.field(default_factory=Field)
    ground: str = "lab"
    home: tuple[float, float] | None = None
    fires: tuple[Fire, ...] = ()
    distractors: tuple[Distractor, ...] = ()
    wind: Wind = dataclasses.field(default_factory=Wind)
    vehicle: VehicleParams = dataclasses.field(default_factory=VehicleParams)
    control: ControlParams = dataclasses.field(default_factory=ControlParams)
    camera: CameraParams = dataclasses.field(default_factory=CameraParams)
    mission: MissionParams = dataclasses.field(default_factory=MissionParams)
    sim: SimParams = dataclasses.field(default_factory=SimParams)
    sensors: SensorParams = dataclasses.field(default_factory=SensorParams)
    battery: BatteryParams = dataclasses.field(default_factory=BatteryParams)

    @property
    def home_xy(self) -> tuple[float, float]:
        return self.home if self.home is not None else (self.field.x, self.field.y)

    def with_overrides(self, **kw: Any) -> Scenario:
        return dataclasses.replace(self, **kw)


def _check_value(key: str, value: Any, hint: Any) -> Any:
    origin = typing.get_origin(hint)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, f"expected true/false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, f"expected an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, f"expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(key, f"expected a finite number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(key, f"expected a string, got {value!r}")
        return value
    if origin is tuple or hint == tuple[float, float] or "tuple" in str(hint):
        if not (isinstance(value, list) and len(value) == 2):
            raise ConfigError(key, f"expected a list of two numbers, got {value!r}")
        return tuple(_check_value(f"{key}[{i}]", v, float) for i, v in enumerate(value))
    return value


_PRESETS: dict[str, dict[str, Any]] = {"vehicle": VEHICLE_PRESETS, "control": CONTROL_PRESETS,
                                       "battery": BATTERY_PRESETS}


def _build(cls: type, table: Any, section: str, skip: tuple[str, ...] = ()) -> Any:
    """Dataclass ``cls`` from a TOML table, naming ``section.key`` in every error. Sections with
    presets (``vehicle``, ``control``, ``battery``) take ``preset = "name"`` as the base."""
    if not isinstance(table, dict):
        raise ConfigError(section, f"expected a table, got {type(table).__name__}")
    base = None
    if section in _PRESETS and "preset" in table:
        table = dict(table)
        name = _check_value(f"{section}.preset", table.pop("preset"), str)
        if name not in _PRESETS[section]:
            raise ConfigError(f"{section}.preset", f"must be one of "
                              f"{', '.join(_PRESETS[section])}, got {name!r}")
        base = _PRESETS[section][name]
    hints = typing.get_type_hints(cls)
    known = [f.name for f in fields(cls) if f.name not in skip]
    kw = {}
    for key, value in table.items():
        if key not in known:
            raise ConfigError(f"{section}.{key}",
                              f"unknown key; known keys: {', '.join(known)}")
        kw[key] = _check_value(f"{section}.{key}", value, hints[key])
    try:
        return cls(**kw) if base is None else dataclasses.replace(base, **kw)
    except ConfigError as exc:
        if exc.key.split(".")[-1] in kw and not exc.key.startswith(section):
            raise ConfigError(f"{section}.{exc.key.split('.')[-1]}", exc.problem) from None
        raise


_TOP = ("name", "description", "duration", "seed", "home", "field", "fires", "distractors",
        "wind", "vehicle", "control", "camera", "mission", "sim", "sensors", "battery")


def parse_scenario(data: dict[str, Any], source: str = "scenario") -> Scenario:
    """A validated :class:`Scenario` from a parsed TOML document."""
    for key in data:
        if key not in _TOP:
            raise ConfigError(key, f"unknown key in {source}; known keys: {', '.join(_TOP)}")
    if "field" not in data:
        raise ConfigError("field", f"missing in {source}")
    ftab = dict(data["field"]) if isinstance(data["field"], dict) else data["field"]
    ground = "lab"
    if isinstance(ftab, dict) and "ground" in ftab:
        ground = _check_value("field.ground", ftab.pop("ground"), str)
        if ground not in GROUNDS:
            raise ConfigError("field.ground", f"must be one of {', '.join(GROUNDS)}, got "
                              f"{ground!r}")
    fld: Field = _build(Field, ftab, "field")
    for k in ("width", "height"):
        if not getattr(fld, k) > 0:
            raise ConfigError(f"field.{k}", f"must be > 0, got {getattr(fld, k)}")
    fires = []
    raw_fires = data.get("fires", [])
    if not isinstance(raw_fires, list):
        raise ConfigError("fires", "expected an array of tables ([[fires]])")
    for i, t in enumerate(raw_fires):
        f: Fire = _build(Fire, t, f"fires[{i}]", skip=("spread",))
        if not fld.x <= f.x <= fld.x + fld.width:
            raise ConfigError(f"fires[{i}].x", f"{f.x} is outside the field "
                              f"[{fld.x}, {fld.x + fld.width}]")
        if not fld.y <= f.y <= fld.y + fld.height:
            raise ConfigError(f"fires[{i}].y", f"{f.y} is outside the field "
                              f"[{fld.y}, {fld.y + fld.height}]")
        if not f.size > 0:
            raise ConfigError(f"fires[{i}].size", f"must be > 0, got {f.size}")
        if not f.growth >= 0:
            raise ConfigError(f"fires[{i}].growth", f"must be ≥ 0, got {f.growth}")
        if not f.start >= 0:
            raise ConfigError(f"fires[{i}].start", f"must be ≥ 0, got {f.start}")
        fires.append(f)
    dis = []
    raw_d = data.get("distractors", [])
    if not isinstance(raw_d, list):
        raise ConfigError("distractors", "expected an array of tables ([[distractors]])")
    for i, t in enumerate(raw_d):
        if isinstance(t, dict) and "kind" not in t:
            raise ConfigError(f"distractors[{i}].kind", "missing")
        d: Distractor = _build(Distractor, t, f"distractors[{i}]")
        if d.kind not in DISTRACTOR_KINDS:
            raise ConfigError(f"distractors[{i}].kind", f"must be one of "
                              f"{', '.join(DISTRACTOR_KINDS)}, got {d.kind!r}")
        if not d.size > 0:
            raise ConfigError(f"distractors[{i}].size", f"must be > 0, got {d.size}")
        for ax, lo, ext in (("x", fld.x, fld.width), ("y", fld.y, fld.height)):
            v = getattr(d, ax)
            if not lo - d.size <= v <= lo + ext + d.size:
                raise ConfigError(f"distractors[{i}].{ax}", f"{v} is outside the field "
                                  f"[{lo}, {lo + ext}] (by more than its size {d.size})")
        dis.append(d)
    kw: dict[str, Any] = {"field": fld, "ground": ground, "fires": tuple(fires),
                          "distractors": tuple(dis)}
    for key, cls in (("wind", Wind), ("vehicle", VehicleParams), ("control", ControlParams),
                     ("camera", CameraParams), ("mission", MissionParams), ("sim", SimParams),
                     ("sensors", SensorParams), ("battery", BatteryParams)):
        if key in data:
            kw[key] = _build(cls, data[key], key)
    if kw.get("wind") is not None and (kw["wind"].speed < 0 or kw["wind"].gust < 0):
        raise ConfigError("wind.speed" if kw["wind"].speed < 0 else "wind.gust", "must be ≥ 0")
    wind = kw.get("wind") or Wind()
    kw["fires"] = tuple(resolve_spread(f, wind, f"fires[{i}]") for i, f in enumerate(fires))
    for key, hint in (("name", str), ("description", str), ("duration", float), ("seed", int)):
        if key in data:
            kw[key] = _check_value(key, data[key], hint)
    if "duration" in kw and not kw["duration"] > 0:
        raise ConfigError("duration", f"must be > 0, got {kw['duration']}")
    if "seed" in kw and not 0 <= kw["seed"] < 2 ** 32:
        raise ConfigError("seed", f"must be an integer in [0, 2^32), got {kw['seed']}")
    if "home" in data:
        kw["home"] = _check_value("home", data["home"], tuple[float, float])
        hx, hy = kw["home"]
        if not fld.contains(hx, hy):
            raise ConfigError("home", f"({hx}, {hy}) is outside the field")
    sc = Scenario(**kw)
    check_feasible(sc)
    return sc


def resolve_spread(f: Fire, wind: Wind, key: str = "fires[0]") -> Fire:
    """Check a fire's spread keys and resolve its :class:`~firesight.uav.spread.Spread`
    (``ros`` given, or the FBP System for ``fuel``); a non-spreading fire is returned as is."""
    if not f.ros >= 0:
        raise ConfigError(f"{key}.ros", f"must be ≥ 0 [m/s], got {f.ros}")
    if f.ros > 0 and f.fuel:
        raise ConfigError(f"{key}.ros", "give either ros or fuel, not both")
    if f.ros == 0 and not f.fuel:
        for name, default in (("back_ros", -1.0), ("lb", -1.0), ("spread_direction", -1.0)):
            if getattr(f, name) != default:
                raise ConfigError(f"{key}.{name}", "needs a spreading fire (ros > 0 or fuel)")
        return f
    if f.growth != 0:
        raise ConfigError(f"{key}.growth", "a spreading fire grows by its rate of spread; "
                          "leave growth at 0")
    if not f.residence > 0:
        raise ConfigError(f"{key}.residence", f"must be > 0 [s], got {f.residence}")
    if not (f.lb == -1.0 or 1.0 <= f.lb <= 20.0):
        raise ConfigError(f"{key}.lb", f"must be in [1, 20] (or -1: from the wind), got {f.lb}")
    if not (f.spread_direction == -1.0 or 0.0 <= f.spread_direction < 360.0):
        raise ConfigError(f"{key}.spread_direction", "must be in [0, 360) deg (or -1: the "
                          f"wind's), got {f.spread_direction}")
    grass = f.fuel.startswith("O1")
    if f.fuel:
        if not 0 <= f.ffmc <= 101:
            raise ConfigError(f"{key}.ffmc", f"must be in [0, 101], got {f.ffmc}")
        if not f.bui >= 0:
            raise ConfigError(f"{key}.bui", f"must be ≥ 0, got {f.bui}")
        if not 0 <= f.slope <= 200:
            raise ConfigError(f"{key}.slope", f"must be in [0, 200] %, got {f.slope}")
        if f.back_ros != -1.0:
            raise ConfigError(f"{key}.back_ros", "comes from the FBP System with fuel")
        r = fbp_spread(f.fuel, wind.speed, wind.direction, f.ffmc, f.bui, f.slope, f.aspect,
                       key=f"{key}.fuel")
        head, back, wsv, source = r["head"], r["back"], r["wsv"], f"fbp:{f.fuel}"
        direction = r["direction"]
        if not head > 0:
            raise ConfigError(f"{key}.fuel", f"FBP gives no spread for {f.fuel} here "
                              f"(head rate {head} m/s): raise ffmc/bui or the wind")
    else:
        head = f.ros
        back = DEFAULT_BACK_RATIO * head if f.back_ros == -1.0 else f.back_ros
        if not 0 <= back <= head:
            raise ConfigError(f"{key}.back_ros", f"must be in [0, ros] (or -1), got {back}")
        wsv, source, direction = 3.6 * wind.speed, "given", wind.direction % 360.0
    if f.spread_direction != -1.0:
        direction = f.spread_direction
    lb = length_to_breadth(wsv, grass) if f.lb == -1.0 else f.lb
    s0 = f.size * math.sqrt(lb) / (head + back)
    sp = Spread(head, back, lb, direction, f.residence, s0, source)
    return dataclasses.replace(f, spread=sp)


MAX_TILT = 0.6
"""Largest ``control.max_tilt`` [rad] (34°): beyond it the hover linearisation (36) the LQR is
designed on is no longer a fair model."""

MIN_THRUST_TO_WEIGHT = 1.25
"""Least ``4·K_m / (m·g)``: below it the vehicle has under 25 % control margin at hover."""


def check_feasible(sc: Scenario) -> None:
    """Cross-section checks: a vehicle that can climb and control, a tilt the linear design
    holds, braking the tilt allows, and tracks close enough for the camera to see the field."""
    from .planner import footprint_half_sizes

    v, c, m, cam = sc.vehicle, sc.control, sc.mission, sc.camera
    tw = 4.0 * v.Km / (v.mass * v.g)
    if tw < MIN_THRUST_TO_WEIGHT:
        key = "vehicle.mass" if v.mass != VehicleParams().mass else "vehicle.Km"
        raise ConfigError(key, f"thrust-to-weight 4·Km/(m·g) = {tw:.2f} < "
                          f"{MIN_THRUST_TO_WEIGHT}: the vehicle cannot climb and steer")
    if c.max_tilt > MAX_TILT:
        raise ConfigError("control.max_tilt", f"{c.max_tilt} rad > {MAX_TILT} rad: outside the "
                          "hover linearisation (36) the LQR is designed on")
    a_max = v.g * math.tan(c.max_tilt)
    if m.max_accel > a_max + 1e-9:
        raise ConfigError("mission.max_accel", f"{m.max_accel} m/s² exceeds g·tan(max_tilt) = "
                          f"{a_max:.2f} m/s²")
    if m.accel > a_max + 1e-9:
        raise ConfigError("mission.accel", f"{m.accel} m/s² exceeds g·tan(max_tilt) = "
                          f"{a_max:.2f} m/s²")
    half_across, _ = footprint_half_sizes(m.altitude, cam.focal_mm, cam.sensor_w_mm,
                                          cam.sensor_h_mm)
    hc, ha = footprint_half_sizes(m.confirm_z, cam.focal_mm, cam.sensor_w_mm, cam.sensor_h_mm)
    if not cam.gimbal and cam.tilt_deg == 0 and m.circle > 0.9 * min(hc, ha):
        raise ConfigError("mission.view_radius", f"the confirmation circle ({m.circle} m) is "
                          f"outside 90 % of the nadir camera's half-footprint "
                          f"({min(hc, ha):.2f} m at {m.confirm_z} m): the fire would not be "
                          "in view (a gimbal camera can point at it)")
    if cam.tilt_deg == 0 and m.spacing > 2 * half_across + 1e-9:
        raise ConfigError("mission.spacing", f"{m.spacing} m is wider than the camera's "
                          f"footprint ({2 * half_across:.2f} m at {m.altitude} m): part of the "
                          "field would never be seen")


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``firesight/uav/scenarios/``."""
    folder = resources.files(__package__) / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name (``lab``, ``forest``, ``nofire``) or a TOML file."""
    path = Path(name_or_path)
    if path.is_file():
        text, source = path.read_text(encoding="utf-8"), str(path)
    else:
        name = str(name_or_path)
        if name not in builtin_scenarios():
            raise ConfigError("scenario", f"{name!r} is neither a file nor a built-in scenario "
                              f"({', '.join(builtin_scenarios())})")
        text = (resources.files(__package__) / "scenarios" / f"{name}.toml").read_text("utf-8")
        source = f"built-in scenario {name}"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("scenario", f"{source}: {exc}") from None
    sc = parse_scenario(data, source)
    if "name" not in data:
        sc = dataclasses.replace(sc, name=path.stem)
    return sc



