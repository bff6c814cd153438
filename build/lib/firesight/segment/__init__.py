"""Generic image segmentation shared by the IR and smoke detectors."""

from .otsu import otsu_threshold, otsu_threshold_bruteforce

__all__ = ["otsu_threshold", "otsu_threshold_bruteforce"]
