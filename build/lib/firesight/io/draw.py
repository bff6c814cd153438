"""Overlays for annotated video and figures: tinted mask, boxes, track ids, alarm banner."""

from __future__ import annotations

import cv2
import numpy as np

from ..types import FrameResult

__all__ = ["annotate", "KIND_COLOURS"]

KIND_COLOURS = {"fire": (255, 60, 0), "smoke": (80, 160, 255)}
"""RGB colour of each detection kind's overlay."""


def annotate(result: FrameResult, tint: float = 0.45) -> np.ndarray:
    """An RGB uint8 copy of the frame with the mask tinted, boxes, track ids and alarm banner."""
    img = result.frame.image.copy()
    kinds = {d.kind for d in result.detections} or {"fire"}
    colour = np.array(KIND_COLOURS["smoke" if kinds == {"smoke"} else "fire"], np.float32)
    if result.mask.any():
        m = result.mask
        img[m] = (img[m].astype(np.float32) * (1 - tint) + colour * tint).astype(np.uint8)
    h, w = img.shape[:2]
    scale = max(0.35, min(w, h) / 700)
    thick = max(1, int(round(scale * 2)))
    for det in result.detections:
        x, y, bw, bh = det.bbox
        c = KIND_COLOURS.get(det.kind, (255, 255, 0))
        cv2.rectangle(img, (x, y), (x + bw - 1, y + bh - 1), c, thick)
        label = f"{det.kind} #{det.track_id}"
        if det.score is not None:
            label += f" {det.score:.2f}"
        cv2.putText(img, label, (x, max(10, y - 3)), cv2.FONT_HERSHEY_SIMPLEX, scale * 0.8,
                    c, thick, cv2.LINE_AA)
    if result.alarm:
        bar = max(14, int(24 * scale))
        cv2.rectangle(img, (0, 0), (w - 1, bar), (200, 0, 0), -1)
        cv2.putText(img, "FIRE ALARM", (6, bar - 5), cv2.FONT_HERSHEY_SIMPLEX, scale,
                    (255, 255, 255), thick, cv2.LINE_AA)
    cv2.putText(img, f"{result.frame.source} {result.frame.name}", (4, h - 6),
                cv2.FONT_HERSHEY_SIMPLEX, scale * 0.6, (255, 255, 255), 1, cv2.LINE_AA)
    return img
