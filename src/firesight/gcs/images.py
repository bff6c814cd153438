"""Evidence-image checks for uploads: the bytes must be a PNG or JPEG that really decodes, within
the size and pixel limits, before anything is stored.

The header is parsed first (width × height, channels and bit depth from PNG's IHDR or JPEG's SOF
marker) so a small file declaring a huge image (a "decompression bomb") is refused without decoding
it: by pixels *and* by decoded bytes (a 16-bit RGBA PNG takes 8 bytes a pixel, not 3). The
thumbnail is made from the same decode, once, at upload.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError

__all__ = ["ImageInfo", "check_image", "check_image_thumb", "image_header", "decoded_bytes",
           "encode_jpeg", "thumbnail", "own_thumbnail", "MAX_PIXELS", "MAX_DECODED_BYTES",
           "THUMB_WIDTH", "ByteBudget"]

MAX_PIXELS = 40_000_000
"""Largest accepted image in pixels (e.g. 8000 × 5000)."""

MAX_DECODED_BYTES = 128 * 1024 * 1024
"""Largest accepted image in decoded bytes (width × height × channels × bytes per sample)."""

THUMB_WIDTH = 160
"""Width of the cached thumbnails in pixels."""

_PNG_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}  # colour type → decoded channels (palette → RGB)

_PNG = b"\x89PNG\r\n\x1a\n"
_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


@dataclass(frozen=True)
class ImageInfo:
    """What an accepted upload is: MIME type and size in pixels."""

    mime: str
    width: int
    height: int
    channels: int = 3
    bits: int = 8


def _png_size(data: bytes) -> tuple[int, int, int, int]:
    if len(data) < 26 or data[12:16] != b"IHDR":
        raise InputError("image", "truncated PNG header")
    w, h = struct.unpack(">II", data[16:24])
    bits, colour = data[24], data[25]
    if colour not in _PNG_CHANNELS:
        raise InputError("image", f"PNG colour type {colour} is invalid")
    return w, h, _PNG_CHANNELS[colour], 16 if bits == 16 else 8


def _jpeg_size(data: bytes) -> tuple[int, int, int, int]:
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
            if i + 10 > n:
                break
            bits = data[i + 4]
            h, w = struct.unpack(">HH", data[i + 5:i + 9])
            return w, h, max(1, data[i + 9]), 16 if bits > 8 else 8
        i += 2 + length
    raise InputError("image", "JPEG without a frame header")


def image_header(data: bytes) -> ImageInfo:
    """MIME type and size from the header alone (no decoding), or InputError."""
    if data.startswith(_PNG):
        return ImageInfo("image/png", *_png_size(data))
    if data.startswith(b"\xff\xd8\xff"):
        return ImageInfo("image/jpeg", *_jpeg_size(data))
    raise InputError("image", "not a PNG or JPEG file")


def decoded_bytes(info: ImageInfo) -> int:
    """Bytes the full image takes decoded: width × height × channels × bytes per sample."""
    return info.width * info.height * info.channels * (info.bits // 8)


def _checked_header(data: bytes, max_pixels: int, max_decoded: int) -> ImageInfo:
    info = image_header(data)
    w, h = info.width, info.height
    if w <= 0 or h <= 0:
        raise InputError("image", f"invalid size {w}×{h}")
    if w * h > max_pixels:
        raise InputError("image", f"{w}×{h} exceeds the {max_pixels} pixel limit")
    nbytes = decoded_bytes(info)
    if nbytes > max_decoded:
        raise InputError("image", f"{w}×{h}×{info.channels} at {info.bits} bits decodes to "
                         f"{nbytes} bytes, over the {max_decoded} byte limit")
    return info


def own_thumbnail(info: ImageInfo, width: int = THUMB_WIDTH) -> bool:
    """True when an image is its own thumbnail: a JPEG no wider than ``width`` (a UAV's evidence
    crop usually is; re-encoding it would cost a JPEG encode and a file per alarm and only
    lose quality)."""
    return info.mime == "image/jpeg" and info.width <= width


def check_image_thumb(data: bytes, max_pixels: int = MAX_PIXELS,
                      max_decoded: int = MAX_DECODED_BYTES) -> tuple[ImageInfo, bytes | None]:
    """Verify ``data`` is a decodable PNG or JPEG within ``max_pixels`` and ``max_decoded``
    bytes (checked from the header, before decoding) and return its JPEG thumbnail, made from
    the same single decode (``None`` when the image is its :func:`own_thumbnail`).

    Raises :class:`~firesight.errors.InputError` naming the problem otherwise.
    """
    info = _checked_header(data, max_pixels, max_decoded)
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None or img.shape[1] != info.width or img.shape[0] != info.height:
        raise InputError("image", "does not decode")
    thumb = None if own_thumbnail(info) else _thumb_of(img, THUMB_WIDTH)
    del img
    return info, thumb


def check_image(data: bytes, max_pixels: int = MAX_PIXELS,
                max_decoded: int = MAX_DECODED_BYTES) -> ImageInfo:
    """Verify ``data`` (see :func:`check_image_thumb`); returns what it is."""
    return check_image_thumb(data, max_pixels, max_decoded)[0]


class ByteBudget:
    """At most ``budget`` decoded bytes in flight at once: ``with budget.take(n):`` waits until
    ``n`` more fit (one request larger than the budget runs alone). Many small evidence images
    decode concurrently; two of the largest accepted images do not, so the server's memory is
    bounded by the budget, not by the number of concurrent uploads."""

    def __init__(self, budget: int):
        import threading

        self.budget = int(budget)
        self.used = 0
        self._cv = threading.Condition()

    class _Held:
        def __init__(self, owner: ByteBudget, n: int):
            self.owner, self.n = owner, n

        def __enter__(self) -> None:
            o = self.owner
            with o._cv:
                o._cv.wait_for(lambda: o.used == 0 or o.used + self.n <= o.budget)
                o.used += self.n

        def __exit__(self, *exc: object) -> None:
            o = self.owner
            with o._cv:
                o.used -= self.n
                o._cv.notify_all()

    def take(self, n: int) -> ByteBudget._Held:
        return ByteBudget._Held(self, max(1, int(n)))


def encode_jpeg(rgb: np.ndarray, quality: int = 90) -> bytes:
    """uint8 RGB H×W×3 → JPEG bytes."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise InputError("image", "JPEG encoding failed")
    return buf.tobytes()


def thumbnail(data: bytes, width: int = THUMB_WIDTH) -> bytes:
    """A JPEG thumbnail ``width`` pixels wide of an accepted image."""
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError("image", "does not decode")
    return _thumb_of(img, width)


def _thumb_of(img: np.ndarray, width: int) -> bytes:
    h, w = img.shape[:2]
    if w > width:
        img = cv2.resize(img, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 80])
    return buf.tobytes()
