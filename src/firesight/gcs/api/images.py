"""Evidence images: ``PUT`` (uav token, checked, content-addressed) and ``GET`` (original or the
cached thumbnail)."""

from __future__ import annotations

import asyncio
import os
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import FileResponse, JSONResponse

from ..schemas import ImageAck, Problem
from ..store import NotFound, StoreError
from .deps import Reader, Sha, Uav, store_of

router = APIRouter(prefix="/api/v1/images")
_ERRS: dict[int | str, dict[str, Any]] = {
    401: {"model": Problem}, 403: {"model": Problem}, 422: {"model": Problem},
    413: {"model": Problem}, 503: {"model": Problem}, 507: {"model": Problem}}


@router.put("/{sha256}", tags=["upload"], response_model=ImageAck, responses=_ERRS,
            openapi_extra={"requestBody": {"required": True, "content": {
                "image/jpeg": {"schema": {"type": "string", "format": "binary"}},
                "image/png": {"schema": {"type": "string", "format": "binary"}}}}})
async def put_image(sha256: Sha, request: Request, who: Uav) -> Any:
    """Upload one evidence image under its SHA-256 (idempotent; checked to be an image within
    the byte, pixel and decoded-size limits; its thumbnail is made once, here)."""
    store = store_of(request)
    limit = store.max_image_bytes
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        return JSONResponse({"detail": f"image larger than {limit} bytes"}, status_code=413)
    buf = bytearray()
    async for chunk in request.stream():
        buf += chunk
        if len(buf) > limit:
            return JSONResponse({"detail": f"image larger than {limit} bytes"}, status_code=413)
    sha, info, created = await asyncio.to_thread(store.put_image, bytes(buf), sha256)
    return JSONResponse(ImageAck(sha256=sha, mime=info.mime, width=info.width,
                                 height=info.height, created=created).model_dump(),
                        status_code=201 if created else 200)


def _readable(path: os.PathLike[str]) -> None:
    try:
        with open(path, "rb"):
            pass
    except FileNotFoundError:
        raise NotFound("no such image") from None
    except OSError as exc:
        raise StoreError(f"image not readable: {exc.strerror}") from exc


@router.get("/{sha256}", tags=["read"], response_class=FileResponse,
            responses={404: {"model": Problem}, 503: {"model": Problem}})
async def get_image(sha256: Sha, request: Request, _r: Reader,
                    thumb: Annotated[bool, Query()] = False) -> Any:
    """An evidence image (``?thumb=true``: its cached 160-pixel-wide JPEG)."""
    store = store_of(request)
    info = await asyncio.to_thread(store.image_info, sha256)
    if info is None:
        raise NotFound("no such image")
    headers = {"Cache-Control": "public, max-age=31536000, immutable"}
    if thumb:
        tp = await asyncio.to_thread(store.thumbnail, sha256)
        _readable(tp)
        return FileResponse(tp, media_type="image/jpeg", headers=headers)
    path = store.image_path(sha256)
    _readable(path)
    return FileResponse(path, media_type=info["mime"], headers=headers)
