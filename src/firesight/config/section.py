"""The base of every configuration section: a frozen dataclass whose mode fields are
``Literal`` types, checked when the section is built (from TOML or in code)."""

from __future__ import annotations

import functools
import typing
from dataclasses import dataclass, fields
from typing import Any, Literal

__all__ = ["Section", "literal_choices"]


@functools.cache
def _literal_fields(cls: type) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    """``(name, choices)`` of the ``Literal`` fields of a section class (resolved once)."""
    hints = typing.get_type_hints(cls)
    return tuple((f.name, c) for f in fields(cls)
                 if (c := literal_choices(hints[f.name])) is not None)


def literal_choices(annotation: Any) -> tuple[Any, ...] | None:
    """The allowed values of a ``Literal[...]`` annotation, else None."""
    if typing.get_origin(annotation) is Literal:
        return typing.get_args(annotation)
    return None


@dataclass(frozen=True)
class Section:
    """A configuration section. Subclasses define fields and may extend :meth:`check`.

    ``Literal`` fields are validated against their choices; a bad value raises ``ValueError``
    naming ``<section>.<field>`` and the choices (:func:`firesight.config.loader` turns it into a
    :class:`~firesight.errors.ConfigError`).
    """

    #: The dotted TOML name of the section (``"motion.omt"``), used in error messages.
    SECTION: typing.ClassVar[str] = ""
    #: Keys of earlier releases → their dotted path below this section (still read, with a
    #: deprecation warning naming the new key).
    ALIASES: typing.ClassVar[dict[str, str]] = {}

    def __post_init__(self) -> None:
        for name, choices in _literal_fields(type(self)):
            if getattr(self, name) not in choices:
                raise ValueError(
                    f"{self.SECTION}.{name} must be one of "
                    f"{', '.join(repr(c) for c in choices)}, got {getattr(self, name)!r}")
        self.check()

    def check(self) -> None:
        """Range checks beyond the field types (raise ``ValueError`` naming the key)."""

    def _require(self, ok: bool, key: str, message: str) -> None:
        if not ok:
            raise ValueError(f"{self.SECTION}.{key} {message}")
