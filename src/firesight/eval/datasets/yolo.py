"""``yolo-boxes``: ``images/*`` + YOLO ``labels/*.txt``, optional ``raw16/*.tiff`` (thermal).

Holds the one YOLO label parser (:func:`parse_yolo`, :func:`read_yolo`): each line
``cls xc yc w h`` normalised to [0, 1] becomes a :class:`YoloBox`, converted to pixels either
exactly (:meth:`YoloBox.pixels`, float — what the harness scores, ``metrics.json``) or snapped to
the pixel grid (:meth:`YoloBox.pixel_grid`, rounded, at least 1 px — what the
``ir-boxes`` protocols of ``docs/notes/infrared.md`` score, so their numbers stay as published).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import FiresightError, InputError
from ...io.sources import IMAGE_EXTENSIONS
from .base import (
    BoxT,
    Clip,
    Label,
    Plane,
    Sample,
    files_by_stem,
    grey_to_rgb,
    natural_key,
    read_raw,
)

__all__ = ["parse_yolo_line", "YoloBox", "YoloLineError", "parse_yolo", "read_yolo", "YoloClip",
           "YoloSequenceClip", "yolo_clips"]


@dataclass(frozen=True)
class YoloBox:
    """One YOLO label line: class and normalised centre/size."""

    cls: int
    xc: float
    yc: float
    w: float
    h: float

    def pixels(self, width: int, height: int) -> BoxT:
        """``(x, y, w, h)`` in pixels, unrounded: ``((xc − w/2)·W, (yc − h/2)·H, w·W, h·H)``."""
        return ((self.xc - self.w / 2) * width, (self.yc - self.h / 2) * height,
                self.w * width, self.h * height)

    def clipped(self, width: int, height: int) -> BoxT | None:
        """:meth:`pixels` clipped to the image; None when less than 1 px of width or height
        remains (a box outside the image)."""
        x, y, w, h = self.pixels(width, height)
        x0, y0 = max(0.0, x), max(0.0, y)
        x1, y1 = min(float(width), x + w), min(float(height), y + h)
        if x1 - x0 < 1 or y1 - y0 < 1:
            return None
        return (x0, y0, x1 - x0, y1 - y0)

    def pixel_grid(self, width: int, height: int) -> tuple[int, int, int, int]:
        """``(x, y, w, h)`` snapped to whole pixels: ``w' = max(1, round(w·W))``,
        ``x' = round(xc·W − w'/2)`` (likewise y, h; Python's round-half-even)."""
        bw, bh = max(1, round(self.w * width)), max(1, round(self.h * height))
        return round(self.xc * width - bw / 2), round(self.yc * height - bh / 2), bw, bh


class YoloLineError(ValueError):
    """A malformed YOLO label line; ``line`` is its 1-based number."""

    def __init__(self, line: int, problem: str):
        super().__init__(problem)
        self.line = line


def parse_yolo_line(line: str, normalised: bool = True) -> YoloBox:
    """One label line ``cls xc yc w h`` → :class:`YoloBox`; ``ValueError`` naming the problem.

    Every reader of YOLO labels uses this rule: 5 fields, an integer class, finite numbers and a
    positive size. ``normalised`` (the evaluation readers) also requires the centre in [0, 1] and
    the size in (0, 1] (tolerance 1e-6); the visible ``yolo-yaml`` reader and the training reader
    accept any such box and clip it to the image (:meth:`YoloBox.clipped`).
    """
    parts = line.split()
    if len(parts) != 5:
        raise ValueError(f"expected 5 fields 'cls xc yc w h', got {len(parts)}")
    cls = int(parts[0])
    xc, yc, w, h = (float(v) for v in parts[1:])
    if not all(np.isfinite([xc, yc, w, h])):
        raise ValueError("non-finite coordinate")
    if normalised and not (-1e-6 <= xc <= 1 + 1e-6 and -1e-6 <= yc <= 1 + 1e-6
                           and 0 < w <= 1 + 1e-6 and 0 < h <= 1 + 1e-6):
        raise ValueError("coordinates not normalised to [0, 1]")
    if not (w > 0 and h > 0):
        raise ValueError("non-positive box size")
    return YoloBox(cls, xc, yc, w, h)


def parse_yolo(text: str) -> list[YoloBox]:
    """Every box of a YOLO label file's text (:func:`parse_yolo_line`, normalised); blank lines
    are skipped. Raises :class:`YoloLineError` (with the 1-based line number) for a bad line.
    """
    out = []
    for ln, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            out.append(parse_yolo_line(line))
        except ValueError as exc:
            raise YoloLineError(ln, str(exc)) from None
    return out


def read_yolo(path: Path, missing_ok: bool = False) -> list[YoloBox]:
    """The boxes of one label file (:func:`parse_yolo`); ``missing_ok``: no file → ``[]``.

    Raises :class:`~firesight.errors.InputError` naming ``path:line`` for a malformed line or
    ``path`` for an unreadable file.
    """
    if missing_ok and not path.is_file():
        return []
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(str(path), f"unreadable label file ({exc})") from None
    try:
        return parse_yolo(text)
    except YoloLineError as exc:
        raise InputError(f"{path}:{exc.line}", f"malformed YOLO line ({exc})") from None


class YoloClip(Clip):
    """``images/*`` + ``labels/*.txt`` in YOLO format, optional ``raw16/*.tiff`` (thermal).

    Each label line is ``cls xc yc w h`` normalised to [0, 1]. The target class is the one named
    ``fire``/``smoke`` in ``classes.txt`` (or ``obj.names``) when present, else class 1 (the
    FLAME-T convention: 1 = fire, 0 = hot non-fire object); other classes are distractors.
    Boxes are in unrounded pixels (:meth:`YoloBox.pixels`).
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
        imgs = files_by_stem(self.root / "images", IMAGE_EXTENSIONS)
        labels = files_by_stem(self.root / "labels", {".txt"})
        raws = files_by_stem(self.root / "raw16", {".tif", ".tiff"})
        for stem, lab in labels.items():
            if stem not in imgs:
                self._issue(lab, "label without an image in images/ (ignored)")
        for stem, p in sorted(imgs.items(), key=lambda kv: natural_key(kv[1])):
            if stem not in labels:
                self._issue(p, "image without a label file in labels/ (skipped)")
                continue
            self.entries.append((p, labels[stem], raws.get(stem)))

    def parse_label(self, path: Path, width: int, height: int
                    ) -> tuple[list[BoxT], list[BoxT]] | None:
        """Target and distractor boxes in pixels; None (and an issue) for a malformed file."""
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            self._issue(path, f"unreadable label file ({exc}); item not scored", read=True)
            return None
        try:
            boxes = parse_yolo(text)
        except YoloLineError as exc:
            self._issue(f"{path}:{exc.line}", f"malformed YOLO line ({exc}); item not scored",
                        read=True)
            return None
        target = [b.pixels(width, height) for b in boxes if b.cls == self.target_class]
        other = [b.pixels(width, height) for b in boxes if b.cls != self.target_class]
        return target, other

    def _iter(self, plane: Plane) -> Iterator[Sample]:
        k = 0
        for p, lab, raw in self.entries:
            grey = self._read(p, read_raw)
            if grey is None:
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
    from ...io.sequences import camera_frame, camera_sequences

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
