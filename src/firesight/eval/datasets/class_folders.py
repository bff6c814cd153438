"""``class-folders``: ``<class>/`` folders of images with image-level labels."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from ...io.sources import IMAGE_EXTENSIONS
from .base import NEGATIVE_CLASSES, POSITIVE_CLASSES, Clip, Label, Plane, Sample, images_in

__all__ = ["ClassFolderClip", "is_class_folder"]


def is_class_folder(folder: Path) -> bool:
    """True when every visible sub-folder of ``folder`` is a known class name and one has
    images."""
    subs = [p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")]
    if not subs:
        return False
    names = {p.name.lower() for p in subs}
    known = names & (POSITIVE_CLASSES | NEGATIVE_CLASSES)
    return bool(known) and len(known) == len(names) and any(images_in(p) for p in subs)


class ClassFolderClip(Clip):
    """``<class>/*.jpg`` folders named by class: image-level labels (``fire`` vs ``nofire``)."""

    layout = "class-folders"
    scoring = "image"
    sequential = False

    def __init__(self, root: Path, dataset: str, name: str, target: str = "fire"):
        super().__init__(root, dataset, name, target)
        self.entries: list[tuple[Path, bool]] = []
        for sub in sorted(p for p in self.root.iterdir() if p.is_dir()):
            cls = sub.name.lower()
            if cls in POSITIVE_CLASSES:
                positive = True
            elif cls in NEGATIVE_CLASSES:
                positive = False
            else:
                self._issue(sub, "folder name is not a known class (ignored)")
                continue
            for p in images_in(sub):
                self.entries.append((p, positive))
            others = [q for q in sub.iterdir() if q.is_file() and
                      q.suffix.lower() not in IMAGE_EXTENSIONS]
            for q in others:
                self._issue(q, "not an image file (ignored)")

    def _iter(self, plane: Plane) -> Iterator[Sample]:
        k = 0
        for p, positive in self.entries:
            img = self._read(p)
            if img is None:
                continue
            yield Sample(k, f"{p.parent.name}/{p.stem}", img, "visible", Label(positive))
            k += 1
