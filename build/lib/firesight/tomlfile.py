"""Reading TOML files with errors that name the file (config, calibration, smoke models)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from .errors import ConfigError, InputError

__all__ = ["read_toml"]


def read_toml(
    path: str | Path, what: str, error: type[ConfigError] | type[InputError] = ConfigError
) -> dict[str, Any]:
    """The parsed TOML of ``path``; ``error(path, "cannot read <what>: …")`` when the file cannot
    be read and ``error(path, "not valid TOML: …")`` when it does not parse."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(str(p), f"cannot read {what}: {exc.strerror or exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(str(p), f"not valid TOML: {exc}") from None
