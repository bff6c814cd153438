"""ONNX Runtime inference of a firesight segmentation model (no PyTorch at run time).

:class:`SegmentationModel` turns one frame (uint8 RGB, grey H×W, or RGBA) into calibrated
per-class probability maps at the frame's size:

1. colour: grey → RGB (replicated), RGBA → RGB (alpha dropped);
2. scale to [0, 1] float32, pad right/bottom by edge replication to a multiple of the model's
   stride (odd sizes work);
3. run the graph (one intra-op thread by default: the pipeline's speed target is one core);
4. crop the padding from the 1/``output_scale`` logits, calibrate
   ``p = sigmoid(logit / T_class)`` (temperature scaling fitted on validation data), and resize
   bilinearly to the frame size.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from .model_file import ModelInfo, open_session

__all__ = ["SegmentationModel", "as_rgb", "pad_to"]


def as_rgb(image: np.ndarray) -> np.ndarray:
    """uint8 H×W×3 RGB from uint8 grey (H×W or H×W×1), RGB or RGBA."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise InputError("image", f"expected uint8, got {a.dtype}")
    if a.ndim == 2:
        return np.repeat(a[..., None], 3, axis=2)
    if a.ndim == 3 and a.shape[2] == 1:
        return np.repeat(a, 3, axis=2)
    if a.ndim == 3 and a.shape[2] == 3:
        return a
    if a.ndim == 3 and a.shape[2] == 4:
        return np.ascontiguousarray(a[..., :3])
    raise InputError("image", f"expected H×W grey, H×W×3 RGB or H×W×4 RGBA, got {a.shape}")


def pad_to(x: np.ndarray, stride: int) -> np.ndarray:
    """Pad an H×W×C array right/bottom (edge values) to multiples of ``stride``."""
    h, w = x.shape[:2]
    ph, pw = (-h) % stride, (-w) % stride
    if ph == 0 and pw == 0:
        return x
    return cv2.copyMakeBorder(x, 0, ph, 0, pw, cv2.BORDER_REPLICATE)


@dataclass
class Probabilities:
    """Per-class calibrated probability maps (float32 H×W in [0, 1]) and stage times."""

    maps: dict[str, np.ndarray]
    timings: dict[str, float]


class SegmentationModel:
    """A validated model file with its ONNX Runtime session (see module doc)."""

    def __init__(self, path: str | Path | None = None, threads: int = 1):
        self.info: ModelInfo
        self.info, self.session = open_session(path, threads)
        self.input_name = self.session.get_inputs()[0].name
        self._inv_t = np.array([1.0 / self.info.temperature[c] for c in self.info.classes],
                               np.float32)

    @property
    def classes(self) -> tuple[str, ...]:
        return self.info.classes

    def logits(self, image: np.ndarray) -> np.ndarray:
        """Raw logits C×h×w at 1/``output_scale`` of the (unpadded) frame size."""
        rgb = as_rgb(image)
        h, w = rgb.shape[:2]
        x = pad_to(rgb, self.info.stride)
        t = (x.astype(np.float32) * np.float32(1 / 255)).transpose(2, 0, 1)[None]
        out = self.session.run(None, {self.input_name: np.ascontiguousarray(t)})[0][0]
        s = self.info.output_scale
        return out[:, : -(-h // s), : -(-w // s)]

    def probabilities(self, image: np.ndarray, classes: tuple[str, ...] | None = None,
                      scale: float = 1, upscale_below: int = 0,
                      max_side: int = 0) -> Probabilities:
        """Calibrated probability maps at the frame size for ``classes`` (default all).

        ``scale`` > 1 runs the network on the frame enlarged by that factor (bilinear): a small
        frame's small fire then covers more cells of the 1/2-resolution output; ``scale`` < 1
        runs it on the frame shrunk by that factor (area averaging; at least 8 px a side) —
        a quarter of the work at ½, for large, slowly changing evidence such as smoke
        (``[learned] plume_input_scale``). ``upscale_below`` > 0: ``scale = 2`` for frames whose
        long side is shorter than it (``[learned] upscale_below``). ``max_side`` > 0: a frame
        whose long side (after ``scale``) is above it is shrunk to that long side (``[learned]
        network_max_side``).
        """
        import time

        if not scale > 0:
            raise InputError("scale", f"must be > 0, got {scale}")
        t0 = time.perf_counter()
        rgb = as_rgb(image)
        h, w = rgb.shape[:2]
        if max(h, w) < upscale_below:
            scale = max(scale, 2)
        if max_side > 0 and max(h, w) * scale > max_side:
            scale = max_side / max(h, w)
        if scale != 1:
            size = (max(8, round(w * scale)), max(8, round(h * scale)))
            rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_LINEAR if scale > 1
                             else cv2.INTER_AREA)
        lg = self.logits(rgb)
        t1 = time.perf_counter()
        maps = {}
        for k, c in enumerate(self.info.classes):
            if classes is not None and c not in classes:
                continue
            p = 1.0 / (1.0 + np.exp(-lg[k] * self._inv_t[k]))
            maps[c] = cv2.resize(p.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
        t2 = time.perf_counter()
        return Probabilities(maps, {"network": t1 - t0, "probability": t2 - t1})
