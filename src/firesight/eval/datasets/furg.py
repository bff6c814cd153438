"""``furg-xml``: a video plus its OpenCV-FileStorage XML of per-frame flame boxes (FURG)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import cv2

from ...io.sources import VIDEO_EXTENSIONS
from .base import BoxT, Clip, Issue, Label, Plane, Sample

__all__ = ["FurgClip", "furg_clips", "is_furg_xml"]


def is_furg_xml(path: Path) -> bool:
    """True when ``path`` starts like a FURG OpenCV-FileStorage annotation file."""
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


def furg_clips(folder: Path, dataset: str, name: str, target: str) -> list[Clip]:
    """One :class:`FurgClip` per FURG XML of ``folder``, paired with the video of the same stem
    (or the one its ``<fileName>`` names, or the only video); an XML without one is a clip with
    an issue."""
    xmls = sorted(p for p in folder.glob("*.xml") if is_furg_xml(p))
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
