"""Output sinks; each is a context manager so outputs are flushed however a run ends.

- :class:`JsonlSink` — ``detections.jsonl``, one record per input frame (schema in the README),
  flushed line by line.
- :class:`MaskSink` — ``masks/<frame name>.png``, 255 = detected, frame-sized.
- :class:`VideoSink` — ``annotated.mp4`` with :func:`~firesight.io.draw.annotate` overlays.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import IO, Any

import cv2
import numpy as np

from ..errors import SourceError
from ..types import FrameResult
from .draw import annotate

__all__ = ["Sink", "JsonlSink", "MaskSink", "VideoSink", "write_png"]


def write_png(path: Path, image: np.ndarray) -> None:
    """Write a PNG atomically (temp file + rename), RGB or single channel."""
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise SourceError(str(path), "PNG encoding failed")
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(buf.tobytes())
    os.replace(tmp, path)


class Sink:
    """Base sink: ``write(result)`` per frame, ``close()`` once."""

    def write(self, result: FrameResult) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:
        """Flush and release."""

    def __enter__(self) -> Sink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class JsonlSink(Sink):
    """One JSON object per frame; ``extra(result)`` may add keys to each record."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: IO[str] | None = self.path.open("w", encoding="utf-8")

    def write(self, result: FrameResult) -> None:
        self.write_record(result.to_json())

    def write_record(self, record: dict[str, Any]) -> None:
        assert self._fh is not None, "sink closed"
        self._fh.write(json.dumps(record, separators=(",", ":")) + "\n")
        self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


class MaskSink(Sink):
    """``<dir>/<frame name>.png`` per frame, 255 where the final mask is set."""

    def __init__(self, folder: str | Path, stage: str | None = None):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.stage = stage

    def write(self, result: FrameResult) -> None:
        mask = result.mask if self.stage is None else result.stages[self.stage]
        write_png(self.folder / f"{result.frame.name}.png", mask.astype(np.uint8) * 255)


class VideoSink(Sink):
    """Annotated MP4 (``mp4v`` codec) at the source's frame rate; opened on the first frame."""

    def __init__(self, path: str | Path, fps: float = 25.0):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self._writer: cv2.VideoWriter | None = None
        self._size: tuple[int, int] | None = None

    def write(self, result: FrameResult) -> None:
        img = annotate(result)
        h, w = img.shape[:2]
        if self._writer is None:
            self._size = (w, h)
            self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"),
                                           self.fps, self._size)
            if not self._writer.isOpened():
                raise SourceError(str(self.path), "cannot open video writer (mp4v)")
        if (w, h) != self._size:
            img = cv2.resize(img, self._size)
        self._writer.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
