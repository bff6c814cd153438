"""``frame-masks`` and ``image-masks``: image folders paired with mask folders by file stem."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from ...errors import FiresightError
from ...io.sources import IMAGE_EXTENSIONS
from .base import Clip, Label, Plane, Sample, files_by_stem, natural_key, read_mask

__all__ = ["FrameMaskClip", "ImageMaskClip"]


class _PairedClip(Clip):
    """Shared logic of ``frames|images`` + ``masks`` folders paired by file stem."""

    image_dir = "images"

    def __init__(self, root: Path, dataset: str, name: str, target: str = "fire"):
        super().__init__(root, dataset, name, target)
        imgs = files_by_stem(self.root / self.image_dir, IMAGE_EXTENSIONS)
        masks = files_by_stem(self.root / "masks", IMAGE_EXTENSIONS)
        for stem, m in masks.items():
            if stem not in imgs:
                self._issue(m, f"mask without an image in {self.image_dir}/ (ignored)")
        self.entries: list[tuple[Path, Path | None]] = []
        for stem, p in sorted(imgs.items(), key=lambda kv: natural_key(kv[1])):
            m = masks.get(stem)
            if m is None:
                self._issue(p, "image without a mask in masks/ "
                            + ("(processed, not scored)" if self.sequential else "(skipped)"))
                if not self.sequential:
                    continue
            self.entries.append((p, m))
        if not self.entries:
            self._issue(self.root, f"no {self.image_dir}/masks pairs")

    def _iter(self, plane: Plane) -> Iterator[Sample]:
        k = 0
        for p, m in self.entries:
            img = self._read(p)
            if img is None:
                continue
            label = None
            if m is not None:
                try:
                    mask = read_mask(m)
                except FiresightError:
                    self._issue(m, "unreadable mask; item not scored", read=True)
                    mask = None
                if mask is not None and mask.shape != img.shape[:2]:
                    self._issue(m, f"mask size {mask.shape[1]}x{mask.shape[0]} differs from "
                                f"image {img.shape[1]}x{img.shape[0]}; item not scored",
                                read=True)
                    mask = None
                if mask is not None:
                    label = Label(bool(mask.any()), mask=mask, plane="visible")
            yield Sample(k, p.stem, img, "visible", label, k / self.fps)
            k += 1


class FrameMaskClip(_PairedClip):
    """``frames/NNNN.jpg`` + ``masks/NNNN.png``: consecutive video frames with pixel masks."""

    layout = "frame-masks"
    scoring = "pixel"
    sequential = True
    image_dir = "frames"


class ImageMaskClip(_PairedClip):
    """``images/*`` + ``masks/*`` with matching stems: independent stills with pixel masks."""

    layout = "image-masks"
    scoring = "pixel"
    sequential = False
    image_dir = "images"
