"""Image folders that hold frame sequences of several fixed cameras, told apart by file name.

FLAME-T sites (``thermal-boxes/<site>/images``) mix three cameras, named ``A35_<n>.jpeg``,
``Lepton_<n>.jpeg`` and ``Tau_<n>.jpeg`` with ``<n>`` the frame number. :func:`camera_frame`
splits a file stem into camera name and frame number, :func:`group_by_camera` groups a folder's
images by camera (used by ``firesight eval --protocol ir-boxes``), and
:func:`camera_sequences` additionally decides whether the groups *are* frame sequences (used by
the evaluation harness, ``docs/evaluation.md``).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

__all__ = [
    "FRAME_NAME",
    "MIN_SEQUENCE_FRAMES",
    "MIN_SEQUENCE_DENSITY",
    "camera_frame",
    "group_by_camera",
    "image_size",
    "camera_sequences",
]

FRAME_NAME = re.compile(r"^(?P<camera>.*?)[_-]?(?P<frame>\d+)$")
"""``<camera>[_-]<frame number>`` (a camera name ending in a digit needs the separator)."""

MIN_SEQUENCE_FRAMES = 2
"""Fewest frames a camera must have for its images to be a sequence."""

MIN_SEQUENCE_DENSITY = 0.5
"""A camera's frame numbers must cover at least this part of their range ``max − min + 1``."""


def camera_frame(stem: str) -> tuple[str, int] | None:
    """``(camera, frame number)`` of a file stem (``"A35_12"`` → ``("A35", 12)``), else None."""
    m = FRAME_NAME.match(stem)
    return (m.group("camera"), int(m.group("frame"))) if m else None


def _natural_key(s: str) -> list[object]:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", s)]


def group_by_camera(paths: Iterable[Path]) -> dict[str, list[Path]]:
    """Paths grouped by camera name (stems without a frame number under ``""``), each group in
    natural name order, groups in natural order of the camera name."""
    groups: dict[str, list[Path]] = {}
    for p in paths:
        cf = camera_frame(p.stem)
        groups.setdefault(cf[0] if cf else "", []).append(p)
    return {cam: sorted(ps, key=lambda p: _natural_key(p.name))
            for cam, ps in sorted(groups.items(), key=lambda kv: _natural_key(kv[0]))}


def image_size(path: Path) -> tuple[int, int] | None:
    """``(width, height)`` from the image file's header (not decoded), None if unreadable."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return im.size
    except (OSError, UnidentifiedImageError, ValueError):
        return None


def camera_sequences(paths: Iterable[Path]) -> dict[str, list[Path]] | None:
    """The images as per-camera frame sequences, or None when they are not sequences.

    They are sequences when every stem is ``<camera>[_-]<frame number>`` and, per camera, there
    are ≥ :data:`MIN_SEQUENCE_FRAMES` frames, the frame numbers are distinct and cover ≥
    :data:`MIN_SEQUENCE_DENSITY` of their range, and all images have one size (a camera does not
    change resolution; unreadable headers are ignored here and reported when read).
    Returns :func:`group_by_camera`'s groups (natural name order = frame order).
    """
    paths = list(paths)
    if not paths or any(camera_frame(p.stem) is None for p in paths):
        return None
    groups = group_by_camera(paths)
    for ps in groups.values():
        numbers = [camera_frame(p.stem)[1] for p in ps]  # type: ignore[index]
        if len(ps) < MIN_SEQUENCE_FRAMES or len(set(numbers)) != len(numbers):
            return None
        if len(numbers) < MIN_SEQUENCE_DENSITY * (max(numbers) - min(numbers) + 1):
            return None
        sizes = {image_size(p) for p in ps} - {None}
        if len(sizes) > 1:
            return None
    return groups
