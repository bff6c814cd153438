"""One typed configuration object for every detector; TOML load and save.

Each section is a frozen dataclass whose defaults cite the spec. A TOML file overrides any subset::

    [colour]
    rule = "lab-thesis"

    [opening]
    size = 5

Unknown sections or keys, and values of the wrong type, raise :class:`ConfigError` naming the key.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .flow.motion_config import MotionConfig
from .ir.config import FusionConfig, IRConfig
from .smoke.config import SmokeConfig
from .tomlfile import read_toml

__all__ = [
    "Config",
    "ColourConfig",
    "OpeningConfig",
    "BlobConfig",
    "TrackerConfig",
    "AlarmConfig",
    "load_config",
    "config_to_toml",
]


@dataclass(frozen=True)
class ColourConfig:
    """Flame-colour layer (spec §2). ``rule`` is a name in :data:`firesight.color.RULES`."""

    rule: str = "lab-thesis"


@dataclass(frozen=True)
class OpeningConfig:
    """Opening (25): structuring element C, ``size``×``size`` px, shape ellipse/rect/cross."""

    size: int = 3
    shape: str = "ellipse"


@dataclass(frozen=True)
class BlobConfig:
    """Blob counter (§4): components smaller than ``min_area`` pixels are ignored."""

    min_area: int = 10
    connectivity: int = 8


@dataclass(frozen=True)
class TrackerConfig:
    """Blob association across frames (§4): IoU first, then centroid distance in pixels.

    ``group_gap``: blobs whose boxes are within this many pixels of each other are fragments of
    one fire and share a track (its area is their sum); negative = every blob is its own unit.
    """

    iou_min: float = 0.1
    max_distance: float = 40.0
    max_missed: int = 10
    group_gap: float = 8.0


@dataclass(frozen=True)
class AlarmConfig:
    """Persistence alarm (§4): seen in ``n`` of the last ``m`` frames with area ≥ ``min_area``."""

    n: int = 6
    m: int = 10
    min_area: int = 30


@dataclass(frozen=True)
class Config:
    """All detector settings, one section per stage."""

    colour: ColourConfig = field(default_factory=ColourConfig)
    opening: OpeningConfig = field(default_factory=OpeningConfig)
    blobs: BlobConfig = field(default_factory=BlobConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    alarm: AlarmConfig = field(default_factory=AlarmConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    smoke: SmokeConfig = field(default_factory=SmokeConfig)
    ir: IRConfig = field(default_factory=IRConfig)
    fusion: FusionConfig = field(default_factory=FusionConfig)


def _check_type(key: str, value: Any, annotation: Any) -> Any:
    origin = typing.get_origin(annotation)
    if annotation is float or annotation == "float":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, f"expected a number, got {value!r}")
        return float(value)
    if annotation is int or annotation == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, f"expected an integer, got {value!r}")
        return value
    if annotation is bool or annotation == "bool":
        if not isinstance(value, bool):
            raise ConfigError(key, f"expected true/false, got {value!r}")
        return value
    if annotation is str or annotation == "str":
        if not isinstance(value, str):
            raise ConfigError(key, f"expected a string, got {value!r}")
        return value
    if origin in (list, tuple) or annotation in ("list", "tuple"):
        if not isinstance(value, list | tuple):
            raise ConfigError(key, f"expected a list, got {value!r}")
        return tuple(value) if origin is tuple else list(value)
    return value


def _build(cls: type, data: dict[str, Any], prefix: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(prefix, f"expected a table, got {data!r}")
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in fields(cls)}
    kwargs = {}
    for key, value in data.items():
        full = f"{prefix}.{key}" if prefix else key
        if key not in known:
            raise ConfigError(full, f"unknown key (known: {', '.join(sorted(known))})")
        hint = hints[key]
        if dataclasses.is_dataclass(hint):
            kwargs[key] = _build(hint, value, full)
        else:
            kwargs[key] = _check_type(full, value, hint)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(prefix or "config", str(exc)) from None


def config_from_dict(data: dict[str, Any]) -> Config:
    """A :class:`Config` from nested dicts (as parsed from TOML), checked key by key."""
    return _build(Config, data, "")


def load_config(path: str | Path | None) -> Config:
    """Read a TOML config file (``None`` → all defaults)."""
    if path is None:
        return Config()
    return config_from_dict(read_toml(path, "config"))


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def config_to_toml(config: Config) -> str:
    """The TOML text of ``config`` (every key, so it documents the defaults)."""
    lines: list[str] = []

    def emit(obj: Any, prefix: str) -> None:
        scalars = [(f.name, getattr(obj, f.name)) for f in fields(obj)
                   if not dataclasses.is_dataclass(getattr(obj, f.name))]
        tables = [(f.name, getattr(obj, f.name)) for f in fields(obj)
                  if dataclasses.is_dataclass(getattr(obj, f.name))]
        if prefix and scalars:
            lines.append(f"[{prefix}]")
        for k, v in scalars:
            lines.append(f"{k} = {_toml_value(v)}")
        if prefix and scalars:
            lines.append("")
        for k, v in tables:
            emit(v, f"{prefix}.{k}" if prefix else k)

    emit(config, "")
    return "\n".join(lines)
