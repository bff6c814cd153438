"""One typed configuration object for every detector; TOML load and save.

Each section is a frozen dataclass (:class:`~firesight.config.section.Section`) in a module of
its own, with its defaults — the one place each default is set — and its ``Literal`` mode
fields checked when it is built. A TOML file overrides any subset::

    [colour]
    rule = "lab-thesis"

    [opening]
    size = 5

    [motion.omt]
    iter = 40

Unknown sections or keys, wrong types and mode values outside their choices raise
:class:`~firesight.errors.ConfigError` naming the key. Method presets (``visible-plus``, …) are
TOML files layered over the defaults below the user's own values
(:mod:`firesight.config.presets`).

This package imports nothing from the detector packages: it sits right above the core
(``errors``, ``tomlfile``) so every layer may use it.
"""

from __future__ import annotations

from .colour import ColourConfig
from .fusion import FusionConfig
from .ir import IRConfig
from .learned import LearnedConfig
from .loader import config_from_dict, config_to_toml, load_config
from .motion import MotionConfig
from .pipeline import AlarmConfig, BlobConfig, OpeningConfig, TrackerConfig
from .presets import apply_preset, with_settings
from .section import Section
from .settings import Config
from .smoke import SmokeConfig

__all__ = [
    "Config",
    "Section",
    "ColourConfig",
    "OpeningConfig",
    "BlobConfig",
    "TrackerConfig",
    "AlarmConfig",
    "MotionConfig",
    "IRConfig",
    "FusionConfig",
    "LearnedConfig",
    "SmokeConfig",
    "load_config",
    "config_from_dict",
    "config_to_toml",
    "apply_preset",
    "with_settings",
]
