"""Method ``learned-motion``: the learned fire mask as the first layer of the two-layer detector.

``visible-plus`` (docs/motion.md) is colour rule ∧ camera-compensated OMT motion rule (+ the
region decision: a colour blob is kept when enough of it moves like fire). Here the colour rule
is replaced by the learned network's fire mask (calibrated probability ≥ the model's
validated threshold), everything else — camera compensation, Horn–Schunck + OMT flow on the
crop around the candidates, the motion rule, region decision, opening, blobs, tracking, alarm —
is ``visible-plus`` unchanged. The motion evidence thus acts as a *gate* on the learned
candidates. Like every motion method it needs a previous frame: the first frame of a source
(and every still image) has no detections.
"""

from __future__ import annotations

import numpy as np

from ..config import Config
from .learned import _model
from .visible import VisibleDetector, plus_config

__all__ = ["LearnedRule", "learned_motion"]


class LearnedRule:
    """A colour-rule stand-in: RGB image → bool mask of learned fire probability ≥ threshold."""

    def __init__(self, threads: int = 1):
        self.model = _model(None, threads)
        self.threshold = self.model.info.thresholds["fire"]

    def __call__(self, image: np.ndarray) -> np.ndarray:
        return self.model.probabilities(image, ("fire",)).maps["fire"] >= self.threshold


def learned_motion(config: Config | None = None) -> VisibleDetector:
    """Factory of ``learned-motion`` (module doc)."""
    det = VisibleDetector(plus_config(config), "learned-motion")
    det.rule = LearnedRule()
    return det
