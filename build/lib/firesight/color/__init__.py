"""Colour spaces (spec §1) and flame-colour rules (spec §2)."""

from .rules import RULES, apply_rule, get_rule
from .spaces import rgb_to_hsi, rgb_to_hsv, rgb_to_lab_cie, rgb_to_lab_thesis, rgb_to_ycbcr

__all__ = [
    "RULES",
    "apply_rule",
    "get_rule",
    "rgb_to_hsi",
    "rgb_to_hsv",
    "rgb_to_lab_cie",
    "rgb_to_lab_thesis",
    "rgb_to_ycbcr",
]
