"""The store's evidence images on disk: content-addressed by SHA-256, verified, written atomically,
with their thumbnail made once (:class:`ImageStore`, mixed into :class:`~.store.Store`)."""

from __future__ import annotations

import errno
import hashlib
import logging
import os
import secrets
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any

from sqlalchemy import text

from ..errors import InputError
from .images import (
    ImageInfo,
    check_image_thumb,
    decoded_bytes,
    image_header,
    own_thumbnail,
    thumbnail,
)
from .store_base import NotFound, StoreError, StoreFull, valid_sha256

__all__ = ["ImageStore", "FileCache"]

log = logging.getLogger(__name__)


def _nonempty(p: Path) -> bool:
    """A cached file that exists and is not empty (a thumbnail is written without fsync, so a
    power cut may leave an empty one: it is then made again)."""
    try:
        return p.stat().st_size > 0
    except OSError:
        return False


def fsync_dir(folder: Path) -> None:
    """Make a folder's entries (a rename into it) durable; a no-op where folders cannot be
    opened (Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except (PermissionError, IsADirectoryError):
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class FileCache:
    """Header metadata of image files this process stored or read (bounded, least recently
    used dropped first): the alarm upload then needs no file read for its images' rows. Image
    files are immutable (named by their SHA-256) and the station never deletes them."""

    def __init__(self, max_entries: int = 8192):
        self.max_entries = max_entries
        self._d: OrderedDict[str, dict[str, Any]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, sha: str) -> dict[str, Any] | None:
        with self._lock:
            v = self._d.get(sha)
            if v is not None:
                self._d.move_to_end(sha)
            return v

    def put(self, sha: str, info: dict[str, Any]) -> None:
        with self._lock:
            self._d[sha] = info
            self._d.move_to_end(sha)
            while len(self._d) > self.max_entries:
                self._d.popitem(last=False)


class ImageStore:
    """Image methods of the store (needs ``engine``, ``image_dir``, the limits and locks)."""

    engine: Any
    image_dir: Path
    max_image_bytes: int
    max_pixels: int
    max_decoded_bytes: int
    _thumb_lock: Any
    _decode: Any
    _files: FileCache

    def image_path(self, sha256: str) -> Path:
        """Where the image with this SHA-256 is (or would be) stored."""
        valid_sha256(sha256)
        return self.image_dir / sha256[:2] / sha256[2:]

    def put_image(self, data: bytes,
                  expect_sha256: str | None = None) -> tuple[str, ImageInfo, bool]:
        """Verify and store one evidence image; returns ``(sha256, info, created)``.

        Refused (nothing written) when larger than ``max_image_bytes``, not a decodable PNG/JPEG,
        not matching ``expect_sha256``, or the disk is full (:class:`StoreFull`).
        """
        if len(data) > self.max_image_bytes:
            raise InputError("image", f"{len(data)} bytes exceeds the {self.max_image_bytes} "
                             "byte limit")
        sha = hashlib.sha256(data).hexdigest()
        if expect_sha256 is not None and sha != expect_sha256:
            raise InputError("image", "content does not match its SHA-256 id")
        path = self.image_path(sha)
        if path.is_file():  # the same bytes (same SHA-256) were verified when first stored
            info = image_header(data)
            self._remember(sha, info, len(data))
            return sha, info, False
        with self._decode.take(decoded_bytes(image_header(data))):
            info, thumb = check_image_thumb(data, self.max_pixels, self.max_decoded_bytes)
        created = not path.exists()
        if created:
            self._write_file(path, data)
        if created and thumb is not None:
            try:  # best effort: a thumbnail lost here is made on its first request
                self._write_file(self.thumb_path(sha), thumb, sync=False)
            except StoreError as exc:
                log.warning("thumbnail of %s not cached: %s", sha, exc)
        # The ``images`` row is added by the alarm that references it (one commit per alarm,
        # not two); a file no alarm references is an orphan upload, harmless and reclaimable.
        self._remember(sha, info, len(data))
        return sha, info, created

    def _remember(self, sha: str, info: ImageInfo, size: int) -> None:
        self._files.put(sha, {"sha256": sha, "mime": info.mime, "width": info.width,
                              "height": info.height, "size": size})

    def _known_file(self, sha256: str) -> dict[str, Any] | None:
        """:meth:`_file_info` of an image this process stored or read before, when its file is
        still there (one ``stat``, no read); ``None`` when not known (call :meth:`_file_info`)."""
        info = self._files.get(sha256)
        if info is None:
            return None
        try:
            os.stat(self.image_path(sha256))
        except OSError:
            return None
        return info

    def _write_file(self, path: Path, data: bytes, sync: bool = True) -> None:
        """Write ``path`` atomically (temporary file, rename); ``sync``: fsync the file before
        the rename and its folder after it (and the image folder when the shard folder is new),
        so an acknowledged image survives a power cut, not only a crash (the evidence itself; a
        thumbnail is a cache, remade when lost, so it skips both)."""
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:
            if not self.image_dir.is_dir():
                raise FileNotFoundError(errno.ENOENT, "image folder is gone", str(self.image_dir))
            new_shard = not path.parent.is_dir()
            path.parent.mkdir(exist_ok=True)
            with open(tmp, "wb") as fh:
                fh.write(data)
                fh.flush()
                if sync:
                    os.fsync(fh.fileno())
            os.replace(tmp, path)
            if sync:
                fsync_dir(path.parent)
                if new_shard:
                    fsync_dir(self.image_dir)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            if exc.errno in (errno.ENOSPC, errno.EDQUOT):
                raise StoreFull(f"image store {self.image_dir} is full: {exc.strerror}") from exc
            raise StoreError(f"cannot write image to {self.image_dir}: "
                             f"{exc.strerror or exc}") from exc

    def thumb_path(self, sha256: str) -> Path:
        """Where the cached thumbnail of an image is."""
        valid_sha256(sha256)
        return self.image_dir / sha256[:2] / f"{sha256[2:]}.thumb.jpg"

    def thumbnail(self, sha256: str) -> Path:
        """The cached 160-pixel JPEG thumbnail of a stored image, made once (on upload, or on
        first request for images stored before thumbnails were cached; one at a time); a JPEG
        at most 160 pixels wide is its own thumbnail (the image's path)."""
        tp = self.thumb_path(sha256)
        if _nonempty(tp):
            return tp
        info = self._file_info(sha256)  # a header read, no decode
        if info is not None and own_thumbnail(ImageInfo(info["mime"], info["width"],
                                                        info["height"])):
            return self.image_path(sha256)
        with self._thumb_lock:
            if _nonempty(tp):  # made by another request meanwhile
                return tp
            try:
                data = self.image_path(sha256).read_bytes()
            except FileNotFoundError:
                raise NotFound("no such image") from None
            except OSError as exc:
                raise StoreError(f"cannot read image: {exc.strerror}") from exc
            with self._decode.take(decoded_bytes(image_header(data))):
                self._write_file(tp, thumbnail(data), sync=False)
        return tp

    def _file_info(self, sha256: str) -> dict[str, Any] | None:
        """Metadata of an uploaded image file from its header (it was verified on upload)."""
        path = self.image_path(sha256)
        try:
            with open(path, "rb") as fh:
                head = fh.read(65536)
            size = path.stat().st_size
        except FileNotFoundError:
            return None
        try:
            info = image_header(head)
        except InputError:
            return None
        self._remember(sha256, info, size)
        return {"sha256": sha256, "mime": info.mime, "width": info.width,
                "height": info.height, "size": size}

    def image_info(self, sha256: str) -> dict[str, Any] | None:
        """The metadata of one stored image, or ``None``."""
        valid_sha256(sha256)
        with self.engine.connect() as c:
            r = c.execute(text("SELECT mime, width, height, size FROM images WHERE sha256 = :s"),
                          {"s": sha256}).first()
        if r is None:
            return self._file_info(sha256)
        return {"sha256": sha256, "mime": r[0], "width": r[1], "height": r[2], "size": r[3]}
