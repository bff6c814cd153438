"""Layout ``yolo-yaml``: a *visible* YOLO set with class names in ``data.yaml`` (Ultralytics),
e.g. ``visible-fire-boxes/roboflow-fire8/``: ``images/*``, ``labels/*.txt`` (``cls xc yc w h``
normalised), ``data.yaml`` with ``names:`` (a mapping ``0: fire`` or a list).

The folder gives one clip **per target class named** (``fire``, ``smoke``; case-insensitive),
named ``<folder>/fire`` and ``<folder>/smoke``, scored at box level in the visible plane. Boxes
of other classes (e.g. ``default``) are not labels of either target and are ignored. An image
whose label file is empty has no target (a negative image). A box outside the image is an issue
(that box is ignored); a malformed line makes its image unscored (an issue names file and line).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

from ...errors import FiresightError
from ...io.sources import IMAGE_EXTENSIONS, read_image
from .base import Clip, Label, Plane, Sample
from .base import files_by_stem as _files_by_stem
from .base import natural_key as _natural_key
from .yolo import parse_yolo_line

__all__ = ["YoloYamlClip", "is_yolo_yaml", "yolo_yaml_clips", "read_yaml_names",
           "read_class_names"]

TARGETS = ("fire", "smoke")


def read_class_names(folder: Path) -> dict[int, str] | None:
    """YOLO class names from ``data.yaml`` (``names:`` as a mapping or a list) or
    ``classes.txt``/``obj.names`` (one a line); None when there is no such file."""
    y = folder / "data.yaml"
    if y.is_file():
        text = y.read_text(encoding="utf-8", errors="replace")
        names: dict[int, str] = {}
        m = re.search(r"^names:\s*\[(.*?)\]", text, re.M | re.S)
        if m:
            for k, n in enumerate(m.group(1).split(",")):
                names[k] = n.strip().strip("'\"").lower()
            return names
        block = False
        for line in text.splitlines():
            s = line.split("#", 1)[0].rstrip()
            if re.match(r"^names:\s*$", s):
                block = True
                continue
            if block:
                mm = re.match(r"^\s+(\d+)\s*:\s*(.+)$", s)
                ml = re.match(r"^\s+-\s*(.+)$", s)
                if mm:
                    names[int(mm.group(1))] = mm.group(2).strip().strip("'\"").lower()
                elif ml:
                    names[len(names)] = ml.group(1).strip().strip("'\"").lower()
                elif s.strip():
                    break
        return names or None
    for fn in ("classes.txt", "obj.names"):
        f = folder / fn
        if f.is_file():
            return {k: s.strip().lower() for k, s in
                    enumerate(q for q in f.read_text().splitlines() if q.strip())}
    return None


def read_yaml_names(path: Path) -> dict[int, str]:
    """Class names of an Ultralytics ``data.yaml`` (no YAML library needed for this key)."""
    return read_class_names(path.parent) or {}


def is_yolo_yaml(folder: Path) -> bool:
    if not ((folder / "images").is_dir() and (folder / "labels").is_dir()
            and (folder / "data.yaml").is_file()):
        return False
    return bool(set(read_yaml_names(folder / "data.yaml").values()) & set(TARGETS))


class YoloYamlClip(Clip):
    """Box labels of one target class from a visible YOLO folder (module doc)."""

    layout = "yolo-yaml"
    scoring = "box"
    sequential = False

    def __init__(self, root: Path, dataset: str, name: str, target: str, class_ids: set[int]):
        super().__init__(root, dataset, name, target)
        self.class_ids = set(class_ids)
        imgs = _files_by_stem(self.root / "images", IMAGE_EXTENSIONS)
        labels = _files_by_stem(self.root / "labels", {".txt"})
        for stem, lab in labels.items():
            if stem not in imgs:
                self._issue(lab, "label without an image in images/ (ignored)")
        self.entries = []
        for stem, p in sorted(imgs.items(), key=lambda kv: _natural_key(kv[1])):
            if stem not in labels:
                self._issue(p, "image without a label file in labels/ (skipped)")
                continue
            self.entries.append((p, labels[stem]))

    def __len__(self) -> int:
        return len(self.entries)

    def _boxes(self, path: Path, w: int, h: int) -> list | None:
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            self._issue(path, f"unreadable label file ({exc}); item not scored", read=True)
            return None
        out = []
        for ln, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            try:
                box = parse_yolo_line(line, normalised=False)
            except ValueError as exc:
                self._issue(f"{path}:{ln}", f"malformed YOLO line ({exc}); item not scored",
                            read=True)
                return None
            if box.cls not in self.class_ids:
                continue
            px = box.clipped(w, h)
            if px is None:
                self._issue(f"{path}:{ln}", "box outside the image; box ignored", read=True)
                continue
            out.append(px)
        return out

    def _iter(self, plane: Plane) -> Iterator[Sample]:
        k = 0
        for p, lab in self.entries:
            try:
                img = read_image(p)
            except FiresightError as exc:
                self._issue(p, f"unreadable image ({exc}); skipped", read=True)
                continue
            h, w = img.shape[:2]
            boxes = self._boxes(lab, w, h)
            label = None if boxes is None else Label(bool(boxes), boxes=tuple(boxes))
            yield Sample(k, p.stem, img, "visible", label)
            k += 1


def yolo_yaml_clips(folder: Path, dataset: str, name: str) -> list[Clip]:
    names = read_yaml_names(folder / "data.yaml")
    clips: list[Clip] = []
    for t in TARGETS:
        ids = {k for k, n in names.items() if n == t}
        if ids:
            clips.append(YoloYamlClip(folder, dataset, f"{name}/{t}", t, ids))
    return clips
