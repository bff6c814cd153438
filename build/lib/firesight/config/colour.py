"""The ``[colour]`` section: the flame-colour layer (spec §2)."""

from __future__ import annotations

from dataclasses import dataclass

from .section import Section

__all__ = ["ColourConfig"]


@dataclass(frozen=True)
class ColourConfig(Section):
    """Flame-colour layer (spec §2). ``rule`` is a name in :data:`firesight.color.RULES`
    (checked when a detector is built, so this section imports no detector code)."""

    SECTION = "colour"
    rule: str = "lab-thesis"
