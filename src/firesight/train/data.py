"""Training items from every labelled visible-light layout, as per-class target maps.

Each item is one image (stored downscaled, long side ≤ ``max_side``) with one ``uint8`` target
map per class (fire, smoke) at the stored size:

==========  ==============================================================================
value       meaning
==========  ==============================================================================
``0``       background: this class is absent here (pixel loss, and image-level negative)
``1``       this class is here (pixel loss)
``2``       weak positive: the class is somewhere in this region (inside a box, a coarse
            polygon, or a whole ``fire`` image): no pixel loss, but the *pooled* image score
            over the region must be high (multiple-instance loss)
``255``     unknown (no loss)
==========  ==============================================================================

Layouts (the same the evaluation harness reads, docs/evaluation.md):

- ``frame-masks`` / ``image-masks`` (binary masks; the class from the folder names, ``smoke`` on
  the path → smoke): class = 1/0, the other class unknown. Video frames are subsampled
  (``frame_step``): consecutive frames are nearly identical.
- class-valued masks (``classes.json`` next to ``masks/``, e.g. fire 127, smoke 254): both
  classes pixel-labelled.
- YOLO (``images/`` + ``labels/`` with ``data.yaml`` or ``classes.txt`` naming ``fire``/
  ``smoke``): inside a box = weak positive of its class, outside every box = background; boxes of
  other classes (``default``, people, vehicles) are dropped.
- FURG XML video boxes: fire weak positive in boxes, background outside; smoke unknown.
- VIA polygons (coarse outlines): weak positive inside, background outside.
- class folders: a positive folder (``fire``/``smoke``) = weak positive over the whole image
  for that class; a negative folder (``nofire``, ``normal``) = background for **both** classes
  (the colour look-alike hard negatives: sunsets, autumn leaves, lamps).

Bad input is reported and skipped, nothing else is lost: an unreadable image, an empty label
file (an item with no usable label), a box outside the image (that box), a malformed line (that
line) each become an :class:`~firesight.eval.datasets.Issue`.
"""

from __future__ import annotations

import fnmatch
import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..errors import FiresightError
from ..eval.datasets.base import NEGATIVE_CLASSES, POSITIVE_CLASSES, Issue
from ..eval.datasets.base import natural_key as _natural_key
from ..eval.datasets.furg import is_furg_xml as _is_furg_xml
from ..eval.datasets.via import find_via_json as _find_via_json
from ..eval.datasets.via import region_polygon as _region_polygon
from ..eval.datasets.via import via_entries as _via_entries
from ..eval.datasets.yolo import parse_yolo_line
from ..eval.datasets.yolo_yaml import read_class_names
from ..io.sources import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS, read_image

__all__ = ["TrainItem", "SourceData", "load_sources", "find_sources", "read_class_names",
           "event_of", "split_by_event",
           "NEG", "POS", "WEAK", "IGNORE"]

NEG, POS, WEAK, IGNORE = 0, 1, 2, 255
CLASS_INDEX = {"fire": 0, "smoke": 1}


@dataclass(frozen=True, eq=False)
class TrainItem:
    """One stored training image: ``image`` uint8 H×W×3 RGB, ``target`` uint8 2×H×W."""

    image: np.ndarray
    target: np.ndarray
    name: str


@dataclass
class SourceData:
    """All items of one source (a clip, a dataset folder): never split between train and val."""

    name: str
    layout: str
    root: Path
    items: list[TrainItem] = field(default_factory=list)
    issues: list[Issue] = field(default_factory=list)
    synthetic: bool = False

    def counts(self) -> dict[str, int]:
        """Items with pixel / weak / negative labels per class (for the model card)."""
        out: dict[str, int] = {"items": len(self.items)}
        for cls, k in CLASS_INDEX.items():
            t = [it.target[k] for it in self.items]
            out[f"{cls}_pixel"] = sum(bool((m == POS).any()) for m in t)
            out[f"{cls}_weak"] = sum(bool((m == WEAK).any()) for m in t)
            out[f"{cls}_negative"] = sum(bool((m == NEG).all()) for m in t)
        return out


def _files(folder: Path, exts: Iterable[str]) -> dict[str, Path]:
    if not folder.is_dir():
        return {}
    e = set(exts)
    return {p.stem: p for p in sorted(folder.iterdir(), key=_natural_key)
            if p.is_file() and p.suffix.lower() in e}


def _store(img: np.ndarray, maps: list[np.ndarray], max_side: int
           ) -> tuple[np.ndarray, np.ndarray]:
    """Downscale image (area) and target maps (nearest, positives kept by max-pooling)."""
    h, w = img.shape[:2]
    s = min(1.0, max_side / max(h, w))
    target = np.stack(maps).astype(np.uint8)
    if s >= 1.0:
        return np.ascontiguousarray(img), target
    size = (max(1, round(w * s)), max(1, round(h * s)))
    small = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    out = []
    for m in target:
        t = cv2.resize(m, size, interpolation=cv2.INTER_NEAREST)
        # a thin or small positive must survive the downscale: dilate-then-nearest for POS
        pos = cv2.resize((m == POS).astype(np.uint8), size, interpolation=cv2.INTER_AREA) > 0
        t[pos] = POS
        out.append(t)
    return small, np.stack(out)


def _binary_target(parts: Iterable[str]) -> str:
    return "smoke" if any("smoke" in p.lower() for p in parts) else "fire"


class _Reader:
    def __init__(self, src: SourceData, max_side: int):
        self.src = src
        self.max_side = max_side

    def issue(self, path: Path | str, problem: str) -> None:
        self.src.issues.append(Issue(str(path), problem))

    def image(self, p: Path) -> np.ndarray | None:
        try:
            return read_image(p)
        except FiresightError as exc:
            self.issue(p, f"unreadable image ({exc}); skipped")
            return None

    def add(self, img: np.ndarray, fire: np.ndarray, smoke: np.ndarray, name: str) -> None:
        im, t = _store(img, [fire, smoke], self.max_side)
        self.src.items.append(TrainItem(im, t, name))


def _read_masks(r: _Reader, image_dir: str, step: int, classes: dict[str, int] | None,
                parts: list[str]) -> None:
    root = r.src.root
    imgs = _files(root / image_dir, IMAGE_EXTENSIONS)
    masks = _files(root / "masks", IMAGE_EXTENSIONS)
    target = _binary_target(parts)
    for k, (stem, p) in enumerate(sorted(imgs.items(), key=lambda kv: _natural_key(kv[1]))):
        if k % step:
            continue
        m = masks.get(stem)
        if m is None:
            r.issue(p, "image without a mask; skipped")
            continue
        img = r.image(p)
        if img is None:
            continue
        data = np.fromfile(str(m), np.uint8) if m.is_file() else np.zeros(0, np.uint8)
        mask = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE) if data.size else None
        if mask is None:
            r.issue(m, "unreadable mask; skipped")
            continue
        if mask.shape != img.shape[:2]:
            r.issue(m, f"mask size {mask.shape[1]}x{mask.shape[0]} differs from image "
                    f"{img.shape[1]}x{img.shape[0]}; skipped")
            continue
        unknown = np.full(mask.shape, IGNORE, np.uint8)
        if classes is not None:
            maps = []
            for cls in ("fire", "smoke"):
                v = classes.get(cls)
                maps.append(unknown if v is None else
                            np.where(np.abs(mask.astype(int) - v) <= 1, POS, NEG).astype(np.uint8))
            r.add(img, maps[0], maps[1], stem)
        else:
            t = np.where(mask > 127, POS, NEG).astype(np.uint8)
            r.add(img, *((t, unknown) if target == "fire" else (unknown, t)), stem)


def _box_maps(shape: tuple[int, int], boxes: dict[str, list[tuple[float, float, float, float]]]
              ) -> list[np.ndarray]:
    maps = []
    for cls in ("fire", "smoke"):
        t = np.zeros(shape, np.uint8)
        for x, y, w, h in boxes.get(cls, []):
            x0, y0 = max(0, int(np.floor(x))), max(0, int(np.floor(y)))
            x1, y1 = min(shape[1], int(np.ceil(x + w))), min(shape[0], int(np.ceil(y + h)))
            t[y0:y1, x0:x1] = WEAK
        maps.append(t)
    return maps


def _read_yolo(r: _Reader, names: dict[int, str] | None) -> None:
    root = r.src.root
    names = names or {1: "fire"}  # FLAME-T convention (thermal; not used for visible training)
    cls_of = {k: n for k, n in names.items() if n in CLASS_INDEX}
    imgs = _files(root / "images", IMAGE_EXTENSIONS)
    labels = _files(root / "labels", {".txt"})
    for stem, p in imgs.items():
        lab = labels.get(stem)
        if lab is None:
            r.issue(p, "image without a label file; skipped")
            continue
        try:
            text = lab.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            r.issue(lab, f"unreadable label file ({exc}); skipped")
            continue
        if not text.strip():
            r.issue(lab, "empty label file (no boxes, no statement that the image is empty); "
                    "skipped")
            continue
        img = r.image(p)
        if img is None:
            continue
        h, w = img.shape[:2]
        boxes: dict[str, list[tuple[float, float, float, float]]] = {}
        for ln, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            try:
                box = parse_yolo_line(line, normalised=False)
            except ValueError as exc:
                r.issue(f"{lab}:{ln}", f"malformed YOLO line ({exc}); line skipped")
                continue
            px = box.clipped(w, h)
            if px is None:
                r.issue(f"{lab}:{ln}", "box outside the image; box skipped")
                continue
            if box.cls in cls_of:
                boxes.setdefault(cls_of[box.cls], []).append(px)
        fire, smoke = _box_maps((h, w), boxes)
        r.add(img, fire, smoke, stem)


def _read_furg(r: _Reader, step: int) -> None:
    from ..eval.datasets import FurgClip

    root = r.src.root
    xmls = sorted(p for p in root.glob("*.xml") if _is_furg_xml(p))
    videos = sorted(p for p in root.iterdir() if p.suffix.lower() in VIDEO_EXTENSIONS)
    for x in xmls:
        v = next((q for q in videos if q.stem == x.stem), videos[0] if len(videos) == 1 else None)
        clip = FurgClip(root, r.src.name, x.stem, "fire", v, x)
        r.src.issues.extend(clip.issues)
        for s in clip.samples("visible"):
            if s.index % step or s.label is None:
                continue
            h, w = s.image.shape[:2]
            fire, _ = _box_maps((h, w), {"fire": list(s.label.boxes or ())})
            r.add(s.image, fire, np.full((h, w), IGNORE, np.uint8), f"{x.stem}-{s.name}")
        r.src.issues.extend(clip.read_issues)


def _read_via(r: _Reader, parts: list[str]) -> None:
    root = r.src.root
    jp = _find_via_json(root)
    if jp is None:
        r.issue(root, "no VIA JSON")
        return
    recs = _via_entries(json.loads(jp.read_text(encoding="utf-8"))) or []
    imgs = {p.name: p for p in _files(root, IMAGE_EXTENSIONS).values()}
    target = _binary_target(parts)
    for rec in recs:
        p = imgs.get(str(rec["filename"]))
        if p is None:
            r.issue(f"{jp}#{rec['filename']}", "labelled image not found; skipped")
            continue
        regions = rec["regions"]
        regions = list(regions.values()) if isinstance(regions, dict) else list(regions)
        img = r.image(p)
        if img is None:
            continue
        h, w = img.shape[:2]
        t = np.zeros((h, w), np.uint8)
        for j, reg in enumerate(regions):
            try:
                poly = _region_polygon(reg["shape_attributes"])
            except (KeyError, ValueError, TypeError) as exc:
                r.issue(f"{jp}#{p.name}/region-{j}", f"malformed region ({exc}); skipped")
                continue
            cv2.fillPoly(t, [np.round(poly).astype(np.int32)], WEAK)
        unknown = np.full((h, w), IGNORE, np.uint8)
        r.add(img, *((t, unknown) if target == "fire" else (unknown, t)), p.stem)


def _read_class_folders(r: _Reader) -> None:
    root = r.src.root
    for sub in sorted(p for p in root.iterdir() if p.is_dir()):
        cls = sub.name.lower()
        if cls in POSITIVE_CLASSES:
            kind = "smoke" if cls == "smoke" else "fire"
        elif cls in NEGATIVE_CLASSES:
            kind = None
        else:
            r.issue(sub, "folder name is not a known class; ignored")
            continue
        for p in sorted(sub.iterdir(), key=_natural_key):
            if not p.is_file() or p.suffix.lower() not in IMAGE_EXTENSIONS:
                continue
            img = r.image(p)
            if img is None:
                continue
            shape = img.shape[:2]
            if kind is None:
                maps = [np.zeros(shape, np.uint8), np.zeros(shape, np.uint8)]
            else:
                maps = [np.full(shape, IGNORE, np.uint8), np.full(shape, IGNORE, np.uint8)]
                maps[CLASS_INDEX[kind]][:] = WEAK
            r.add(img, maps[0], maps[1], f"{sub.name}/{p.stem}")


def _layout(folder: Path) -> str | None:
    from ..eval.datasets import detect_layout

    lay = detect_layout(folder)
    if lay == "thermal-triplets":
        return None  # visible/thermal pairs whose masks are in the thermal plane
    return lay


def find_sources(root: Path, max_depth: int = 5) -> list[tuple[Path, str]]:
    """Every labelled visible-light source folder below ``root`` with its layout (sorted)."""
    found: list[tuple[Path, str]] = []

    def walk(f: Path, depth: int) -> None:
        lay = _layout(f)
        if lay is not None:
            found.append((f, lay))
            return
        if depth >= max_depth:
            return
        for s in sorted((p for p in f.iterdir() if p.is_dir() and not p.name.startswith(".")),
                        key=_natural_key):
            walk(s, depth + 1)

    walk(Path(root), 0)
    return found


def _is_thermal(folder: Path, layout: str) -> bool:
    """YOLO folders without visible fire/smoke class names are thermal (FLAME-T) sets."""
    if layout == "yolo-yaml":
        return False
    if layout != "yolo-boxes":
        return False
    names = read_class_names(folder)
    return not names or not (set(names.values()) & set(CLASS_INDEX))


def event_of(stem: str) -> str:
    """The recording event of an image named like the HPWREN/FigLib stills,
    ``<date>_<fire>_<camera>__<timestamp>_<offset>`` → ``<date>_<fire>`` (one fire seen by one
    or more cameras); a name without that form is its own event."""
    head, sep, _ = stem.partition("__")
    if not sep or "_" not in head:
        return stem
    return head.rsplit("_", 1)[0]


def event_parts(stems: Iterable[str]) -> dict[str, int]:
    """Part (1 or 2) of each image stem: the recording events (:func:`event_of`) in name order
    go alternately to part 1 and part 2, so one fire and its camera views share a part."""
    stems = list(stems)
    events = sorted({event_of(s) for s in stems})
    part = {e: 1 + k % 2 for k, e in enumerate(events)}
    return {s: part[event_of(s)] for s in stems}


def split_by_event(src: SourceData) -> list[SourceData]:
    """Split one source into two parts by recording event (:func:`event_parts`), named
    ``<name>:events-1`` and ``<name>:events-2``, so one fire (and the camera views of it) is
    never on both sides. The source's issues go with part 1."""
    part = event_parts(it.name for it in src.items)
    out = []
    for j in (1, 2):
        s = SourceData(f"{src.name}:events-{j}", src.layout, src.root,
                       [it for it in src.items if part[it.name] == j],
                       list(src.issues) if j == 1 else [], src.synthetic)
        out.append(s)
    return out


def _selected(name: str, include: list[str] | None, exclude: list[str] | None) -> bool:
    if include and not any(fnmatch.fnmatch(name, p) for p in include):
        return False
    return not (exclude and any(fnmatch.fnmatch(name, p) for p in exclude))


def load_sources(root: Path, include: list[str] | None = None, exclude: list[str] | None = None,
                 max_side: int = 384, frame_step: int = 2,
                 synthetic: list[str] | None = None,
                 split_events: list[str] | None = None) -> Iterator[SourceData]:
    """Read the sources below ``root`` (names = paths relative to it, ``/``-separated).

    ``include``/``exclude`` are fnmatch patterns on the names; ``synthetic`` patterns mark
    pre-training-only sources. Thermal YOLO folders and thermal triplets are not read. A source
    matching a ``split_events`` pattern is yielded as its two event parts
    (:func:`split_by_event`, named ``<name>:events-1`` / ``-2``), and ``include``/``exclude``
    then select among the parts.
    """
    root = Path(root)
    for folder, layout in find_sources(root):
        name = folder.relative_to(root).as_posix() if folder != root else folder.name
        split = any(fnmatch.fnmatch(name, p) for p in split_events or [])
        names = [f"{name}:events-{j}" for j in (1, 2)] if split else [name]
        if not any(_selected(n, include, exclude) for n in names):
            continue
        if _is_thermal(folder, layout):
            continue
        src = _read_source(root, folder, layout, name, max_side, frame_step, synthetic)
        if src is None:
            continue
        for part in (split_by_event(src) if split else [src]):
            if _selected(part.name, include, exclude):
                yield part


def _read_source(root: Path, folder: Path, layout: str, name: str, max_side: int,
                 frame_step: int, synthetic: list[str] | None) -> SourceData | None:
    """Every item of one source folder (``None`` for a layout that carries no visible labels)."""
    parts = [*root.resolve().parts[-1:], *name.split("/")]
    src = SourceData(name, layout, folder,
                     synthetic=any(fnmatch.fnmatch(name, p) for p in synthetic or []))
    r = _Reader(src, max_side)
    if layout == "class-masks":
        try:
            classes = {str(k).lower(): int(v) for k, v in
                       json.loads((folder / "classes.json").read_text()).items()}
        except (OSError, ValueError, TypeError) as exc:
            r.issue(folder / "classes.json", f"unreadable class map ({exc}); source skipped")
            return src
        _read_masks(r, "images", 1, classes, parts)
    elif layout == "frame-masks":
        _read_masks(r, "frames", frame_step, None, parts)
    elif layout == "image-masks":
        _read_masks(r, "images", 1, None, parts)
    elif layout in ("yolo-boxes", "yolo-yaml"):
        _read_yolo(r, read_class_names(folder))
    elif layout == "furg-xml":
        _read_furg(r, frame_step * 3)
    elif layout == "via-polygons":
        _read_via(r, parts)
    elif layout == "class-folders":
        _read_class_folders(r)
    else:
        return None
    return src
