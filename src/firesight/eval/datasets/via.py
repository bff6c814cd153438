"""``via-polygons``: images + a VIA (VGG Image Annotator) JSON of region shapes."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from ...io.sources import IMAGE_EXTENSIONS
from .base import Clip, Label, Plane, Sample, files_by_stem, natural_key

__all__ = ["ViaClip", "via_entries", "find_via_json", "region_polygon"]


def via_entries(data: object) -> list[dict] | None:
    """The per-image records of a VIA 1.x/2.x export or project file (None if not VIA)."""
    if isinstance(data, dict) and "_via_img_metadata" in data:
        data = data["_via_img_metadata"]
    if not isinstance(data, dict) or not data:
        return None
    vals = list(data.values())
    if not all(isinstance(v, dict) and "filename" in v and "regions" in v for v in vals):
        return None
    return vals


def find_via_json(folder: Path) -> Path | None:
    """The VIA JSON of ``folder`` (names with "via" first), None when it has none."""
    cands = sorted(folder.glob("*.json"))
    cands.sort(key=lambda p: (0 if "via" in p.name.lower() else 1, p.name))
    for p in cands:
        try:
            if p.stat().st_size > 200_000_000:
                continue
            if via_entries(json.loads(p.read_text(encoding="utf-8"))) is not None:
                return p
        except (OSError, ValueError, UnicodeDecodeError):
            continue
    return None


def region_polygon(shape: dict) -> np.ndarray:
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
        self.json_path = json_path or find_via_json(self.root)
        self.entries: list[tuple[Path, list[np.ndarray]]] = []
        if self.json_path is None:
            self._issue(self.root, "no VIA JSON")
            return
        recs = via_entries(json.loads(self.json_path.read_text(encoding="utf-8"))) or []
        imgs = files_by_stem(self.root, IMAGE_EXTENSIONS)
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
                    polys.append(region_polygon(r["shape_attributes"]))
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
        self.entries.sort(key=lambda e: natural_key(e[0]))

    def _iter(self, plane: Plane) -> Iterator[Sample]:
        k = 0
        for p, polys in self.entries:
            img = self._read(p)
            if img is None:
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
