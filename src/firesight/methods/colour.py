"""Visible-range detectors built on the flame-colour layer (spec §2, §4).

- :class:`RuleDetector` — ``rule:<name>``: one raw colour rule, no clean-up; its blobs are still
  tracked so the records have the same shape as every other method's.
- :class:`ColourDetector` — ``colour``: the thesis colour rule (default ``lab-thesis``) + opening
  (25) + blob counter + tracking + alarm. No motion layer (that is method ``visible``).
"""

from __future__ import annotations

from ..color.rules import get_rule
from ..config import Config
from ..pipeline.detector import Detector, MaskTracker, Stopwatch
from ..types import Frame, FrameResult

__all__ = ["RuleDetector", "ColourDetector"]


class RuleDetector(Detector):
    """``rule:<name>`` — the raw mask of one colour rule (no opening)."""

    def __init__(self, rule: str, config: Config | None = None, apply_opening: bool = False):
        self.config = config or Config()
        self.rule_name = rule
        self.rule = get_rule(rule)
        self.name = f"rule:{rule}"
        self.tail = MaskTracker(self.config, "fire", apply_opening=apply_opening)

    def reset(self) -> None:
        self.tail.reset()

    def process(self, frame: Frame) -> FrameResult:
        sw = Stopwatch()
        mask = self.rule(frame.image)
        sw.lap("colour")
        return self.tail(frame, mask, sw, {"colour": mask})


class ColourDetector(RuleDetector):
    """``colour`` — colour rule (``config.colour.rule``) → opening → blobs → tracking → alarm."""

    def __init__(self, config: Config | None = None):
        config = config or Config()
        super().__init__(config.colour.rule, config, apply_opening=True)
        self.name = "colour"
