"""Layout ``class-masks``: ``images/*`` + class-valued ``masks/*.png`` + ``classes.json``
(+ optional COCO ``boxes.json``), e.g. ``fire-smoke-masks/<set>/``.

``classes.json`` maps class name → mask value (``{"background": 0, "fire": 127, "smoke":
254}``). The folder gives one clip **per target class present** (``fire``, ``smoke``), named
``<folder>/fire`` and ``<folder>/smoke``: label mask = pixels with that class's value (±1, JPEG
or resampling noise), and — when ``boxes.json`` (COCO: ``images``, ``annotations`` with
``bbox`` [x, y, w, h] in pixels, ``categories``) has the class — the label boxes of that class,
so the clip is scored at pixel *and* box level (the boxes are the reliable label of
machine-made masks). Problems (mask without image, size mismatch, unreadable file, malformed
annotation, a box outside the image) are :class:`~firesight.eval.datasets.Issue` records.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from ...errors import FiresightError
from ...io.sources import IMAGE_EXTENSIONS, read_image
from .base import Clip, Label, Plane, Sample, _read_any
from .base import files_by_stem as _files_by_stem
from .base import natural_key as _natural_key

__all__ = ["ClassMaskClip", "is_class_masks", "class_mask_clips", "read_coco_boxes"]

TARGETS = ("fire", "smoke")


def is_class_masks(folder: Path) -> bool:
    return (folder / "images").is_dir() and (folder / "masks").is_dir() and \
        (folder / "classes.json").is_file()


def read_coco_boxes(path: Path, issues: list[tuple[str, str]]
                    ) -> dict[str, dict[str, list[tuple[float, float, float, float]]]]:
    """``{image stem: {class name: [(x, y, w, h), …]}}`` from a COCO file (boxes only)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        cats = {int(c["id"]): str(c["name"]).lower() for c in data["categories"]}
        images = {int(i["id"]): Path(str(i["file_name"])).stem for i in data["images"]}
        anns = data["annotations"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        issues.append((str(path), f"unreadable COCO file ({exc}); boxes not used"))
        return {}
    out: dict[str, dict[str, list[tuple[float, float, float, float]]]] = {s: {} for s in
                                                                           images.values()}
    for k, a in enumerate(anns):
        try:
            stem = images[int(a["image_id"])]
            name = cats[int(a["category_id"])]
            x, y, w, h = (float(v) for v in a["bbox"])
            if not (np.isfinite([x, y, w, h]).all() and w > 0 and h > 0):
                raise ValueError(f"bad bbox {a['bbox']}")
        except (KeyError, ValueError, TypeError) as exc:
            issues.append((f"{path}#annotation-{k}", f"malformed annotation ({exc}); ignored"))
            continue
        out.setdefault(stem, {}).setdefault(name, []).append((x, y, w, h))
    return out


class ClassMaskClip(Clip):
    """Stills of one target class from a class-valued mask folder (module doc)."""

    layout = "class-masks"
    scoring = "pixel"
    sequential = False

    def __init__(self, root: Path, dataset: str, name: str, target: str, value: int,
                 boxes: dict[str, dict[str, list]] | None, issues: list[tuple[str, str]]):
        super().__init__(root, dataset, name, target)
        self.value = int(value)
        self.boxes = boxes
        for path, problem in issues:
            self._issue(path, problem)
        imgs = _files_by_stem(self.root / "images", IMAGE_EXTENSIONS)
        masks = _files_by_stem(self.root / "masks", IMAGE_EXTENSIONS)
        for stem, m in masks.items():
            if stem not in imgs:
                self._issue(m, "mask without an image in images/ (ignored)")
        self.entries = []
        for stem, p in sorted(imgs.items(), key=lambda kv: _natural_key(kv[1])):
            if stem not in masks:
                self._issue(p, "image without a mask in masks/ (skipped)")
                continue
            self.entries.append((p, masks[stem]))

    def __len__(self) -> int:
        return len(self.entries)

    def _iter(self, plane: Plane) -> Iterator[Sample]:
        k = 0
        for p, m in self.entries:
            try:
                img = read_image(p)
            except FiresightError as exc:
                self._issue(p, f"unreadable image ({exc}); skipped", read=True)
                continue
            try:
                raw = _read_any(m, cv2.IMREAD_GRAYSCALE)
            except FiresightError:
                self._issue(m, "unreadable mask; skipped", read=True)
                continue
            h, w = img.shape[:2]
            if raw.shape != (h, w):
                self._issue(m, f"mask size {raw.shape[1]}x{raw.shape[0]} differs from image "
                            f"{w}x{h}; skipped", read=True)
                continue
            mask = np.abs(raw.astype(np.int16) - self.value) <= 1
            boxes = None
            if self.boxes is not None:
                boxes = []
                for x, y, bw, bh in self.boxes.get(p.stem, {}).get(self.target, []):
                    x0, y0 = max(0.0, x), max(0.0, y)
                    x1, y1 = min(float(w), x + bw), min(float(h), y + bh)
                    if x1 - x0 < 1 or y1 - y0 < 1:
                        self._issue(f"{p.name}", f"{self.target} box {(x, y, bw, bh)} outside "
                                    "the image; ignored", read=True)
                        continue
                    boxes.append((x0, y0, x1 - x0, y1 - y0))
            fire = bool(mask.any()) or bool(boxes)
            yield Sample(k, p.stem, img, "visible",
                         Label(fire, mask=mask, boxes=None if boxes is None else tuple(boxes)))
            k += 1


def class_mask_clips(folder: Path, dataset: str, name: str) -> list[Clip]:
    """One :class:`ClassMaskClip` per target class named in ``classes.json``."""
    issues: list[tuple[str, str]] = []
    try:
        classes = {str(k).lower(): int(v) for k, v in
                   json.loads((folder / "classes.json").read_text(encoding="utf-8")).items()}
    except (OSError, ValueError, TypeError, AttributeError) as exc:
        c = ClassMaskClip(folder, dataset, name, "fire", 127, None,
                          [(str(folder / "classes.json"), f"unreadable class map ({exc}); "
                            "folder not evaluated")])
        c.entries = []
        return [c]
    boxes = read_coco_boxes(folder / "boxes.json", issues) \
        if (folder / "boxes.json").is_file() else None
    clips: list[Clip] = []
    for t in TARGETS:
        if t in classes:
            clips.append(ClassMaskClip(folder, dataset, f"{name}/{t}", t, classes[t], boxes,
                                       issues if not clips else []))
    if not clips:
        c = ClassMaskClip(folder, dataset, name, "fire", 127, None,
                          [(str(folder / "classes.json"), "no fire or smoke class; folder not "
                            "evaluated")])
        c.entries = []
        clips.append(c)
    return clips
