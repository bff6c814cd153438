"""Building a :class:`~firesight.config.Config` from TOML data, key by key, and writing it back.

Every key is checked against its section's dataclass field: unknown sections or keys, values of
the wrong type and ``Literal`` mode values outside their choices raise
:class:`~firesight.errors.ConfigError` naming the key. A section's ``ALIASES`` map keys of earlier
releases to their new place (read with a :class:`DeprecationWarning` naming the new key; giving
both is an error). The dotted keys a file sets are kept in ``Config.explicit`` so a method preset
never overrides a value the user chose (:mod:`firesight.config.presets`).
"""

from __future__ import annotations

import dataclasses
import typing
import warnings
from dataclasses import fields
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..tomlfile import read_toml
from .section import literal_choices

__all__ = ["toml_fields", "normalise_keys", "build_section", "config_from_dict", "load_config",
           "config_to_toml", "leaf_keys"]


def toml_fields(cls_or_obj: Any) -> list[dataclasses.Field]:
    """The fields of a section that are TOML keys (``Config.explicit`` is not)."""
    return [f for f in fields(cls_or_obj) if f.metadata.get("toml", True)]


def _check_type(key: str, value: Any, annotation: Any) -> Any:
    choices = literal_choices(annotation)
    if choices is not None:
        if value not in choices or isinstance(value, bool) != isinstance(choices[0], bool):
            raise ConfigError(key, f"must be one of {', '.join(repr(c) for c in choices)}, "
                                   f"got {value!r}")
        return value
    origin = typing.get_origin(annotation)
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, f"expected a number, got {value!r}")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, f"expected an integer, got {value!r}")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, f"expected true/false, got {value!r}")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(key, f"expected a string, got {value!r}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            raise ConfigError(key, f"expected a list, got {value!r}")
        return tuple(value) if origin is tuple else list(value)
    return value


def _unalias(cls: type, data: dict[str, Any], prefix: str) -> dict[str, Any]:
    """``data`` with the section's old flat keys moved to their nested place."""
    aliases: dict[str, str] = getattr(cls, "ALIASES", {})
    if not aliases or not any(k in aliases for k in data):
        return data
    out: dict[str, Any] = {k: (dict(v) if isinstance(v, dict) else v)
                           for k, v in data.items() if k not in aliases}
    for old, value in data.items():
        if old not in aliases:
            continue
        new = aliases[old]
        full_old, full_new = f"{prefix}.{old}", f"{prefix}.{new}"
        warnings.warn(f"config key {full_old} is now {full_new}", DeprecationWarning,
                      stacklevel=4)
        *path, leaf = new.split(".")
        node = out
        for part in path:
            sub = node.setdefault(part, {})
            if not isinstance(sub, dict):
                raise ConfigError(f"{prefix}.{part}", f"expected a table, got {sub!r}")
            node = sub
        if leaf in node:
            raise ConfigError(full_old, f"given twice: as {full_old} (old name) and {full_new}")
        node[leaf] = value
    return out


def normalise_keys(cls: type, data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``data`` with every old key moved to its new place, recursively (no warnings)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        data = _unalias(cls, data, prefix)
    hints = typing.get_type_hints(cls)
    out: dict[str, Any] = {}
    for key, value in data.items():
        hint = hints.get(key)
        if hint is not None and dataclasses.is_dataclass(hint) and isinstance(value, dict):
            out[key] = normalise_keys(hint, value, f"{prefix}.{key}" if prefix else key)
        else:
            out[key] = value
    return out


def build_section(cls: type, data: dict[str, Any], prefix: str) -> Any:
    """A section dataclass ``cls`` from a parsed TOML table (nested sections recursively)."""
    if not isinstance(data, dict):
        raise ConfigError(prefix or "config", f"expected a table, got {data!r}")
    data = _unalias(cls, data, prefix)
    hints = typing.get_type_hints(cls)
    known = {f.name for f in toml_fields(cls)}
    kwargs = {}
    for key, value in data.items():
        full = f"{prefix}.{key}" if prefix else key
        if key not in known:
            raise ConfigError(full, f"unknown key (known: {', '.join(sorted(known))})")
        hint = hints[key]
        if dataclasses.is_dataclass(hint):
            kwargs[key] = build_section(hint, value, full)
        else:
            kwargs[key] = _check_type(full, value, hint)
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(prefix or "config", str(exc)) from None


def leaf_keys(data: dict[str, Any], cls: type, prefix: str = "") -> set[str]:
    """The dotted names of every value ``data`` sets (old flat names translated)."""
    data = _unalias(cls, data, prefix) if prefix else data
    hints = typing.get_type_hints(cls)
    out: set[str] = set()
    for key, value in data.items():
        full = f"{prefix}.{key}" if prefix else key
        hint = hints.get(key)
        if hint is not None and dataclasses.is_dataclass(hint) and isinstance(value, dict):
            out |= leaf_keys(value, hint, full)
        else:
            out.add(full)
    return out


def config_from_dict(data: dict[str, Any]) -> Any:
    """A :class:`~firesight.config.Config` from nested dicts (as parsed from TOML), checked key
    by key; ``explicit`` holds the dotted keys ``data`` sets."""
    from .settings import Config

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        explicit = frozenset(leaf_keys(data, Config)) if isinstance(data, dict) else frozenset()
    config = build_section(Config, data, "")
    return dataclasses.replace(config, explicit=explicit)


def load_config(path: str | Path | None) -> Any:
    """Read a TOML config file (``None`` → all defaults)."""
    from .settings import Config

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


def config_to_toml(config: Any) -> str:
    """The TOML text of ``config`` (every key, so it documents the defaults)."""
    lines: list[str] = []

    def emit(obj: Any, prefix: str) -> None:
        own = toml_fields(obj)
        scalars = [(f.name, getattr(obj, f.name)) for f in own
                   if not dataclasses.is_dataclass(getattr(obj, f.name))]
        tables = [(f.name, getattr(obj, f.name)) for f in own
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
