"""Frame sources: video files, folders of frames, cameras and network streams (via OpenCV).

Every source yields :class:`~firesight.types.Frame` records with RGB ``uint8`` images (OpenCV's
BGR is converted here, once). Files are strict by default — a frame that cannot be decoded raises
:class:`~firesight.errors.FrameError` naming it — or lenient with ``skip_bad=True`` (the frame is
skipped, counted in :attr:`Source.bad_frames` and logged). Live sources (camera, RTSP/HTTP) are
always lenient and try to reconnect after a dropped link.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np

from ..errors import FrameError, SourceError
from ..types import Frame

__all__ = [
    "IMAGE_EXTENSIONS",
    "VIDEO_EXTENSIONS",
    "Source",
    "FolderSource",
    "VideoSource",
    "StreamSource",
    "open_source",
    "read_image",
    "list_frames",
]

log = logging.getLogger(__name__)

IMAGE_EXTENSIONS = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp"})
VIDEO_EXTENSIONS = frozenset({".mp4", ".avi", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg", ".webm"})
_STREAM_PREFIXES = ("rtsp://", "rtsps://", "rtmp://", "http://", "https://", "udp://", "tcp://")


def read_image(path: str | Path) -> np.ndarray:
    """Read one image file as ``uint8`` H×W×3 RGB; :class:`SourceError` naming it on failure."""
    p = Path(path)
    if not p.is_file():
        raise SourceError(str(p), "no such file")
    data = np.fromfile(str(p), dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if img is None:
        raise SourceError(str(p), "not a readable image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def list_frames(folder: str | Path) -> list[Path]:
    """Image files of a folder in natural sorted order (``2.png`` before ``10.png``)."""
    import re

    def key(p: Path) -> list[object]:
        return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", p.name)]

    return sorted(
        (p for p in Path(folder).iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS),
        key=key,
    )


class Source:
    """Base of all sources: iterate to get frames; ``bad_frames`` counts skipped ones."""

    name: str = ""
    fps: float = 25.0
    live: bool = False
    #: Files only: skip undecodable frames (counted) instead of raising FrameError.
    skip_bad: bool = False

    def __init__(self) -> None:
        self.bad_frames = 0

    def __len__(self) -> int:  # pragma: no cover - overridden where known
        raise TypeError("length unknown")

    @property
    def length(self) -> int | None:
        """Number of frames when known (files), else None (live streams)."""
        try:
            return len(self)
        except TypeError:
            return None

    def __iter__(self) -> Iterator[Frame]:  # pragma: no cover - abstract
        raise NotImplementedError

    def read_files(
        self, files: Sequence[Path], read: Callable[[Path], np.ndarray]
    ) -> Iterator[tuple[int, Path, np.ndarray]]:
        """``(position, path, data)`` of each file ``read`` can decode. A file it cannot decode
        raises :class:`FrameError` naming it, or with ``skip_bad`` is skipped, counted in
        :attr:`bad_frames` and logged."""
        for i, path in enumerate(files):
            try:
                data = read(path)
            except SourceError as exc:
                if not self.skip_bad:
                    if isinstance(exc, FrameError):
                        raise
                    raise FrameError(str(path), i, exc.problem) from None
                self.bad_frames += 1
                log.warning("skipping bad frame %s: %s", path, exc.problem)
                continue
            yield i, path, data

    def close(self) -> None:
        """Release the underlying device or file."""

    def __enter__(self) -> Source:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FolderSource(Source):
    """A folder of frame images, read in natural sorted order; frame names are file stems.

    Files without an image extension are ignored (and logged). Frames may change size (a folder
    of stills, or several cameras one after the other): :func:`firesight.pipeline.run.run_detection`
    then resets the detector, so a size change starts a new sequence.
    """

    def __init__(self, folder: str | Path, fps: float = 25.0, skip_bad: bool = False):
        super().__init__()
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise SourceError(str(self.folder), "no such folder")
        self.files = list_frames(self.folder)
        others = [p.name for p in self.folder.iterdir()
                  if p.is_file() and p.suffix.lower() not in IMAGE_EXTENSIONS]
        if others:
            log.info("%s: ignoring %d non-image files (%s…)", self.folder, len(others), others[0])
        if not self.files:
            raise SourceError(str(self.folder), "folder holds no image files "
                              f"({', '.join(sorted(IMAGE_EXTENSIONS))})")
        if fps <= 0:
            raise SourceError(str(self.folder), f"fps must be positive, got {fps}")
        self.fps = fps
        self.skip_bad = skip_bad
        self.name = self.folder.name if self.folder.name != "frames" else self.folder.parent.name

    def __len__(self) -> int:
        return len(self.files)

    def __iter__(self) -> Iterator[Frame]:
        for out, (i, path, img) in enumerate(self.read_files(self.files, read_image)):
            yield Frame(img, out, i / self.fps, path.stem, self.name)


class _CaptureSource(Source):
    """Shared reader for OpenCV ``VideoCapture`` sources."""

    def __init__(self, target: str | int, display: str):
        super().__init__()
        self.target = target
        self.name = display
        self.cap = cv2.VideoCapture(target)
        if not self.cap.isOpened():
            raise SourceError(display, "cannot open (missing, unsupported codec or unreachable)")
        fps = self.cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and np.isfinite(fps) and fps > 0 else 25.0

    def close(self) -> None:
        self.cap.release()


class VideoSource(_CaptureSource):
    """A video file (mp4, avi, …). Frame names are 6-digit zero-padded indices."""

    #: Consecutive undecodable frames after which the rest of the file is taken as lost.
    max_consecutive_bad = 25

    def __init__(self, path: str | Path, skip_bad: bool = False):
        p = Path(path)
        if not p.is_file():
            raise SourceError(str(p), "no such file")
        super().__init__(str(p), p.name)
        self.skip_bad = skip_bad
        n = int(self.cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self._count = n if n > 0 else None
        ok, first = self.cap.read()
        if not ok or first is None:
            self.cap.release()
            raise SourceError(str(p), "no decodable frame (empty or corrupt video)")
        self._first = first

    def __len__(self) -> int:
        if self._count is None:
            raise TypeError("length unknown")
        return self._count

    def __iter__(self) -> Iterator[Frame]:
        # A failed read is only a *bad frame* when a good frame follows it; failures that run to
        # the end of the file are the end (containers often over-report their frame count).
        out = 0
        pending = 0
        img: np.ndarray | None = self._first
        shape = img.shape
        i = 0
        while True:
            if img is not None and img.shape == shape:
                if pending:
                    if not self.skip_bad:
                        raise FrameError(self.name, i - pending, "cannot be decoded")
                    self.bad_frames += pending
                    log.warning("%s: skipped %d undecodable frame(s) before frame %d",
                                self.name, pending, i)
                    pending = 0
                yield Frame(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), out, i / self.fps,
                            f"{i:06d}", self.name)
                out += 1
            else:
                pending += 1
                if self._count is None or pending >= self.max_consecutive_bad:
                    return
            i += 1
            if self._count is not None and i >= self._count:
                return
            ok, img = self.cap.read()
            if not ok:
                img = None


class StreamSource(_CaptureSource):
    """A live camera (integer index) or network stream (RTSP/HTTP URL).

    Bad or missing frames are skipped and counted; after ``reconnect_after`` failures in a row the
    stream is reopened, up to ``max_reconnects`` times, then iteration ends.
    """

    live = True

    def __init__(self, target: str | int, reconnect_after: int = 50, max_reconnects: int = 5,
                 max_frames: int | None = None):
        display = f"camera{target}" if isinstance(target, int) else str(target)
        super().__init__(target, display)
        self.reconnect_after = reconnect_after
        self.max_reconnects = max_reconnects
        self.max_frames = max_frames

    def __iter__(self) -> Iterator[Frame]:
        t0 = time.monotonic()
        out = 0
        fails = 0
        reconnects = 0
        while self.max_frames is None or out < self.max_frames:
            ok, img = self.cap.read()
            if not ok or img is None or img.ndim != 3 or img.size == 0:
                self.bad_frames += 1
                fails += 1
                if fails >= self.reconnect_after:
                    if reconnects >= self.max_reconnects:
                        log.error("%s: link lost, giving up after %d reconnects", self.name,
                                  reconnects)
                        return
                    reconnects += 1
                    log.warning("%s: link lost, reconnecting (%d)", self.name, reconnects)
                    self.cap.release()
                    time.sleep(min(2.0**reconnects * 0.1, 5.0))
                    self.cap = cv2.VideoCapture(self.target)
                    fails = 0
                continue
            fails = 0
            yield Frame(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), out, time.monotonic() - t0,
                        f"{out:06d}", self.name)
            out += 1


def open_source(spec: str | int | Path, fps: float = 25.0, skip_bad: bool = False) -> Source:
    """Open a source from its description.

    - an integer or a string of digits → camera index;
    - ``rtsp://``, ``http(s)://``, … → network stream;
    - a folder → its image files (a folder holding a ``frames/`` subfolder reads that);
    - a file with a video extension → video.

    ``fps`` sets frame times for folders; ``skip_bad`` makes files lenient (see module doc).
    """
    if isinstance(spec, int) or (isinstance(spec, str) and spec.isdigit()):
        return StreamSource(int(spec))
    s = str(spec)
    if s.lower().startswith(_STREAM_PREFIXES):
        return StreamSource(s)
    p = Path(s)
    if p.is_dir():
        if (p / "frames").is_dir() and not list_frames(p):
            p = p / "frames"
        return FolderSource(p, fps=fps, skip_bad=skip_bad)
    if p.is_file():
        if p.suffix.lower() in IMAGE_EXTENSIONS:
            return _SingleImageSource(p)
        if p.suffix.lower() in VIDEO_EXTENSIONS:
            return VideoSource(p, skip_bad=skip_bad)
        raise SourceError(s, f"unsupported file type {p.suffix!r} (videos: "
                          f"{', '.join(sorted(VIDEO_EXTENSIONS))}; or a folder of images)")
    raise SourceError(s, "no such file or folder")


class _SingleImageSource(Source):
    """One image file as a one-frame source."""

    def __init__(self, path: Path):
        super().__init__()
        self.path = path
        self.name = path.name
        self._img = read_image(path)

    def __len__(self) -> int:
        return 1

    def __iter__(self) -> Iterator[Frame]:
        yield Frame(self._img, 0, 0.0, self.path.stem, self.name)
