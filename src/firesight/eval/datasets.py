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

import json
import logging
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal

import cv2
import numpy as np

from ..errors import FiresightError, InputError
from ..io.sources import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS, list_frames, read_image

__all__ = [
    "Plane",
    "Issue",
    "Label",
    "Sample",
    "Clip",
    "FrameMaskClip",
    "ImageMaskClip",
    "YoloClip",
    "YoloSequenceClip",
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
    "read_raw",
    "grey_to_rgb",
]

log = logging.getLogger(__name__)

Plane = Literal["visible", "thermal"]
BoxT = tuple[float, float, float, float]

POSITIVE_CLASSES = frozenset({"fire", "fires", "flame", "flames", "wildfire", "smoke",
                              "positive", "pos", "yes", "1"})
"""Class-folder names meaning "the target is present" (case-insensitive)."""
NEGATIVE_CLASSES = frozenset({"nofire", "no_fire", "no-fire", "non_fire", "non-fire", "notfire",
                              "not_fire", "normal", "negative", "neg", "no", "0", "background",
                              "nosmoke", "no_smoke", "no-smoke", "non_smoke", "neutral", "none"})
"""Class-folder names meaning "the target is absent"."""


@dataclass(frozen=True)
class Issue:
    """One problem found in a dataset: the file (or folder) and what is wrong with it."""

    path: str
    problem: str

    def __str__(self) -> str:
        return f"{self.path}: {self.problem}"

    def to_json(self) -> dict[str, str]:
        return {"path": self.path, "problem": self.problem}


@dataclass(frozen=True, eq=False)
class Label:
    """The ground truth of one item.

    Attributes
    ----------
    fire:
        Item-level truth: the target (fire, or smoke for smoke sets) is present.
    mask:
        ``bool`` H×W target mask in ``plane`` (None when the layout has no pixel labels).
    boxes:
        Target boxes ``(x, y, w, h)`` in ``plane`` (None when the layout has no box labels).
    distractors:
        Labelled non-target objects (YOLO class 0 "hot non-fire"), for false-alarm counts.
    plane:
        Which image the geometry refers to.
    """

    fire: bool
    mask: np.ndarray | None = None
    boxes: tuple[BoxT, ...] | None = None
    distractors: tuple[BoxT, ...] = ()
    plane: Plane = "visible"


@dataclass(frozen=True, eq=False)
class Sample:
    """One item of a clip ready for a detector: image and optional IR in one plane, its label.

    ``label`` is None for an unlabelled item (processed, so videos keep their timing, but not
    scored).
    """

    index: int
    name: str
    image: np.ndarray
    plane: Plane
    label: Label | None
    t: float = 0.0
    ir: np.ndarray | None = None


def _read_any(path: Path, flags: int) -> np.ndarray:
    data = np.fromfile(str(path), dtype=np.uint8) if path.is_file() else np.zeros(0, np.uint8)
    img = cv2.imdecode(data, flags) if data.size else None
    if img is None:
        raise InputError(str(path), "not a readable image")
    return img


def read_mask(path: Path) -> np.ndarray:
    """A label mask file as ``bool`` H×W: True where the (grey) value is > 127."""
    img = _read_any(path, cv2.IMREAD_GRAYSCALE)
    return img > 127


def read_raw(path: Path) -> np.ndarray:
    """A single-channel image file with its own dtype (uint16 TIFF, float32 °C TIFF, uint8)."""
    img = _read_any(path, cv2.IMREAD_UNCHANGED)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.shape[2] == 3 else img[..., 0]
    return img


def grey_to_rgb(img: np.ndarray) -> np.ndarray:
    """A displayable uint8 RGB image of a single-channel array (min–max scaled unless uint8)."""
    a = np.asarray(img)
    if a.dtype != np.uint8:
        f = np.nan_to_num(a.astype(np.float32))
        lo, hi = float(f.min()), float(f.max())
        a = np.zeros(f.shape, np.uint8) if hi <= lo else \
            ((f - lo) * (255.0 / (hi - lo))).astype(np.uint8)
    return np.repeat(a[..., None], 3, axis=2)


def _natural_key(p: Path) -> list[object]:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", p.name)]


def _images(folder: Path) -> list[Path]:
    return list_frames(folder) if folder.is_dir() else []


def _files_by_stem(folder: Path, exts: frozenset[str] | set[str]) -> dict[str, Path]:
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.iterdir(), key=_natural_key)
            if p.is_file() and p.suffix.lower() in exts}


# ----------------------------------------------------------------------------------------- clips


class Clip:
    """A sequence of labelled items evaluated together (base class of every layout).

    Subclasses fill :attr:`issues` while scanning (in ``__init__``) and implement
    :meth:`_iter` to read items; read-time problems are appended to :attr:`read_issues` and the
    item is skipped (or yielded unlabelled), never raised.
    """

    layout: ClassVar[str] = ""
    #: Label type that decides the scoring: "pixel", "box" or "image".
    scoring: ClassVar[str] = "image"
    #: Frames of one video (the detector keeps state) vs independent stills (reset per item).
    sequential: ClassVar[bool] = False
    #: Planes the layout can provide.
    planes: ClassVar[tuple[Plane, ...]] = ("visible",)

    def __init__(self, root: Path, dataset: str, name: str, target: str = "fire"):
        self.root = Path(root)
        self.dataset = dataset
        self.name = name
        self.target = target
        self.fps = 25.0
        self.issues: list[Issue] = []
        self.read_issues: list[Issue] = []

    def __len__(self) -> int:  # pragma: no cover - every layout overrides
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.dataset}/{self.name}, {len(self)} items)"

    @property
    def key(self) -> str:
        """``dataset/clip``, unique within a run."""
        return f"{self.dataset}/{self.name}"

    def _issue(self, path: Path | str, problem: str, read: bool = False) -> None:
        (self.read_issues if read else self.issues).append(Issue(str(path), problem))

    def samples(self, plane: Plane = "visible") -> Iterator[Sample]:
        """The clip's items in order, as images of ``plane`` (see module doc, thermal hook)."""
        if plane not in self.planes:
            raise InputError(f"clip {self.key}", f"has no {plane} images (has {self.planes})")
        self.read_issues = []
        yield from self._iter(plane)

    def _iter(self, plane: Plane) -> Iterator[Sample]:  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> dict[str, object]:
        return {"dataset": self.dataset, "clip": self.name, "layout": self.layout,
                "scoring": self.scoring, "sequential": self.sequential, "items": len(self),
                "target": self.target, "root": str(self.root)}


class _PairedClip(Clip):
    """Shared logic of ``frames|images`` + ``masks`` folders paired by file stem."""

    image_dir = "images"

    def __init__(self, root: Path, dataset: str, name: str, target: str = "fire"):
        super().__init__(root, dataset, name, target)
        imgs = _files_by_stem(self.root / self.image_dir, IMAGE_EXTENSIONS)
        masks = _files_by_stem(self.root / "masks", IMAGE_EXTENSIONS)
        for stem, m in masks.items():
            if stem not in imgs:
                self._issue(m, f"mask without an image in {self.image_dir}/ (ignored)")
        self.entries: list[tuple[Path, Path | None]] = []
        for stem, p in sorted(imgs.items(), key=lambda kv: _natural_key(kv[1])):
            m = masks.get(stem)
            if m is None:
                self._issue(p, "image without a mask in masks/ "
                            + ("(processed, not scored)" if self.sequential else "(skipped)"))
                if not self.sequential:
                    continue
            self.entries.append((p, m))
        if not self.entries:
            self._issue(self.root, f"no {self.image_dir}/masks pairs")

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


class YoloClip(Clip):
    """``images/*`` + ``labels/*.txt`` in YOLO format, optional ``raw16/*.tiff`` (thermal).

    Each label line is ``cls xc yc w h`` normalised to [0, 1]. The target class is the one named
    ``fire``/``smoke`` in ``classes.txt`` (or ``obj.names``) when present, else class 1 (the
    FLAME-T convention: 1 = fire, 0 = hot non-fire object); other classes are distractors.
    """

    layout = "yolo-boxes"
    scoring = "box"
    sequential = False
    planes = ("thermal",)

    def __init__(self, root: Path, dataset: str, name: str, target: str = "fire",
                 entries: list[tuple[Path, Path, Path | None]] | None = None,
                 target_class: int | None = None):
        super().__init__(root, dataset, name, target)
        self.entries: list[tuple[Path, Path, Path | None]] = []
        if entries is not None:  # one camera's part of a scanned folder (yolo_clips)
            self.target_class = 1 if target_class is None else target_class
            self.entries = list(entries)
            return
        self.target_class = 1
        for names_file in ("classes.txt", "obj.names"):
            f = self.root / names_file
            if f.is_file():
                names = [s.strip().lower() for s in f.read_text().splitlines() if s.strip()]
                if target in names:
                    self.target_class = names.index(target)
                else:
                    self._issue(f, f"no class named {target!r}; using class 1")
                break
        imgs = _files_by_stem(self.root / "images", IMAGE_EXTENSIONS)
        labels = _files_by_stem(self.root / "labels", {".txt"})
        raws = _files_by_stem(self.root / "raw16", {".tif", ".tiff"})
        for stem, lab in labels.items():
            if stem not in imgs:
                self._issue(lab, "label without an image in images/ (ignored)")
        for stem, p in sorted(imgs.items(), key=lambda kv: _natural_key(kv[1])):
            if stem not in labels:
                self._issue(p, "image without a label file in labels/ (skipped)")
                continue
            self.entries.append((p, labels[stem], raws.get(stem)))

    def __len__(self) -> int:
        return len(self.entries)

    def parse_label(self, path: Path, width: int, height: int
                    ) -> tuple[list[BoxT], list[BoxT]] | None:
        """Target and distractor boxes in pixels; None (and an issue) for a malformed file."""
        target: list[BoxT] = []
        other: list[BoxT] = []
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            self._issue(path, f"unreadable label file ({exc}); item not scored", read=True)
            return None
        for ln, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            parts = line.split()
            try:
                if len(parts) != 5:
                    raise ValueError(f"expected 5 fields 'cls xc yc w h', got {len(parts)}")
                cls = int(parts[0])
                xc, yc, w, h = (float(v) for v in parts[1:])
                if not all(np.isfinite([xc, yc, w, h])):
                    raise ValueError("non-finite coordinate")
                if not (-1e-6 <= xc <= 1 + 1e-6 and -1e-6 <= yc <= 1 + 1e-6
                        and 0 < w <= 1 + 1e-6 and 0 < h <= 1 + 1e-6):
                    raise ValueError("coordinates not normalised to [0, 1]")
            except ValueError as exc:
                self._issue(f"{path}:{ln}", f"malformed YOLO line ({exc}); item not scored",
                            read=True)
                return None
            box = ((xc - w / 2) * width, (yc - h / 2) * height, w * width, h * height)
            (target if cls == self.target_class else other).append(box)
        return target, other

    def _iter(self, plane: Plane) -> Iterator[Sample]:
        k = 0
        for p, lab, raw in self.entries:
            try:
                grey = read_raw(p)
            except FiresightError as exc:
                self._issue(p, f"unreadable image ({exc}); skipped", read=True)
                continue
            if grey.dtype != np.uint8:
                grey = grey_to_rgb(grey)[..., 0]
            h, w = grey.shape[:2]
            ir: np.ndarray = grey
            if raw is not None:
                try:
                    r = read_raw(raw)
                    if r.shape[:2] == (h, w):
                        ir = r
                    else:
                        self._issue(raw, f"raw size {r.shape[1]}x{r.shape[0]} differs from image "
                                    f"{w}x{h}; using the 8-bit image", read=True)
                except FiresightError:
                    self._issue(raw, "unreadable raw thermal file; using the 8-bit image",
                                read=True)
            parsed = self.parse_label(lab, w, h)
            label = None
            if parsed is not None:
                tb, ob = parsed
                label = Label(bool(tb), boxes=tuple(tb), distractors=tuple(ob), plane="thermal")
            t = k / self.fps if self.sequential else 0.0
            yield Sample(k, p.stem, grey_to_rgb(grey), "thermal", label, t, ir)
            k += 1


class YoloSequenceClip(YoloClip):
    """One camera's frames of a ``yolo-boxes`` folder, run in frame order as a video.

    Made by :func:`yolo_clips` when the folder's images are camera frame sequences
    (:func:`firesight.io.sequences.camera_sequences`). ``raw16`` arrays are used only when every
    frame of the sequence has one, so consecutive frames always come from the same source.
    """

    sequential = True

    def __init__(self, root: Path, dataset: str, name: str, target: str,
                 entries: list[tuple[Path, Path, Path | None]], target_class: int,
                 camera: str):
        super().__init__(root, dataset, name, target, entries, target_class)
        self.camera = camera
        n_raw = sum(raw is not None for _, _, raw in self.entries)
        if 0 < n_raw < len(self.entries):
            self._issue(self.root / "raw16", f"raw thermal files for {n_raw} of "
                        f"{len(self.entries)} {camera or 'camera'} frames: the sequence uses the "
                        "8-bit images/ for every frame")
            self.entries = [(p, lab, None) for p, lab, _ in self.entries]

    def describe(self) -> dict[str, object]:
        return {**super().describe(), "camera": self.camera}


def yolo_clips(folder: Path, dataset: str, name: str, target: str = "fire",
               sequences: bool = True) -> list[Clip]:
    """The clips of one ``yolo-boxes`` folder: one :class:`YoloSequenceClip` per camera when
    the images are camera frame sequences (and ``sequences``), else one :class:`YoloClip` of
    independent stills. A single camera keeps the folder's name; several are named
    ``<folder>/<camera>``. Scan issues go to the clip of the camera their file belongs to."""
    from ..io.sequences import camera_frame, camera_sequences

    whole = YoloClip(folder, dataset, name, target)
    groups = camera_sequences(p for p, _, _ in whole.entries) if sequences else None
    if not groups:
        return [whole]
    by_image = {e[0]: e for e in whole.entries}
    clips: list[YoloSequenceClip] = []
    for cam, paths in groups.items():
        clip_name = name if len(groups) == 1 else f"{name}/{cam or 'frames'}"
        clips.append(YoloSequenceClip(folder, dataset, clip_name, target,
                                      [by_image[p] for p in paths], whole.target_class, cam))
    index = {c.camera: c for c in clips}
    for issue in whole.issues:
        cf = camera_frame(Path(issue.path.split(":")[0]).stem)
        owner = index.get(cf[0]) if cf else None
        (owner or clips[0]).issues.append(issue)
    return list(clips)


def _is_furg_xml(path: Path) -> bool:
    try:
        with path.open("rb") as f:
            head = f.read(400)
    except OSError:
        return False
    return b"<opencv_storage>" in head and (b"<frames>" in head or b"<fileName>" in head)


class FurgClip(Clip):
    """FURG fire dataset: a video plus its OpenCV-FileStorage XML of per-frame flame boxes.

    XML: ``<frames><_><frameNumber>k</frameNumber><annotations><_>x y w h</_>…`` (0-based frame
    numbers, top-left ``x y`` and size in pixels). Frames without an entry are unscored.
    """

    layout = "furg-xml"
    scoring = "box"
    sequential = True

    def __init__(self, root: Path, dataset: str, name: str, target: str = "fire",
                 video: Path | None = None, xml: Path | None = None):
        super().__init__(root, dataset, name, target)
        self.video = video
        self.xml = xml
        self.boxes: dict[int, list[BoxT]] = {}
        self.length = 0
        if xml is None or video is None:
            self._issue(root, "no video/XML pair")
            return
        try:
            tree = ET.parse(xml)
        except (ET.ParseError, OSError) as exc:
            self._issue(xml, f"not parsable XML ({exc})")
            return
        top = tree.getroot()
        frames = top.find("frames")
        if frames is None:
            self._issue(xml, "no <frames> element")
            return
        for n, entry in enumerate(frames, 1):
            try:
                k = int((entry.findtext("frameNumber") or "").strip())
                boxes: list[BoxT] = []
                ann = entry.find("annotations")
                for a in (ann if ann is not None else []):
                    vals = [float(v) for v in (a.text or "").split()]
                    if len(vals) != 4 or vals[2] <= 0 or vals[3] <= 0:
                        raise ValueError(f"bad box {a.text!r}")
                    boxes.append((vals[0], vals[1], vals[2], vals[3]))
            except ValueError as exc:
                self._issue(f"{xml}#frame-entry-{n}", f"malformed entry ({exc}); not scored")
                continue
            self.boxes[k] = boxes
        cap = cv2.VideoCapture(str(video))
        if cap.isOpened():
            self.fps = float(cap.get(cv2.CAP_PROP_FPS) or 25.0) or 25.0
            self.length = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        else:
            self._issue(video, "cannot open video")
        cap.release()
        for k in sorted(self.boxes):
            if k < 0 or (self.length and k >= self.length):
                self._issue(f"{xml}#frame-{k}", f"labelled frame {k} is not in the video "
                            f"({self.length} frames, 0–{self.length - 1}); ignored")

    def __len__(self) -> int:
        return self.length

    def _iter(self, plane: Plane) -> Iterator[Sample]:
        if self.video is None or not self.length:
            return
        cap = cv2.VideoCapture(str(self.video))
        try:
            for k in range(self.length):
                ok, bgr = cap.read()
                if not ok or bgr is None:
                    self._issue(self.video, f"frame {k} cannot be decoded; video ends there",
                                read=True)
                    break
                boxes = self.boxes.get(k)
                label = None if boxes is None else Label(bool(boxes), boxes=tuple(boxes))
                yield Sample(k, f"{k:06d}", cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), "visible",
                             label, k / self.fps)
        finally:
            cap.release()


def _via_entries(data: object) -> list[dict] | None:
    """The per-image records of a VIA 1.x/2.x export or project file (None if not VIA)."""
    if isinstance(data, dict) and "_via_img_metadata" in data:
        data = data["_via_img_metadata"]
    if not isinstance(data, dict) or not data:
        return None
    vals = list(data.values())
    if not all(isinstance(v, dict) and "filename" in v and "regions" in v for v in vals):
        return None
    return vals


def _find_via_json(folder: Path) -> Path | None:
    cands = sorted(folder.glob("*.json"))
    cands.sort(key=lambda p: (0 if "via" in p.name.lower() else 1, p.name))
    for p in cands:
        try:
            if p.stat().st_size > 200_000_000:
                continue
            if _via_entries(json.loads(p.read_text(encoding="utf-8"))) is not None:
                return p
        except (OSError, ValueError, UnicodeDecodeError):
            continue
    return None


def _region_polygon(shape: dict) -> np.ndarray:
    """Vertices (N×2, float) of one VIA region shape; ValueError for unknown/malformed shapes."""
    name = shape.get("name")
    if name in ("polygon", "polyline"):
        xs, ys = shape["all_points_x"], shape["all_points_y"]
        if len(xs) != len(ys) or len(xs) < 3:
            raise ValueError(f"{name} needs ≥ 3 points with matching x and y")
        return np.stack([np.asarray(xs, float), np.asarray(ys, float)], axis=1)
    if name == "rect":
        x, y, w, h = (float(shape[k]) for k in ("x", "y", "width", "height"))
        return np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]])
    if name in ("circle", "ellipse"):
        cx, cy = float(shape["cx"]), float(shape["cy"])
        rx = float(shape.get("r", shape.get("rx", 0)))
        ry = float(shape.get("r", shape.get("ry", 0)))
        th = float(shape.get("theta", 0.0))
        a = np.linspace(0, 2 * np.pi, 64, endpoint=False)
        x, y = rx * np.cos(a), ry * np.sin(a)
        return np.stack([cx + x * np.cos(th) - y * np.sin(th),
                         cy + x * np.sin(th) + y * np.cos(th)], axis=1)
    raise ValueError(f"unsupported region shape {name!r}")


class ViaClip(Clip):
    """Images + a VIA (VGG Image Annotator) JSON of region polygons (rect/circle/ellipse too).

    Every region is target. Scored at region level (boxes = polygon bounding boxes: hit rate,
    false boxes) and, coarsely, at pixel level (the filled polygons).
    """

    layout = "via-polygons"
    scoring = "box"
    sequential = False

    def __init__(self, root: Path, dataset: str, name: str, target: str = "fire",
                 json_path: Path | None = None):
        super().__init__(root, dataset, name, target)
        self.json_path = json_path or _find_via_json(self.root)
        self.entries: list[tuple[Path, list[np.ndarray]]] = []
        if self.json_path is None:
            self._issue(self.root, "no VIA JSON")
            return
        recs = _via_entries(json.loads(self.json_path.read_text(encoding="utf-8"))) or []
        imgs = _files_by_stem(self.root, IMAGE_EXTENSIONS)
        by_name = {p.name: p for p in imgs.values()}
        seen = set()
        for rec in recs:
            fname = str(rec["filename"])
            p = by_name.get(fname)
            if p is None:
                self._issue(f"{self.json_path}#{fname}", "labelled image not found (ignored)")
                continue
            regions = rec["regions"]
            regions = list(regions.values()) if isinstance(regions, dict) else list(regions)
            polys = []
            ok = True
            for j, r in enumerate(regions):
                try:
                    polys.append(_region_polygon(r["shape_attributes"]))
                except (KeyError, ValueError, TypeError) as exc:
                    self._issue(f"{self.json_path}#{fname}/region-{j}",
                                f"malformed region ({exc}); image not scored")
                    ok = False
            seen.add(fname)
            if ok:
                self.entries.append((p, polys))
        for p in imgs.values():
            if p.name not in seen:
                self._issue(p, f"image not in {self.json_path.name} (skipped)")
        self.entries.sort(key=lambda e: _natural_key(e[0]))

    def __len__(self) -> int:
        return len(self.entries)

    def _iter(self, plane: Plane) -> Iterator[Sample]:
        k = 0
        for p, polys in self.entries:
            try:
                img = read_image(p)
            except FiresightError as exc:
                self._issue(p, f"unreadable image ({exc}); skipped", read=True)
                continue
            h, w = img.shape[:2]
            mask = np.zeros((h, w), np.uint8)
            boxes = []
            for poly in polys:
                cv2.fillPoly(mask, [np.round(poly).astype(np.int32)], 1)
                x0, y0 = np.clip(poly.min(axis=0), 0, [w, h])
                x1, y1 = np.clip(poly.max(axis=0), 0, [w, h])
                if x1 > x0 and y1 > y0:
                    boxes.append((float(x0), float(y0), float(x1 - x0), float(y1 - y0)))
            label = Label(bool(polys), mask=mask.astype(bool), boxes=tuple(boxes))
            yield Sample(k, p.stem, img, "visible", label)
            k += 1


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
            for p in _images(sub):
                self.entries.append((p, positive))
            others = [q for q in sub.iterdir() if q.is_file() and
                      q.suffix.lower() not in IMAGE_EXTENSIONS]
            for q in others:
                self._issue(q, "not an image file (ignored)")

    def __len__(self) -> int:
        return len(self.entries)

    def _iter(self, plane: Plane) -> Iterator[Sample]:
        k = 0
        for p, positive in self.entries:
            try:
                img = read_image(p)
            except FiresightError as exc:
                self._issue(p, f"unreadable image ({exc}); skipped", read=True)
                continue
            yield Sample(k, f"{p.parent.name}/{p.stem}", img, "visible", Label(positive))
            k += 1


def _triplet_parts(folder: Path) -> dict[str, Path]:
    parts: dict[str, Path] = {}
    for p in folder.iterdir():
        if not p.is_file() or p.suffix.lower() not in IMAGE_EXTENSIONS:
            continue
        s = p.stem.lower()
        if s in ("rgb", "visible", "color", "colour"):
            parts["rgb"] = p
        elif s in ("thermal_mask", "mask", "fire_mask"):
            parts["mask"] = p
        elif s.startswith("temperature") or s in ("radiometric", "raw"):
            parts["temperature"] = p
        elif s in ("thermal", "ir", "lwir"):
            parts["thermal"] = p
    return parts


def _is_triplet(folder: Path) -> bool:
    if (folder / "correspondences.json").is_file():
        return False  # a registration pair
    parts = _triplet_parts(folder)
    return "rgb" in parts and ("thermal" in parts or "temperature" in parts)


class TripletClip(Clip):
    """Folders of ``rgb.jpg`` + ``thermal.jpg`` + ``temperature_c.tiff`` (+ ``thermal_mask.png``).

    Visible plane: ``rgb`` as the image, temperature as ``Frame.ir``. Thermal plane: the
    colour-mapped ``thermal`` image (or a grey rendering of the temperature) as the image and the
    temperature array as ``Frame.ir``. The mask is in the thermal plane; items without one are
    unlabelled. RGB and thermal are not registered, so visible methods are scored per image only.
    """

    layout = "thermal-triplets"
    scoring = "pixel"
    sequential = False
    planes = ("visible", "thermal")

    def __init__(self, root: Path, dataset: str, name: str, target: str = "fire",
                 items: list[Path] | None = None):
        super().__init__(root, dataset, name, target)
        folders = items if items is not None else [self.root]
        self.entries: list[tuple[str, dict[str, Path]]] = []
        for f in sorted(folders, key=_natural_key):
            parts = _triplet_parts(f)
            if "rgb" not in parts or not ({"thermal", "temperature"} & set(parts)):
                self._issue(f, "incomplete triplet (needs rgb.* and thermal.* or "
                            "temperature*.tiff; skipped)")
                continue
            self.entries.append((f.name, parts))

    def __len__(self) -> int:
        return len(self.entries)

    def _iter(self, plane: Plane) -> Iterator[Sample]:
        k = 0
        for name, parts in self.entries:
            try:
                rgb = read_image(parts["rgb"]) if plane == "visible" else None
                temp = read_raw(parts["temperature"]) if "temperature" in parts else None
                view = read_image(parts["thermal"]) if "thermal" in parts else grey_to_rgb(temp)
            except FiresightError as exc:
                where = getattr(exc, "source", None) or getattr(exc, "name", None) or name
                self._issue(where, f"unreadable ({exc}); skipped", read=True)
                continue
            th_shape = view.shape[:2]
            if temp is not None and temp.shape[:2] != th_shape:
                self._issue(parts["temperature"], f"temperature size {temp.shape[1]}x"
                            f"{temp.shape[0]} differs from thermal image; not used", read=True)
                temp = None
            ir = temp if temp is not None else view[..., 0]
            label = None
            if "mask" in parts:
                try:
                    mask = read_mask(parts["mask"])
                    if mask.shape != th_shape:
                        self._issue(parts["mask"], f"mask size {mask.shape[1]}x{mask.shape[0]} "
                                    "differs from the thermal image; not scored", read=True)
                    else:
                        label = Label(bool(mask.any()), mask=mask, plane="thermal")
                except FiresightError:
                    self._issue(parts["mask"], "unreadable mask; not scored", read=True)
            image = rgb if plane == "visible" else view
            assert image is not None
            yield Sample(k, name, image, plane, label, 0.0, ir)
            k += 1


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


def _class_folder(folder: Path) -> bool:
    subs = [p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")]
    if not subs:
        return False
    names = {p.name.lower() for p in subs}
    known = names & (POSITIVE_CLASSES | NEGATIVE_CLASSES)
    return bool(known) and len(known) == len(names) and any(_images(p) for p in subs)


def detect_layout(folder: Path) -> str | None:
    """The layout name of ``folder`` itself, or None (then its sub-folders are searched)."""
    f = Path(folder)
    if (f / "correspondences.json").is_file():
        return None  # a registration pair (visible/thermal point correspondences), not labels
    from .layout_class_masks import is_class_masks
    from .layout_yolo_yaml import is_yolo_yaml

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
    if any(p.suffix.lower() == ".xml" and _is_furg_xml(p) for p in files) and \
            any(p.suffix.lower() in VIDEO_EXTENSIONS for p in files):
        return "furg-xml"
    if any(p.suffix.lower() == ".json" for p in files) and \
            any(p.suffix.lower() in IMAGE_EXTENSIONS for p in files) and _find_via_json(f):
        return "via-polygons"
    if _is_triplet(f) or any(_is_triplet(p) for p in f.iterdir() if p.is_dir()):
        return "thermal-triplets"
    if _class_folder(f):
        return "class-folders"
    return None


def infer_target(parts: list[str]) -> str:
    """``"smoke"`` when a folder name on the path mentions smoke, else ``"fire"``."""
    return "smoke" if any("smoke" in p.lower() for p in parts) else "fire"


def _make_clips(folder: Path, layout: str, dataset: str, name: str, target: str,
                sequences: bool = True) -> list[Clip]:
    if layout == "yolo-boxes":
        return yolo_clips(folder, dataset, name, target, sequences)
    if layout == "class-masks":
        from .layout_class_masks import class_mask_clips

        return class_mask_clips(folder, dataset, name)
    if layout == "yolo-yaml":
        from .layout_yolo_yaml import yolo_yaml_clips

        return yolo_yaml_clips(folder, dataset, name)
    if layout == "furg-xml":
        xmls = sorted(p for p in folder.glob("*.xml") if _is_furg_xml(p))
        videos = sorted(p for p in folder.iterdir()
                        if p.is_file() and p.suffix.lower() in VIDEO_EXTENSIONS)
        clips: list[Clip] = []
        for x in xmls:
            v = next((p for p in videos if p.stem == x.stem), None)
            if v is None:
                fname = ""
                try:
                    fname = (ET.parse(x).getroot().findtext("fileName") or "").strip()
                except ET.ParseError:
                    pass
                v = next((p for p in videos if p.name == fname), None)
            if v is None and len(xmls) == 1 and len(videos) == 1:
                v = videos[0]
            if v is None:
                c = FurgClip(folder, dataset, f"{name}/{x.stem}", target, None, x)
                c.issues = [Issue(str(x), "no matching video (same stem or <fileName>)")]
            else:
                c = FurgClip(folder, dataset, name if len(xmls) == 1 else f"{name}/{x.stem}",
                             target, v, x)
            clips.append(c)
        return clips
    if layout == "thermal-triplets":
        if _is_triplet(folder):
            return [TripletClip(folder.parent, dataset, name, target, [folder])]
        subs = [p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")]
        return [TripletClip(folder, dataset, name, target, subs)]
    if layout == "class-folders":
        pos = [p.name.lower() for p in folder.iterdir()
               if p.is_dir() and p.name.lower() in POSITIVE_CLASSES]
        if "smoke" in pos:
            target = "smoke"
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
        layout = detect_layout(folder)
        if layout is not None:
            found.append((folder, layout))
            return
        subs = sorted((p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")),
                      key=_natural_key)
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
    ds.clips.sort(key=lambda c: (c.dataset, [_natural_key(Path(q)) for q in c.name.split("/")]))
    return ds
