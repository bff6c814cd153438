"""Method ``learned-motion``: the learned fire mask as the first layer of the two-layer detector.

``visible-plus`` (docs/motion.md) is colour rule ∧ camera-compensated OMT motion rule (+ the
region decision: a colour blob is kept when enough of it moves like fire). Here the colour rule
is replaced by the learned network's fire mask (calibrated probability ≥ the model's
validated threshold), everything else — camera compensation, Horn–Schunck + OMT flow on the
crop around the candidates, the motion rule, region decision, opening, blobs, tracking, alarm —
is ``visible-plus`` unchanged. The motion evidence thus acts as a *gate* on the learned
candidates (after the fire candidate verifier, as in ``learned``). Like every motion method
it needs a previous frame: the first frame of a source (and every still image) has no detections.
"""

from __future__ import annotations

import numpy as np

from ..config import Config
from ..config.presets import apply_preset, with_settings
from .learned import (
    candidate_thresholds,
    configured_model,
    fire_verifier,
    open_candidates,
    verify,
)
from .visible import VisibleDetector, plus_config

__all__ = ["LearnedRule", "learned_motion"]


class LearnedRule:
    """A colour-rule stand-in: RGB image → bool mask of learned fire probability ≥ threshold
    (model, threads, threshold and upscaling from ``[learned]``, as for ``learned``), opened and
    without the pieces the fire candidate verifier declines when ``[learned] fire_verifier``
    is on — ``learned-motion`` takes it from the ``learned`` preset (``"auto"``) unless the
    user's file sets it — so the motion gate works on the mask ``learned`` itself uses."""

    def __init__(self, config: Config | None = None):
        config = config or Config()
        self.config = config
        self.model, thresholds = configured_model(config, ("fire",))
        self.upscale_below = config.learned.upscale_below
        self.verifier = fire_verifier(config, self.model, "learned-motion")
        self.threshold, self.core_threshold = candidate_thresholds(config, self.verifier,
                                                                   thresholds["fire"])

    def __call__(self, image: np.ndarray) -> np.ndarray:
        p = self.model.probabilities(image, ("fire",), upscale_below=self.upscale_below
                                     ).maps["fire"]
        cand = p >= self.threshold
        if self.verifier is None:
            return cand
        return verify(self.verifier, self.config, image, p, open_candidates(self.config, cand),
                      self.core_threshold)[0]


def learned_motion(config: Config | None = None) -> VisibleDetector:
    """Factory of ``learned-motion`` (module doc)."""
    det = VisibleDetector(plus_config(config), "learned-motion")
    config = config or Config()
    if "learned.fire_verifier" not in config.explicit:
        config = with_settings(config, {"learned": {
            "fire_verifier": apply_preset(Config(), "learned").learned.fire_verifier}})
    det.rule = LearnedRule(config)
    return det
