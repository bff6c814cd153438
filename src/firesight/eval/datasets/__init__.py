"""Readers for labelled fire/smoke data in the common layouts, detected from the folder.

A **dataset** is a folder; it holds one or more **clips** (a video's frames, or a set of still
images scored together). :func:`open_dataset` walks the folder, recognises each layout below and
returns the clips; a folder of such folders is searched recursively.

=====================  ===========================================================  ==========
layout                 folder holds                                                 scored by
=====================  ===========================================================  ==========
``frame-masks``        ``frames/0001.jpg …`` + ``masks/0001.png …`` (one video)     pixels
``image-masks``        ``images/*.jpg`` + ``masks/*.png`` (same stems; stills)       pixels
``yolo-boxes``         ``images/*`` + ``labels/*.txt`` (``cls xc yc w h``), optional boxes
                       ``raw16/*.tiff``; class 1 = fire, 0 = hot non-fire object
                       (``classes.txt`` with one name a line overrides). Images named
                       ``<camera>_<frame>`` are one video per camera (:func:`yolo_clips`)
``furg-xml``           ``<video>.mp4`` + OpenCV-FileStorage XML boxes (FURG)          boxes
``via-polygons``       images + VIA JSON (``via_region_data.json`` / VIA project)   boxes+pixels
``class-folders``      ``<class>/`` folders (``fire``/``nofire``, ``fire``/``normal``) image
``thermal-triplets``   ``<id>/rgb.jpg`` + ``thermal.jpg`` + ``temperature_c.tiff`` and  pixels
                       optional ``thermal_mask.png`` (mask in the *thermal* plane)   (thermal)
=====================  ===========================================================  ==========

One module per layout (:mod:`.masks`, :mod:`.yolo`, :mod:`.furg`, :mod:`.via`,
:mod:`.class_folders`, :mod:`.triplets`) subclasses :class:`~.base.Clip` (:mod:`.base`: the
records, the shared scan/read boilerplate, the file readers); this package module recognises the
layouts (:func:`detect_layout`) and builds the clips (:data:`LAYOUTS`, :func:`open_dataset`).
A new layout is a module with a :class:`Clip` subclass, one entry in :data:`LAYOUTS` and one
test in :func:`detect_layout`.

Masks: any image file, fire/smoke = value > 127. Problems — a mask without an image, a size
mismatch, an unreadable file, a malformed label line — become :class:`Issue` records naming the
file; the item is skipped or left unscored, and reading goes on.

**Thermal hook.** :meth:`Clip.samples` takes a *plane*: ``"visible"`` yields the colour image as
``Frame.image`` (and the thermal array, when the layout has one, as ``Frame.ir``);
``"thermal"`` yields a rendering of the thermal image as ``Frame.image`` and the raw thermal
array (°C float32, uint16 counts or 8-bit grey) as ``Frame.ir``. Labels say which plane they are
drawn in, so pixel and box scoring happen only in the plane of the labels.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ...errors import InputError
from ...io.sources import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS
from .base import (
    NEGATIVE_CLASSES,
    POSITIVE_CLASSES,
    BoxT,
    Clip,
    Issue,
    Label,
    Plane,
    Sample,
    grey_to_rgb,
    minmax_u8,
    natural_key,
    read_mask,
    read_mask_any_channel,
    read_raw,
)
from .class_folders import ClassFolderClip, is_class_folder
from .class_masks import class_mask_clips, is_class_masks
from .furg import FurgClip, furg_clips, is_furg_xml
from .masks import FrameMaskClip, ImageMaskClip
from .triplets import TripletClip, is_triplet, triplet_clips
from .via import ViaClip, find_via_json
from .yolo import YoloBox, YoloClip, YoloSequenceClip, parse_yolo, read_yolo, yolo_clips
from .yolo_yaml import is_yolo_yaml, yolo_yaml_clips

__all__ = [
    "Plane",
    "BoxT",
    "Issue",
    "Label",
    "Sample",
    "Clip",
    "FrameMaskClip",
    "ImageMaskClip",
    "YoloClip",
    "YoloSequenceClip",
    "YoloBox",
    "parse_yolo",
    "read_yolo",
    "yolo_clips",
    "FurgClip",
    "ViaClip",
    "ClassFolderClip",
    "TripletClip",
    "Dataset",
    "LAYOUTS",
    "POSITIVE_CLASSES",
    "NEGATIVE_CLASSES",
    "open_dataset",
    "detect_layout",
    "infer_target",
    "read_mask",
    "read_mask_any_channel",
    "read_raw",
    "minmax_u8",
    "grey_to_rgb",
]

LAYOUTS: dict[str, type[Clip]] = {c.layout: c for c in (
    FrameMaskClip, ImageMaskClip, YoloClip, FurgClip, ViaClip, ClassFolderClip, TripletClip)}
"""Layout name → reader class."""


# -------------------------------------------------------------------------------------- datasets


@dataclass
class Dataset:
    """What :func:`open_dataset` found: the clips, the scan issues, and folders it skipped."""

    root: Path
    clips: list[Clip] = field(default_factory=list)
    skipped: list[Issue] = field(default_factory=list)

    @property
    def issues(self) -> list[Issue]:
        """Scan issues of every clip plus skipped folders, file by file."""
        out = list(self.skipped)
        for c in self.clips:
            out.extend(c.issues)
        return out

    def datasets(self) -> list[str]:
        return sorted({c.dataset for c in self.clips})


def detect_layout(folder: Path) -> str | None:
    """The layout name of ``folder`` itself, or None (then its sub-folders are searched)."""
    f = Path(folder)
    if (f / "correspondences.json").is_file():
        return None  # a registration pair (visible/thermal point correspondences), not labels
    if is_class_masks(f):
        return "class-masks"
    if is_yolo_yaml(f):
        return "yolo-yaml"
    if (f / "frames").is_dir() and (f / "masks").is_dir():
        return "frame-masks"
    if (f / "images").is_dir() and (f / "masks").is_dir():
        return "image-masks"
    if (f / "images").is_dir() and (f / "labels").is_dir():
        return "yolo-boxes"
    files = [p for p in f.iterdir() if p.is_file()]
    if any(p.suffix.lower() == ".xml" and is_furg_xml(p) for p in files) and \
            any(p.suffix.lower() in VIDEO_EXTENSIONS for p in files):
        return "furg-xml"
    if any(p.suffix.lower() == ".json" for p in files) and \
            any(p.suffix.lower() in IMAGE_EXTENSIONS for p in files) and find_via_json(f):
        return "via-polygons"
    if is_triplet(f) or any(is_triplet(p) for p in f.iterdir() if p.is_dir()):
        return "thermal-triplets"
    if is_class_folder(f):
        return "class-folders"
    return None


def infer_target(parts: list[str]) -> str:
    """``"smoke"`` when a folder name on the path mentions smoke, else ``"fire"``."""
    return "smoke" if any("smoke" in p.lower() for p in parts) else "fire"


def _class_folder_clips(folder: Path, dataset: str, name: str, target: str) -> list[Clip]:
    pos = [p.name.lower() for p in folder.iterdir()
           if p.is_dir() and p.name.lower() in POSITIVE_CLASSES]
    return [ClassFolderClip(folder, dataset, name, "smoke" if "smoke" in pos else target)]


_CLIP_MAKERS: dict[str, Callable[[Path, str, str, str], list[Clip]]] = {
    "furg-xml": furg_clips,
    "thermal-triplets": triplet_clips,
    "class-folders": _class_folder_clips,
    "class-masks": lambda folder, dataset, name, _target: class_mask_clips(folder, dataset, name),
    "yolo-yaml": lambda folder, dataset, name, _target: yolo_yaml_clips(folder, dataset, name),
}
"""Layouts whose folder is not simply one clip of :data:`LAYOUTS` (``yolo-boxes``: see
:func:`_make_clips`)."""


def _make_clips(folder: Path, layout: str, dataset: str, name: str, target: str,
                sequences: bool = True) -> list[Clip]:
    if layout == "yolo-boxes":
        return yolo_clips(folder, dataset, name, target, sequences)
    if layout in _CLIP_MAKERS:
        return _CLIP_MAKERS[layout](folder, dataset, name, target)
    return [LAYOUTS[layout](folder, dataset, name, target)]


def open_dataset(path: str | Path, target: str | None = None, max_depth: int = 6,
                 sequences: bool = True) -> Dataset:
    """Find every labelled clip under ``path`` (the folder itself, or a folder of folders).

    Clip names are the path relative to the dataset folder; the dataset name is the first
    component below ``path`` (or ``path``'s own name when it is a single dataset). Folders with
    images or videos but no recognised labels are listed in :attr:`Dataset.skipped`.
    ``target`` forces ``"fire"`` or ``"smoke"`` (else guessed from folder names).
    ``sequences=False`` reads every ``yolo-boxes`` folder as independent stills, even when its
    images are named like camera frame sequences (:func:`yolo_clips`).
    """
    root = Path(path)
    if not root.is_dir():
        raise InputError(str(root), "dataset must be a folder")
    ds = Dataset(root)
    found: list[tuple[Path, str]] = []

    def walk(folder: Path, depth: int) -> None:
        if depth > 0 and "synthetic" in folder.name.lower():
            ds.skipped.append(Issue(str(folder), "synthetic data: training material, never a "
                                    "measure of real accuracy (not evaluated; give this folder "
                                    "as the dataset to score it anyway)"))
            return
        layout = detect_layout(folder)
        if layout is not None:
            found.append((folder, layout))
            return
        subs = sorted((p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")),
                      key=natural_key)
        media = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in
                 IMAGE_EXTENSIONS | VIDEO_EXTENSIONS]
        if (folder / "correspondences.json").is_file():
            ds.skipped.append(Issue(str(folder), "registration pair (correspondences.json), "
                                    "not a detection dataset (not evaluated)"))
        elif media:
            ds.skipped.append(Issue(str(folder), f"{len(media)} image/video files but no labels "
                                    "in a known layout (not evaluated)"))
        if depth >= max_depth:
            return
        for s in subs:
            walk(s, depth + 1)

    walk(root, 0)
    # root is a collection of datasets when its clips lie under several of its sub-folders and
    # some clip lies two or more levels below it (data/<dataset>/<clip>)
    tops = {f.relative_to(root).parts[0] for f, _ in found if f != root}
    collection = len(tops) > 1 and any(len(f.relative_to(root).parts) >= 2 for f, _ in found)
    for folder, layout in found:
        rel = folder.relative_to(root).parts
        if not rel:
            dataset, name = root.name, root.name
        elif len(rel) == 1:
            dataset, name = (rel[0] if collection else root.name), rel[0]
        elif collection:
            dataset, name = rel[0], "/".join(rel[1:])
        else:
            dataset, name = root.name, "/".join(rel)
        tgt = target or infer_target([*root.resolve().parts[-2:], *rel])
        ds.clips.extend(_make_clips(folder, layout, dataset, name, tgt, sequences))
    ds.clips.sort(key=lambda c: (c.dataset, [natural_key(Path(q)) for q in c.name.split("/")]))
    return ds
