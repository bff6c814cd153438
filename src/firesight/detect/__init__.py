"""Detectors: pure compute stages and the pipelines composed of them."""

from .methods import make_detector, method_names
from .pipeline import Detector, MaskTracker

__all__ = ["Detector", "MaskTracker", "make_detector", "method_names"]
