"""Method presets: shipped TOML files layered over the defaults, below the user's values.

A preset (``presets/<name>.toml``, package data) holds the settings that make a named method out
of a generic detector — ``visible-plus`` is the two-layer detector with Chen's colour rule and
the camera-compensated motion layer. :func:`apply_preset` sets each preset key unless the user
set it: a key is the user's when their config file named it (``Config.explicit``, even with the
default value) or when its value differs from the default (a config built in code).
"""

from __future__ import annotations

import dataclasses
import functools
from importlib import resources
from typing import Any

from ..errors import ConfigError
from ..tomlfile import read_toml
from .loader import build_section, leaf_keys, normalise_keys, toml_fields

__all__ = ["preset_names", "load_preset", "apply_preset", "with_settings"]


def _dir():
    return resources.files(__package__) / "presets"


def preset_names() -> list[str]:
    """The names of the shipped presets."""
    return sorted(p.name[:-5] for p in _dir().iterdir() if p.name.endswith(".toml"))


@functools.cache
def load_preset(name: str) -> dict[str, Any]:
    """The parsed TOML of preset ``name`` (checked: it must build over the defaults)."""
    from .settings import Config

    path = _dir() / f"{name}.toml"
    if not path.is_file():
        raise ConfigError(f"preset {name!r}", f"unknown (known: {', '.join(preset_names())})")
    data = read_toml(str(path), f"preset {name!r}")
    build_section(Config, data, "")
    return data


def _as_dict(obj: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in toml_fields(obj):
        v = getattr(obj, f.name)
        out[f.name] = _as_dict(v) if dataclasses.is_dataclass(v) else v
    return out


def _get(d: dict[str, Any], dotted: str) -> Any:
    for part in dotted.split("."):
        d = d[part]
    return d


def _set(d: dict[str, Any], dotted: str, value: Any) -> None:
    *path, leaf = dotted.split(".")
    for part in path:
        d = d[part]
    d[leaf] = value


def apply_preset(config: Any, name: str) -> Any:
    """``config`` with preset ``name`` applied under the user's values (module docstring)."""
    from .settings import Config

    preset = load_preset(name)
    current, default = _as_dict(config), _as_dict(Config())
    for key in sorted(leaf_keys(preset, Config)):
        if key in config.explicit or _get(current, key) != _get(default, key):
            continue
        _set(current, key, _get(preset, key))
    return dataclasses.replace(build_section(Config, current, ""), explicit=config.explicit)


def _merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in top.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def with_settings(config: Any, data: dict[str, Any]) -> Any:
    """``config`` with the settings of ``data`` (nested like a TOML file; old keys allowed)
    laid over it and checked — e.g. ``with_settings(cfg, {"ir": {"spots": {"grow": "off"}}})``.
    The keys ``data`` sets count as the user's (``Config.explicit``)."""
    from .settings import Config

    new = normalise_keys(Config, data)
    merged = build_section(Config, _merge(_as_dict(config), new), "")
    return dataclasses.replace(merged, explicit=config.explicit | leaf_keys(new, Config))
