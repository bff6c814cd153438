"""Thermal input: reading thermal frames, normalising them to the 8-bit intensity A, and pairing
them with visible frames.

**Normalisation** (:func:`to_intensity`) — what Otsu (44)–(50) and LK (8)–(9) see is an 8-bit
image A; the input kinds map to it as follows:

- ``gray8`` — 2-D ``uint8`` (8-bit LWIR, white-hot): used as is.
- ``counts`` — 2-D integer radiometric counts (e.g. uint16 FLIR A35 ≈ 2700–11000): linear map of
  ``counts_range = [lo, hi]`` to 0–255 (clipped), or, when no range is given, of the frame's own
  ``[min, max]`` (so A always spans 0–255; fine for Otsu, which is invariant to affine grey maps,
  but the map changes from frame to frame — give a fixed range for video).
- ``celsius`` — 2-D float: temperatures in °C (e.g. FLAME 3 ``temperature_c.tiff``): linear map
  of ``celsius_range`` (default 0–500 °C) to 0–255, clipped; the temperature is kept for the
  absolute floor (``ir.min_temperature_c``).
- ``colormap`` — H×W×3 uint8 colour-mapped thermal image (e.g. FLAME 3 ``thermal.jpg``): each
  pixel's colour is looked up in a palette (a 256-entry colour ramp, low → high) and A is the
  index of the nearest palette colour (Euclidean RGB distance, via a 32³ quantised lookup table).
  ``palette="auto"`` picks, per image, the palette of :data:`PALETTES` with the smallest mean
  distance on a pixel sample. An RGB image whose channels are equal — or nearly: mean chroma
  below :data:`GREY_CHROMA` grey levels, as decoded grey video is — is ``gray8`` (its luma).

**Sources** — :class:`ThermalSource` reads a thermal video, a folder of thermal images (any of
the kinds above, including 16-bit and float TIFF) or one image, and yields
:class:`~firesight.types.Frame` records whose ``ir`` holds the thermal array as read (2-D: raw
counts, °C, or 8-bit intensity; colour-mapped inputs are converted to intensity first) and whose
``image`` is a grey RGB display image of it. :class:`PairedSource` joins a visible source and a
thermal source by index or by time stamp, with a :class:`~firesight.errors.SourceError` when
they cannot be aligned.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError, SourceError
from ..io.sources import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS, Source, list_frames
from ..types import Frame
from ..validate import check_gray

__all__ = [
    "PALETTES",
    "ThermalImage",
    "to_intensity",
    "is_grey",
    "palette_to_intensity",
    "palette_lut",
    "read_thermal",
    "gray_to_rgb",
    "ThermalSource",
    "PairedSource",
    "open_thermal",
]

log = logging.getLogger(__name__)

PALETTES: dict[str, int] = {
    "inferno": cv2.COLORMAP_INFERNO,
    "magma": cv2.COLORMAP_MAGMA,
    "plasma": cv2.COLORMAP_PLASMA,
    "hot": cv2.COLORMAP_HOT,
    "jet": cv2.COLORMAP_JET,
    "turbo": cv2.COLORMAP_TURBO,
    "rainbow": cv2.COLORMAP_RAINBOW,
}
"""Colour ramps (OpenCV colormaps, index 0 = coldest) that :func:`palette_to_intensity` inverts."""


@dataclass(frozen=True, eq=False)
class ThermalImage:
    """A thermal frame normalised for detection.

    ``intensity`` is the uint8 image A; ``temperature_c`` the float32 °C map when the input was
    radiometric °C (else None); ``kind`` one of ``gray8``, ``counts``, ``celsius``, ``colormap``.
    """

    intensity: np.ndarray
    temperature_c: np.ndarray | None
    kind: str


def _linear_u8(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    scale = 255.0 / (hi - lo) if hi > lo else 0.0
    out = (np.asarray(x, np.float32) - np.float32(lo)) * np.float32(scale)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def palette_colours(name: str) -> np.ndarray:
    """The 256 RGB colours (uint8, 256×3) of palette ``name``, coldest first."""
    if name not in PALETTES:
        raise InputError("palette", f"unknown palette {name!r}; known: {', '.join(PALETTES)}")
    ramp = cv2.applyColorMap(np.arange(256, dtype=np.uint8).reshape(256, 1), PALETTES[name])
    return cv2.cvtColor(ramp, cv2.COLOR_BGR2RGB).reshape(256, 3)


@functools.lru_cache(maxsize=16)
def palette_lut(name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(index, distance)`` tables over the 32³ quantised RGB cube for palette ``name``.

    ``index[c]`` is the nearest palette entry of the centre of cell ``c = r>>3 <<10 | g>>3 <<5 |
    b>>3``; ``distance[c]`` its RGB distance (for palette auto-selection).
    """
    pal = palette_colours(name).astype(np.float32)
    q = (np.arange(32, dtype=np.float32) * 8 + 3.5)
    r, g, b = np.meshgrid(q, q, q, indexing="ij")
    cells = np.stack([r.ravel(), g.ravel(), b.ravel()], 1)
    from scipy.spatial import cKDTree

    dist, idx = cKDTree(pal).query(cells, k=1)
    return idx.astype(np.uint8), dist.astype(np.float32)


def _cells(rgb: np.ndarray) -> np.ndarray:
    """Cell ``r>>3 <<10 | g>>3 <<5 | b>>3`` of every pixel (uint16, built in place)."""
    q = rgb >> 3
    c = q[..., 0].astype(np.uint16)
    c <<= 5
    c |= q[..., 1]
    c <<= 5
    c |= q[..., 2]
    return c


def palette_to_intensity(rgb: np.ndarray, palette: str = "auto") -> tuple[np.ndarray, str]:
    """A colour-mapped thermal image (uint8 H×W×3 RGB) → ``(intensity uint8 H×W, palette)``.

    Nearest palette colour, see the module docstring; ``auto`` tries every palette of
    :data:`PALETTES` on a sample of ≤ 4096 pixels and keeps the closest.
    """
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 \
            or rgb.dtype != np.uint8:
        raise InputError("colour-mapped thermal image", "expected uint8 H×W×3 RGB, got "
                         f"{getattr(rgb, 'dtype', type(rgb).__name__)} "
                         f"{getattr(rgb, 'shape', '')}")
    cells = _cells(rgb)
    if palette == "auto":
        flat = cells.ravel()
        sample = flat[:: max(1, flat.size // 4096)]
        palette = min(PALETTES, key=lambda n: float(palette_lut(n)[1][sample].mean()))
    index, _ = palette_lut(palette)
    return index[cells], palette


GREY_CHROMA = 4.0
"""Mean ``(|R − G| + |G − B|)/2`` (grey levels, on a pixel sample) below which an RGB thermal
image counts as grey: decoded grey video carries small chroma noise from the codec."""


def is_grey(rgb: np.ndarray) -> bool:
    """True when a uint8 RGB image is (nearly) grey (see :data:`GREY_CHROMA`)."""
    flat = rgb.reshape(-1, 3)
    sample = flat[:: max(1, flat.shape[0] // 8192)].astype(np.int16)
    chroma = (np.abs(sample[:, 0] - sample[:, 1]) + np.abs(sample[:, 1] - sample[:, 2])) / 2
    return float(chroma.mean()) < GREY_CHROMA


def to_intensity(
    array: np.ndarray,
    celsius_range: tuple[float, float] = (0.0, 500.0),
    counts_range: tuple[float, ...] = (),
    palette: str = "auto",
    name: str = "thermal frame",
) -> ThermalImage:
    """Normalise any supported thermal array to :class:`ThermalImage` (module docstring)."""
    if not isinstance(array, np.ndarray):
        raise InputError(name, f"expected a numpy array, got {type(array).__name__}")
    if array.ndim == 3 and array.shape[2] == 3:
        if array.dtype != np.uint8:
            raise InputError(name, f"colour thermal images must be uint8, got {array.dtype}")
        if is_grey(array):
            c0 = array[..., 0]
            if np.array_equal(c0, array[..., 1]) and np.array_equal(c0, array[..., 2]):
                return ThermalImage(np.ascontiguousarray(c0), None, "gray8")
            return ThermalImage(cv2.cvtColor(array, cv2.COLOR_RGB2GRAY), None, "gray8")
        return ThermalImage(palette_to_intensity(array, palette)[0], None, "colormap")
    a = check_gray(array, name)
    if a.dtype == np.uint8:
        return ThermalImage(a, None, "gray8")
    if a.dtype == np.bool_:
        raise InputError(name, "a bool mask is not a thermal image")
    if np.issubdtype(a.dtype, np.integer):
        lo, hi = (float(a.min()), float(a.max())) if not counts_range else counts_range
        return ThermalImage(_linear_u8(a, lo, hi), None, "counts")
    t = a.astype(np.float32, copy=False)
    lo, hi = celsius_range
    return ThermalImage(_linear_u8(t, lo, hi), t, "celsius")


def gray_to_rgb(gray: np.ndarray) -> np.ndarray:
    """A uint8 grey image as an H×W×3 RGB image (display / ``Frame.image``)."""
    return np.ascontiguousarray(np.repeat(gray[:, :, None], 3, axis=2))


def read_thermal(path: str | Path, palette: str = "auto") -> np.ndarray:
    """Read one thermal image file as a 2-D array: 8-bit grey, 16-bit counts, float °C TIFF as
    stored; a colour-mapped (RGB) image is converted to intensity with ``palette``."""
    p = Path(path)
    if not p.is_file():
        raise SourceError(str(p), "no such file")
    data = np.fromfile(str(p), dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise SourceError(str(p), "not a readable image")
    return _raw_from_decoded(img, palette, str(p))


def _raw_from_decoded(img: np.ndarray, palette: str, name: str) -> np.ndarray:
    if img.ndim == 3:
        if img.shape[2] == 4:
            img = img[..., :3]
        if img.shape[2] != 3:
            raise SourceError(name, f"unsupported channel count {img.shape[2]}")
        if img.dtype != np.uint8:
            raise SourceError(name, f"colour thermal images must be 8-bit, got {img.dtype}")
        rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        return to_intensity(rgb, palette=palette, name=name).intensity
    if img.ndim != 2:
        raise SourceError(name, f"unsupported image shape {img.shape}")
    if np.issubdtype(img.dtype, np.floating) and not np.isfinite(img).all():
        bad = int((~np.isfinite(img)).sum())
        raise SourceError(name, f"{bad} NaN/infinite temperature values")
    return img


def _display(raw: np.ndarray) -> np.ndarray:
    if raw.dtype == np.uint8:
        return gray_to_rgb(raw)
    lo, hi = float(raw.min()), float(raw.max())
    return gray_to_rgb(_linear_u8(raw, lo, hi))


class ThermalSource(Source):
    """Thermal frames from a video, a folder of images or one image (module docstring).

    Frames carry the thermal array in ``Frame.ir`` and a min–max grey display image in
    ``Frame.image``. Frames may change size (several cameras in one folder): the run loop starts
    a new sequence there.
    """

    def __init__(self, spec: str | Path, fps: float = 25.0, palette: str = "auto",
                 skip_bad: bool = False):
        super().__init__()
        p = Path(spec)
        self.palette = palette
        self.skip_bad = skip_bad
        if fps <= 0:
            raise SourceError(str(p), f"fps must be positive, got {fps}")
        self.fps = fps
        self.files: list[Path] = []
        self.video: Path | None = None
        if p.is_dir():
            self.files = list_frames(p)
            if not self.files:
                raise SourceError(str(p), "folder holds no thermal image files")
            self.name = p.name
        elif p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS:
            self.files = [p]
            self.name = p.name
        elif p.is_file() and p.suffix.lower() in VIDEO_EXTENSIONS:
            cap = cv2.VideoCapture(str(p))
            if not cap.isOpened():
                raise SourceError(str(p), "cannot open thermal video")
            vfps = cap.get(cv2.CAP_PROP_FPS)
            self.fps = float(vfps) if vfps and np.isfinite(vfps) and vfps > 0 else fps
            n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
            self._count = n if n > 0 else None
            cap.release()
            self.video = p
            self.name = p.name
        elif p.exists():
            raise SourceError(str(p), f"unsupported thermal file type {p.suffix!r}")
        else:
            raise SourceError(str(p), "no such file or folder")

    def __len__(self) -> int:
        if self.video is not None:
            if self._count is None:
                raise TypeError("length unknown")
            return self._count
        return len(self.files)

    def _frame(self, raw: np.ndarray, index: int, t: float, name: str) -> Frame:
        return Frame(_display(raw), index, t, name, self.name, ir=raw)

    def __iter__(self) -> Iterator[Frame]:
        if self.video is not None:
            yield from self._iter_video()
            return
        read = functools.partial(read_thermal, palette=self.palette)
        for out, (i, path, raw) in enumerate(self.read_files(self.files, read)):
            yield self._frame(raw, out, i / self.fps, path.stem)

    def _iter_video(self) -> Iterator[Frame]:
        assert self.video is not None
        cap = cv2.VideoCapture(str(self.video))
        try:
            i = 0
            while True:
                ok, img = cap.read()
                if not ok or img is None:
                    return
                raw = _raw_from_decoded(img, self.palette, f"{self.name} frame {i}")
                yield self._frame(raw, i, i / self.fps, f"{i:06d}")
                i += 1
        finally:
            cap.release()


def open_thermal(spec: str | Path, fps: float = 25.0, palette: str = "auto",
                 skip_bad: bool = False) -> ThermalSource:
    """A :class:`ThermalSource` for a thermal video, image folder or image file."""
    return ThermalSource(spec, fps=fps, palette=palette, skip_bad=skip_bad)


class PairedSource(Source):
    """Visible frames with the matching thermal frame in ``Frame.ir``.

    ``align="index"``: the k-th visible frame gets the k-th thermal frame; sources of different
    (known) lengths are refused up front, and a source that ends early raises. ``align="time"``:
    each visible frame gets the thermal frame nearest in time stamp, which must lie within
    ``tolerance`` seconds (default: half a thermal frame period), else SourceError naming the
    frame. Visible frames keep their own size; the thermal size may differ (registration maps
    between them).
    """

    def __init__(self, visible: Source, thermal: Source, align: str = "index",
                 tolerance: float | None = None):
        super().__init__()
        if align not in ("index", "time"):
            raise SourceError("pair", f"align must be 'index' or 'time', got {align!r}")
        self.visible, self.thermal, self.align = visible, thermal, align
        self.name = visible.name
        self.fps = visible.fps
        self.tolerance = 0.5 / thermal.fps if tolerance is None else float(tolerance)
        nv, nt = visible.length, thermal.length
        if align == "index" and nv is not None and nt is not None and nv != nt:
            raise SourceError(f"{visible.name} + {thermal.name}",
                              f"visible has {nv} frames, thermal {nt}: cannot pair by index "
                              "(use time alignment, or trim one source)")

    def __len__(self) -> int:
        n = self.visible.length
        if n is None:
            raise TypeError("length unknown")
        return n

    @property
    def bad_frames(self) -> int:  # type: ignore[override]
        return getattr(self.visible, "bad_frames", 0) + getattr(self.thermal, "bad_frames", 0)

    @bad_frames.setter
    def bad_frames(self, value: int) -> None:
        pass

    def _pair(self, vis: Frame, th: Frame) -> Frame:
        raw = th.ir if th.ir is not None else th.image[..., 0]
        return Frame(vis.image, vis.index, vis.t, vis.name, vis.source, ir=raw, pose=vis.pose)

    def __iter__(self) -> Iterator[Frame]:
        pair = f"{self.visible.name} + {self.thermal.name}"
        th_iter = iter(self.thermal)
        if self.align == "index":
            for vis in self.visible:
                th = next(th_iter, None)
                if th is None:
                    raise SourceError(pair, f"thermal source ended before visible frame "
                                      f"{vis.index}: cannot pair by index")
                yield self._pair(vis, th)
            if next(th_iter, None) is not None:
                raise SourceError(pair, "visible source ended before the thermal source: "
                                  "lengths differ")
            return
        cur = next(th_iter, None)
        nxt = next(th_iter, None)
        for vis in self.visible:
            while cur is not None and nxt is not None and abs(nxt.t - vis.t) < abs(cur.t - vis.t):
                cur, nxt = nxt, next(th_iter, None)
            if cur is None or abs(cur.t - vis.t) > self.tolerance:
                got = "no thermal frame" if cur is None else f"nearest thermal t={cur.t:.3f} s"
                raise SourceError(pair, f"visible frame {vis.index} (t={vis.t:.3f} s): {got} "
                                  f"within {self.tolerance:.3f} s")
            yield self._pair(vis, cur)

    def close(self) -> None:
        self.visible.close()
        self.thermal.close()
