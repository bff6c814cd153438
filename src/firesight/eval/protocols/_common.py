"""Helpers shared by the protocols: configuration overrides, method lists, number display."""

from __future__ import annotations

import argparse
from pathlib import Path

from ...config import Config, load_config

__all__ = ["ir_config", "add_ir_config_arguments", "method_list", "fmt", "default_data"]


def default_data() -> Path:
    """``../shared/data``: where the protocols look for the data unless told otherwise."""
    return Path("../shared/data")


def add_ir_config_arguments(p: argparse.ArgumentParser, rule_scope: bool = False) -> None:
    """``--config FILE`` and repeatable ``--set KEY=VALUE`` overrides of ``[ir]``."""
    p.add_argument("--config", type=Path, help="TOML file overriding detector settings")
    if rule_scope:
        p.add_argument("--rule", choices=["literal", "circular"])
        p.add_argument("--scope", choices=["frame", "blob"])
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override an [ir] setting (repeatable), e.g. --set decision=blob or "
                   "--set spots.grow=off")


def ir_config(args: argparse.Namespace) -> Config:
    """The configuration of ``--config`` with the ``[ir]`` overrides of ``--rule``, ``--scope``
    and ``--set KEY=VALUE`` (a list value: comma-separated numbers)."""
    cfg = load_config(getattr(args, "config", None))
    changes: dict[str, object] = {k: getattr(args, k) for k in ("rule", "scope")
                                  if getattr(args, k, None)}
    from ...config.ir import SPOT_KEYS
    from ...config.presets import with_settings

    for item in getattr(args, "set", None) or []:
        key, _, value = item.partition("=")
        path = SPOT_KEYS.get(key, key).split(".")  # old flat spot_* names still work
        node: object = cfg.ir
        for part in path:
            if not hasattr(node, part):
                raise SystemExit(f"unknown [ir] key {key!r}")
            node = getattr(node, part)
        cur = node
        if isinstance(cur, tuple):  # a list: comma-separated numbers
            val: object = tuple(type(cur[0] if cur else 0.0)(v) for v in value.split(",") if v)
        else:
            val = type(cur)(value) if not isinstance(cur, str) else value
        target = changes
        for part in path[:-1]:
            target = target.setdefault(part, {})  # type: ignore[assignment]
        target[path[-1]] = val
    if changes:
        cfg = with_settings(cfg, {"ir": changes})
    return cfg


def method_list(text: str | None) -> list[str]:
    """``"a, b,c"`` → ``["a", "b", "c"]``."""
    return [m.strip() for m in (text or "").split(",") if m.strip()]


def fmt(value: float | None, digits: int = 3) -> str:
    """A number with ``digits`` decimals; ``–`` for an undefined (None) value."""
    return "–" if value is None else f"{value:.{digits}f}"
