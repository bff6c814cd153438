"""What every dataset reader shares: the item/label records, the :class:`Clip` base class and
the file readers (masks, single-channel rasters, grey renderings).

A reader subclasses :class:`Clip`: its ``__init__`` scans the folder into :attr:`Clip.entries`
(one entry per item, scan problems as :class:`Issue` records via :meth:`Clip._issue`) and its
:meth:`Clip._iter` reads the entries into :class:`Sample` records, turning read-time problems
into issues (:meth:`Clip._read`) instead of raising.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import cv2
import numpy as np

from ...errors import FiresightError, InputError
from ...io.sources import list_frames, read_image
from ...ir.thermal import gray_to_rgb

__all__ = [
    "Plane",
    "BoxT",
    "Issue",
    "Label",
    "Sample",
    "Clip",
    "POSITIVE_CLASSES",
    "NEGATIVE_CLASSES",
    "read_mask",
    "read_raw",
    "minmax_u8",
    "grey_to_rgb",
]

Plane = Literal["visible", "thermal"]
BoxT = tuple[float, float, float, float]
"""``(x, y, w, h)`` with top-left origin, pixels."""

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


def read_mask(path: Path, threshold: int = 127) -> np.ndarray:
    """A label mask file as ``bool`` H×W: True where the grey value is > ``threshold``.

    The harness's layouts use 127 (anti-aliased masks); the ``smoke-split`` protocol reads its
    masks with ``threshold=0`` and the channel maximum (:func:`read_mask_any_channel`).
    """
    img = _read_any(path, cv2.IMREAD_GRAYSCALE)
    return img > threshold


def read_mask_any_channel(path: Path) -> np.ndarray:
    """A mask file as ``bool`` H×W: True where any channel is non-zero (``smoke-masks``)."""
    m = _read_any(path, cv2.IMREAD_UNCHANGED)
    if m.ndim == 3:
        m = m.max(axis=2)
    return m > 0


def read_raw(path: Path) -> np.ndarray:
    """A single-channel image file with its own dtype (uint16 TIFF, float32 °C TIFF, uint8)."""
    img = _read_any(path, cv2.IMREAD_UNCHANGED)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.shape[2] == 3 else img[..., 0]
    return img


def minmax_u8(img: np.ndarray) -> np.ndarray:
    """A single-channel array as uint8: ``⌊(v − min) · 255 / (max − min)⌋`` (NaN → 0), all 0 for a
    constant array; uint8 input unchanged.

    Truncates (unlike the rounding of :func:`firesight.ir.thermal.to_intensity`): the thermal
    images the harness scored for ``metrics.json`` were made this way.
    """
    a = np.asarray(img)
    if a.dtype == np.uint8:
        return a
    f = np.nan_to_num(a.astype(np.float32))
    lo, hi = float(f.min()), float(f.max())
    if hi <= lo:
        return np.zeros(f.shape, np.uint8)
    return ((f - lo) * (255.0 / (hi - lo))).astype(np.uint8)


def grey_to_rgb(img: np.ndarray) -> np.ndarray:
    """A displayable uint8 RGB image of a single-channel array: :func:`minmax_u8` then
    :func:`firesight.ir.thermal.gray_to_rgb` (the one grey → RGB helper)."""
    return gray_to_rgb(minmax_u8(img))


def natural_key(p: Path) -> list[object]:
    """Sort key of a file name with its digit runs compared as numbers (``2 < 10``)."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", p.name)]


def images_in(folder: Path) -> list[Path]:
    """The image files of ``folder`` in frame order ([] when it is not a folder)."""
    return list_frames(folder) if folder.is_dir() else []


def files_by_stem(folder: Path, exts: frozenset[str] | set[str]) -> dict[str, Path]:
    """``{stem: path}`` of the files of ``folder`` with one of ``exts``, natural order."""
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.iterdir(), key=natural_key)
            if p.is_file() and p.suffix.lower() in exts}


class Clip:
    """A sequence of labelled items evaluated together (base class of every layout).

    Subclasses fill :attr:`entries` and :attr:`issues` while scanning (in ``__init__``) and
    implement :meth:`_iter` to read items; read-time problems are appended to
    :attr:`read_issues` and the item is skipped (or yielded unlabelled), never raised.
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
        self.entries: list[Any] = []
        self.issues: list[Issue] = []
        self.read_issues: list[Issue] = []

    def __len__(self) -> int:
        return len(self.entries)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.dataset}/{self.name}, {len(self)} items)"

    @property
    def key(self) -> str:
        """``dataset/clip``, unique within a run."""
        return f"{self.dataset}/{self.name}"

    def _issue(self, path: Path | str, problem: str, read: bool = False) -> None:
        (self.read_issues if read else self.issues).append(Issue(str(path), problem))

    def _read(self, path: Path, reader: Callable[[Path], np.ndarray] = read_image
              ) -> np.ndarray | None:
        """``reader(path)``, or None with a read issue "unreadable image (…); skipped"."""
        try:
            return reader(path)
        except FiresightError as exc:
            self._issue(path, f"unreadable image ({exc}); skipped", read=True)
            return None

    def samples(self, plane: Plane = "visible") -> Iterator[Sample]:
        """The clip's items in order, as images of ``plane`` (see the package doc, thermal
        hook)."""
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
