"""A tiny generated training set in the real layouts (seconds to train on)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def _scene(rng: np.random.Generator, h: int, w: int, fire: bool) -> tuple[np.ndarray, np.ndarray]:
    img = rng.integers(40, 120, (h, w, 3), dtype=np.uint8)
    img[..., 1] = img[..., 0]  # greenish-grey background
    mask = np.zeros((h, w), np.uint8)
    if fire:
        cy, cx = int(rng.integers(10, h - 10)), int(rng.integers(10, w - 10))
        cv2.ellipse(mask, (cx, cy), (7, 5), 0, 0, 360, 255, -1)
        img[mask > 0] = (250, 160, 40)
    return img, mask


def write(path: Path, rgb: np.ndarray) -> None:
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def tiny_training_set(root: Path, seed: int = 0) -> Path:
    """``root/`` with a frame-masks clip per source (2), class folders, and a YOLO set with
    ``data.yaml`` holding one unreadable image, one empty label file and one box outside."""
    rng = np.random.default_rng(seed)
    for clip in ("clip-a", "clip-b"):
        d = root / "visible-fire-video" / clip
        (d / "frames").mkdir(parents=True)
        (d / "masks").mkdir()
        for k in range(4):
            img, m = _scene(rng, 48, 64, fire=k > 0)
            write(d / "frames" / f"{k + 1:04d}.png", img)
            cv2.imwrite(str(d / "masks" / f"{k + 1:04d}.png"), m)
    c = root / "image-labels" / "photos"
    for cls, fire in (("fire", True), ("nofire", False)):
        (c / cls).mkdir(parents=True)
        for k in range(3):
            write(c / cls / f"{k}.png", _scene(rng, 40, 40, fire)[0])
    y = root / "boxes" / "cctv"
    (y / "images").mkdir(parents=True)
    (y / "labels").mkdir()
    (y / "data.yaml").write_text("names:\n  0: fire\n  1: default\n  2: smoke\n")
    for k in range(4):
        img, m = _scene(rng, 48, 48, fire=True)
        write(y / "images" / f"im{k}.png", img)
        ys, xs = np.nonzero(m)
        xc, yc = (xs.min() + xs.max() + 1) / 2 / 48, (ys.min() + ys.max() + 1) / 2 / 48
        bw, bh = (xs.max() - xs.min() + 1) / 48, (ys.max() - ys.min() + 1) / 48
        (y / "labels" / f"im{k}.txt").write_text(f"0 {xc:.4f} {yc:.4f} {bw:.4f} {bh:.4f}\n")
    (y / "images" / "broken.png").write_bytes(b"\x89PNG not really")
    (y / "labels" / "broken.txt").write_text("0 0.5 0.5 0.2 0.2\n")
    (y / "labels" / "im1.txt").write_text("")  # empty label file
    with (y / "labels" / "im2.txt").open("a") as f:
        f.write("2 1.7 1.7 0.1 0.1\n")  # a box outside the image
    return root
