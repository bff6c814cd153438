"""The root of the configuration: :class:`Config`, one field per section."""

from __future__ import annotations

from dataclasses import dataclass, field

from .colour import ColourConfig
from .fusion import FusionConfig
from .ir import IRConfig
from .learned import LearnedConfig
from .motion import MotionConfig
from .pipeline import AlarmConfig, BlobConfig, OpeningConfig, TrackerConfig
from .smoke import SmokeConfig

__all__ = ["Config"]


@dataclass(frozen=True)
class Config:
    """All detector settings, one section per stage.

    ``explicit``: the dotted keys (``"motion.omt.iter"``) the user's file set — not a TOML key;
    a method preset leaves these alone even where the value equals the default.
    """

    colour: ColourConfig = field(default_factory=ColourConfig)
    opening: OpeningConfig = field(default_factory=OpeningConfig)
    blobs: BlobConfig = field(default_factory=BlobConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    alarm: AlarmConfig = field(default_factory=AlarmConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    smoke: SmokeConfig = field(default_factory=SmokeConfig)
    ir: IRConfig = field(default_factory=IRConfig)
    fusion: FusionConfig = field(default_factory=FusionConfig)
    learned: LearnedConfig = field(default_factory=LearnedConfig)
    explicit: frozenset[str] = field(default=frozenset(), compare=False, repr=False,
                                     metadata={"toml": False})
