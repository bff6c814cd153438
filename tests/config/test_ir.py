"""The ``[ir]`` and ``[fusion]`` config sections: TOML round trip and key-naming errors."""

from __future__ import annotations

import math

import pytest

from firesight.config import Config, config_from_dict, config_to_toml, load_config
from firesight.errors import ConfigError


def test_defaults_are_the_thesis_method_and_round_trip(tmp_path):
    c = Config()
    assert (c.ir.rule, c.ir.scope, c.ir.decision, c.ir.otsu_passes) == \
        ("literal", "frame", "pixel", 1)
    assert c.ir.min_temperature_c == -math.inf and c.fusion.ir_mask == "fire"
    p = tmp_path / "c.toml"
    p.write_text(config_to_toml(c))
    assert load_config(p) == c


def test_overrides_and_errors():
    c = config_from_dict({"ir": {"rule": "circular", "celsius_range": [10, 400],
                                 "min_temperature_c": 150},
                          "fusion": {"ir_mask": "hot", "calibration": "cal.toml"}})
    assert c.ir.rule == "circular" and tuple(c.ir.celsius_range) == (10, 400)
    assert c.ir.min_temperature_c == 150.0 and c.fusion.ir_mask == "hot"
    with pytest.raises(ConfigError, match="ir.rule"):
        config_from_dict({"ir": {"rule": "magic"}})
    with pytest.raises(ConfigError, match="ir.lk_window"):
        config_from_dict({"ir": {"lk_window": 4}})
    with pytest.raises(ConfigError, match="ir.celsius_range"):
        config_from_dict({"ir": {"celsius_range": [500, 0]}})
    with pytest.raises(ConfigError, match="ir.nope"):
        config_from_dict({"ir": {"nope": 1}})
    with pytest.raises(ConfigError, match="fusion.ir_mask"):
        config_from_dict({"fusion": {"ir_mask": "both"}})
