"""The registry of detection methods (the names ``firesight detect --method`` accepts).

Methods are registered by name with a factory ``(Config) -> Detector`` given as an import path,
so adding a method is one line here and importing the registry stays cheap. ``rule:<name>`` is
resolved against :data:`firesight.color.RULES`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from ..color.rules import RULES
from ..config import Config
from ..errors import MethodError
from ..pipeline.detector import Detector

__all__ = ["COMPANIONS", "METHODS", "make_detector", "method_names", "register_method"]

METHODS: dict[str, str] = {
    "colour": "firesight.methods.colour:ColourDetector",
    "visible": "firesight.methods.visible:visible",
    "visible-plus": "firesight.methods.visible:visible_plus",
    "visible-plus-lab": "firesight.methods.visible:visible_plus_lab",
    "smoke": "firesight.methods.smoke:SmokeDetector",
    "smoke-fixed": "firesight.methods.smoke:FixedSmokeDetector",
    "smoke-otsu": "firesight.methods.smoke:OtsuSmokeDetector",
    "ir": "firesight.methods.ir:IRDetector",
    "ir-otsu": "firesight.methods.ir:IROtsuDetector",
    "ir-plus": "firesight.methods.ir_plus:IRPlusDetector",
    "ir-learned": "firesight.methods.ir_learned:IRLearnedDetector",
    "fusion": "firesight.methods.fusion:FusionDetector",
    "learned": "firesight.methods.learned:learned",
    "learned-smoke": "firesight.methods.learned:learned_smoke",
    "learned-fire-smoke": "firesight.methods.learned:learned_fire_smoke",
    "learned-plume": "firesight.methods.learned:learned_plume",
    "learned-fire-plume": "firesight.methods.learned:learned_fire_plume",
    "learned-motion": "firesight.methods.learned_motion:learned_motion",
}
"""Method name → ``"module:factory"``; the factory takes a :class:`Config`."""

COMPANIONS: dict[str, dict[str, tuple[str, ...]]] = {
    "learned": {"smoke": ("learned-smoke", "learned-plume")},
}
"""A method's siblings for the other detection kind: ``firesight eval --methods learned`` scores
smoke labels with the shared network's smoke channel and with the distant-plume network, each
under its own name (:func:`firesight.eval.runner.plan_tasks`)."""

_FACTORIES: dict[str, Callable[[Config], Detector]] = {}


def register_method(name: str, factory: Callable[[Config], Detector]) -> None:
    """Register a method at run time (plug-ins, tests)."""
    _FACTORIES[name] = factory


def method_names() -> list[str]:
    """Every accepted ``--method`` value (``rule:*`` expanded)."""
    return sorted(set(METHODS) | set(_FACTORIES)) + [f"rule:{r}" for r in RULES]


def make_detector(method: str, config: Config | None = None) -> Detector:
    """A fresh detector for ``method`` with ``config`` (defaults when None)."""
    config = config or Config()
    if method.startswith("rule:"):
        from .colour import RuleDetector

        return RuleDetector(method.split(":", 1)[1], config)
    if "+" in method:  # several detectors in one pass, e.g. colour+smoke
        from .combined import CombinedDetector

        return CombinedDetector([make_detector(m, config) for m in method.split("+")], method)
    if method in _FACTORIES:
        return _FACTORIES[method](config)
    if method not in METHODS:
        raise MethodError(
            f"unknown method {method!r}; known methods: {', '.join(method_names())}"
        )
    module, attr = METHODS[method].split(":")
    factory = getattr(importlib.import_module(module), attr)
    return factory(config)
