"""``thermal-triplets``: ``<id>/rgb.jpg`` + ``thermal.jpg`` + ``temperature_c.tiff`` (+ mask)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from ...errors import FiresightError
from ...io.sources import IMAGE_EXTENSIONS, read_image
from .base import Clip, Label, Plane, Sample, grey_to_rgb, natural_key, read_mask, read_raw

__all__ = ["TripletClip", "triplet_parts", "is_triplet", "triplet_clips"]


def triplet_parts(folder: Path) -> dict[str, Path]:
    """The ``rgb``/``thermal``/``temperature``/``mask`` files of one triplet folder."""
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


def is_triplet(folder: Path) -> bool:
    """True for a folder with an RGB image and a thermal image or temperature array."""
    if (folder / "correspondences.json").is_file():
        return False  # a registration pair
    parts = triplet_parts(folder)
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
        for f in sorted(folders, key=natural_key):
            parts = triplet_parts(f)
            if "rgb" not in parts or not ({"thermal", "temperature"} & set(parts)):
                self._issue(f, "incomplete triplet (needs rgb.* and thermal.* or "
                            "temperature*.tiff; skipped)")
                continue
            self.entries.append((f.name, parts))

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


def triplet_clips(folder: Path, dataset: str, name: str, target: str) -> list[Clip]:
    """``folder`` as one triplet (a one-item clip) or as a folder of triplet folders."""
    if is_triplet(folder):
        return [TripletClip(folder.parent, dataset, name, target, [folder])]
    subs = [p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")]
    return [TripletClip(folder, dataset, name, target, subs)]
