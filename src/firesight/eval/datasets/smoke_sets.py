"""Reading the labelled smoke sets of the ``smoke-split`` protocol and of
``firesight train-smoke``: ``smoke-masks`` pairs with the tuning/scoring split, and
``smoke-polygons`` (VIA polygons).

``smoke-masks`` layout: ``<set>/images/*.jpg`` with ``<set>/masks/<stem>.png`` (non-zero in any
channel = smoke, :func:`~.base.read_mask_any_channel`); the argument may be the top folder (all
sets) or one set. Split ``half`` = the images at even positions of the sorted list (0, 2, 4, …)
— used for tuning; ``other-half`` = odd positions — used for scoring; ``all`` = every image.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ...errors import InputError
from ...io.sources import read_image
from .base import read_mask_any_channel

__all__ = ["MaskPair", "SPLITS", "find_mask_pairs", "split_pairs", "load_pair", "PolygonImage",
           "find_polygon_images"]

SPLITS = ("all", "half", "other-half")
_IMAGE_EXT = (".jpg", ".jpeg", ".png", ".bmp")


@dataclass(frozen=True)
class MaskPair:
    """One labelled image: ``image`` and ``mask`` paths."""

    image: Path
    mask: Path

    @property
    def name(self) -> str:
        return self.image.stem


def find_mask_pairs(dataset: str | Path) -> list[MaskPair]:
    """Every ``images/X.*`` with a ``masks/X.png`` under ``dataset`` (sorted by path)."""
    root = Path(dataset)
    if not root.exists():
        raise InputError(str(root), "dataset folder does not exist")
    pairs = []
    img_dirs = sorted(p for p in [root / "images", *root.glob("*/images")] if p.is_dir())
    for img_dir in img_dirs:
        for img in sorted(img_dir.iterdir()):
            if img.suffix.lower() not in _IMAGE_EXT:
                continue
            m = img_dir.parent / "masks" / f"{img.stem}.png"
            if m.exists():
                pairs.append(MaskPair(img, m))
    if not pairs:
        raise InputError(str(root), "no images/*.jpg with masks/*.png found")
    return pairs


def split_pairs(pairs: list[MaskPair], split: str) -> list[MaskPair]:
    """The ``split`` (``all``, ``half``, ``other-half``) of a sorted pair list."""
    if split == "all":
        return list(pairs)
    if split == "half":
        return pairs[0::2]
    if split == "other-half":
        return pairs[1::2]
    raise InputError("split", f"unknown split {split!r} (known: {', '.join(SPLITS)})")


def load_pair(pair: MaskPair) -> tuple[np.ndarray, np.ndarray]:
    """``(RGB uint8 image, bool mask)``; a mask of another size is rejected."""
    img = read_image(pair.image)
    m = read_mask_any_channel(pair.mask)
    if m.shape != img.shape[:2]:
        raise InputError(str(pair.mask), f"size {m.shape} differs from image {img.shape[:2]}")
    return img, m


@dataclass(frozen=True)
class PolygonImage:
    """An image with its smoke polygons (VIA format) rendered to a mask on demand."""

    image: Path
    polygons: tuple[tuple[tuple[int, int], ...], ...]

    def mask(self, shape: tuple[int, int]) -> np.ndarray:
        m = np.zeros(shape, np.uint8)
        for poly in self.polygons:
            cv2.fillPoly(m, [np.array(poly, np.int32).reshape(-1, 1, 2)], 1)
        return m.astype(bool)


def find_polygon_images(dataset: str | Path) -> list[PolygonImage]:
    """Every annotated image of VIA ``via_region_data.json`` files under ``dataset``.

    Only ``polygon`` regions count (the harness's ``via-polygons`` reader also takes rect,
    circle and ellipse shapes); vertices are whole pixels.
    """
    root = Path(dataset)
    out = []
    for js in sorted(root.rglob("*.json")):
        try:
            data = json.loads(js.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(str(js), f"cannot read VIA annotations: {exc}") from None
        for rec in data.values():
            if not isinstance(rec, dict) or "filename" not in rec:
                continue
            regions = rec.get("regions") or {}
            if isinstance(regions, dict):
                regions = list(regions.values())
            polys = []
            for r in regions:
                sa = r.get("shape_attributes", {})
                if sa.get("name") == "polygon":
                    polys.append(tuple(zip(sa["all_points_x"], sa["all_points_y"], strict=True)))
            img = js.parent / rec["filename"]
            if polys and img.exists():
                out.append(PolygonImage(img, tuple(polys)))
    return out
