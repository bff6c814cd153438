"""Evidence-image checks for uploads: the bytes must be a PNG or JPEG that really decodes, within
the size and pixel limits, before anything is stored.

The header is parsed first (width × height from PNG's IHDR or JPEG's SOF marker) so a small file
declaring a huge image (a "decompression bomb") is refused without decoding it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError

__all__ = ["ImageInfo", "check_image", "image_header", "encode_jpeg", "thumbnail", "MAX_PIXELS"]

MAX_PIXELS = 40_000_000
"""Largest accepted image in pixels (e.g. 8000 × 5000)."""

_PNG = b"\x89PNG\r\n\x1a\n"
_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


@dataclass(frozen=True)
class ImageInfo:
    """What an accepted upload is: MIME type and size in pixels."""

    mime: str
    width: int
    height: int


def _png_size(data: bytes) -> tuple[int, int]:
    if len(data) < 24 or data[12:16] != b"IHDR":
        raise InputError("image", "truncated PNG header")
    w, h = struct.unpack(">II", data[16:24])
    return w, h


def _jpeg_size(data: bytes) -> tuple[int, int]:
    i, n = 2, len(data)
    while i + 4 <= n:
        if data[i] != 0xFF:
            raise InputError("image", "corrupt JPEG marker stream")
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            i += 2
            continue
        (length,) = struct.unpack(">H", data[i + 2:i + 4])
        if marker in _SOF:
            if i + 9 > n:
                break
            h, w = struct.unpack(">HH", data[i + 5:i + 9])
            return w, h
        i += 2 + length
    raise InputError("image", "JPEG without a frame header")


def image_header(data: bytes) -> ImageInfo:
    """MIME type and size from the header alone (no decoding), or InputError."""
    if data.startswith(_PNG):
        return ImageInfo("image/png", *_png_size(data))
    if data.startswith(b"\xff\xd8\xff"):
        return ImageInfo("image/jpeg", *_jpeg_size(data))
    raise InputError("image", "not a PNG or JPEG file")


def check_image(data: bytes, max_pixels: int = MAX_PIXELS) -> ImageInfo:
    """Verify ``data`` is a decodable PNG or JPEG of at most ``max_pixels``.

    Raises :class:`~firesight.errors.InputError` naming the problem otherwise.
    """
    if data.startswith(_PNG):
        mime, (w, h) = "image/png", _png_size(data)
    elif data.startswith(b"\xff\xd8\xff"):
        mime, (w, h) = "image/jpeg", _jpeg_size(data)
    else:
        raise InputError("image", "not a PNG or JPEG file")
    if w <= 0 or h <= 0:
        raise InputError("image", f"invalid size {w}×{h}")
    if w * h > max_pixels:
        raise InputError("image", f"{w}×{h} exceeds the {max_pixels} pixel limit")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None or img.shape[1] != w or img.shape[0] != h:
        raise InputError("image", "does not decode")
    return ImageInfo(mime, w, h)


def encode_jpeg(rgb: np.ndarray, quality: int = 90) -> bytes:
    """uint8 RGB H×W×3 → JPEG bytes."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise InputError("image", "JPEG encoding failed")
    return buf.tobytes()


def thumbnail(data: bytes, width: int = 160) -> bytes:
    """A JPEG thumbnail ``width`` pixels wide of an accepted image."""
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError("image", "does not decode")
    h, w = img.shape[:2]
    if w > width:
        img = cv2.resize(img, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 80])
    return buf.tobytes()
