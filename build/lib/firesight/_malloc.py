"""Keep large NumPy temporaries off ``mmap`` (glibc only) — a 2× speed-up of the colour rules.

glibc serves allocations above ``M_MMAP_THRESHOLD`` (128 KiB at start) with fresh ``mmap`` pages
and returns them on free, so every frame-sized temporary costs a page fault per 4 KiB. Raising
the threshold and the trim threshold to 256 MiB makes them reuse heap memory instead. Measured on
``rule:lab-thesis`` at 400×256 on one core: 4.3 → 2.1 ms/frame. Set ``FIRESIGHT_NO_MALLOPT=1``
to leave the allocator alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_LIMIT = 256 * 1024 * 1024


def tune_allocator() -> bool:
    """Apply the settings above; True when they took effect (glibc Linux only)."""
    if os.environ.get("FIRESIGHT_NO_MALLOPT") or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    ok = mallopt(_M_MMAP_THRESHOLD, _LIMIT) == 1
    ok &= mallopt(_M_TRIM_THRESHOLD, _LIMIT) == 1
    return bool(ok)
