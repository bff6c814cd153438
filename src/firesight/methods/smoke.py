"""The smoke detection methods for ``firesight detect`` (spec §7).

- ``smoke`` — :class:`SmokeDetector`: fuzzy likelihood (60)–(66) from the 256×256 table, one
  on-line EKF step (70) per frame on at most ``smoke.online_samples`` confident pixels, threshold,
  opening (25), blobs, tracking, alarm; detections have ``kind = "smoke"``.
- ``smoke-fixed`` — :class:`FixedSmokeDetector`: the same with the parameters held fixed.
- ``smoke-otsu`` — :class:`OtsuSmokeDetector`: the thesis's baseline, Otsu's threshold (§5) on
  the grey level, then the same opening → blobs → tracking tail.

Parameters come from ``config.smoke.params`` (``learned`` | ``initial`` | a TOML path).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from ..config import Config
from ..pipeline.detector import Detector, MaskTracker, Stopwatch
from ..segment.otsu import otsu_threshold
from ..smoke.crisp import smoke_inputs
from ..smoke.ekf import EKFNoise, OnlineTuner
from ..smoke.fuzzy import FuzzySmoke, get_rules
from ..smoke.params import SmokeModel, initial_params, load_model
from ..types import Frame, FrameResult

__all__ = [
    "SmokeDetector",
    "FixedSmokeDetector",
    "OtsuSmokeDetector",
    "load_smoke_model",
    "learned_model_path",
    "SHIPPED_MODELS",
    "grey_level",
]


SHIPPED_MODELS = {
    "learned": "learned-corrected.toml",
    "learned-corrected": "learned-corrected.toml",
    "learned-table-5.1": "learned-table-5.1.toml",
}
"""Names of the parameter files shipped with firesight (tuned by ``firesight train-smoke
../shared/data/smoke-masks --split half --rules <table>``; see ``docs/notes/smoke.md``)."""


def learned_model_path(name: str = "learned") -> Path:
    """Path of a shipped parameter file (:data:`SHIPPED_MODELS`)."""
    return Path(str(resources.files("firesight.smoke").joinpath(SHIPPED_MODELS[name])))


def load_smoke_model(config: Config) -> SmokeModel:
    """The fuzzy model selected by ``config.smoke.params`` (see :class:`SmokeConfig`)."""
    sc = config.smoke
    if sc.params == "initial":
        return SmokeModel(initial_params(sc.i_l1, sc.i_l2, sc.t_max), get_rules(sc.rules),
                          {"source": "initial (Fig. 5.4)"})
    path = learned_model_path(sc.params) if sc.params in SHIPPED_MODELS else Path(sc.params)
    return load_model(path)


def grey_level(image: np.ndarray) -> np.ndarray:
    """uint8 grey level (ITU-R BT.601 luma, OpenCV's RGB→GRAY) for the Otsu baseline."""
    return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)


class _FuzzyBase(Detector):
    online = False

    def __init__(self, config: Config | None = None):
        self.config = config or Config()
        self.model = load_smoke_model(self.config)
        self.fuzzy = FuzzySmoke(self.model.params, self.model.rules)
        self.threshold = self.config.smoke.threshold
        self.tail = MaskTracker(self.config, "smoke")
        sc = self.config.smoke
        self.tuner = OnlineTuner(
            self.fuzzy, samples=sc.online_samples, high=sc.online_high, low=sc.online_low,
            min_confident=sc.online_min_confident,
            noise=EKFNoise(p0=sc.online_p0, q=sc.online_q, r=sc.online_r),
        ) if self.online else None

    def reset(self) -> None:
        self.tail.reset()
        if self.tuner is not None:
            self.tuner.reset()

    def process(self, frame: Frame) -> FrameResult:
        sw = Stopwatch()
        intensity, spread = smoke_inputs(frame.image)
        sw.lap("inputs")
        y = self.fuzzy(intensity, spread)
        sw.lap("fuzzy")
        if self.tuner is not None and self.tuner.step(intensity, spread, y):
            sw.lap("ekf")
            y = self.fuzzy(intensity, spread)  # segment with the parameters tuned on this frame
            sw.lap("fuzzy")
        mask = y > self.threshold
        sw.lap("threshold")
        # each detection's score is the mean likelihood y over its blob's pixels
        return self.tail(frame, mask, sw, {"smoke": mask}, score=y)


class SmokeDetector(_FuzzyBase):
    """``smoke``: fuzzy + on-line EKF + opening + blobs + tracking (the thesis method).

    Per frame: likelihood with the current parameters → one EKF step on its confident pixels →
    the frame is segmented with the updated parameters, which carry over to the next frame."""

    name = "smoke"
    online = True


class FixedSmokeDetector(_FuzzyBase):
    """``smoke-fixed``: the fuzzy system with fixed parameters (no on-line EKF)."""

    name = "smoke-fixed"
    online = False


class OtsuSmokeDetector(Detector):
    """``smoke-otsu``: Otsu's threshold on the grey level (class ``grey ≥ T`` = smoke), then
    opening → blobs → tracking (the baseline of Figs. 5.5, 5.7, 5.9)."""

    name = "smoke-otsu"

    def __init__(self, config: Config | None = None):
        self.config = config or Config()
        self.tail = MaskTracker(self.config, "smoke")

    def reset(self) -> None:
        self.tail.reset()

    def process(self, frame: Frame) -> FrameResult:
        sw = Stopwatch()
        grey = grey_level(frame.image)
        t = otsu_threshold(grey)
        mask = grey >= t
        sw.lap("otsu")
        return self.tail(frame, mask, sw, {"otsu": mask})
