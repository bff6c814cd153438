"""``firesight`` command line: one sub-command per module in :data:`COMMANDS`.

Each module exposes ``register(subparsers)`` that adds its parser and sets ``func(args) -> int``.
Errors firesight raises on purpose print as one line (``firesight: error: …``) with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from .. import __version__
from ..errors import FiresightError

__all__ = ["main", "COMMANDS"]

COMMANDS = [
    "detect", "demo", "simulate", "eval", "batch", "gcs", "calibrate", "train_smoke", "bench",
    "methods",
    "train_ir",  # `firesight train-ir` (issue 14; to become `firesight train ir`)
]
"""Sub-command modules of :mod:`firesight.cli`, in help order."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="firesight",
        description="Forest-fire detection from UAV video (visible, infrared, smoke).",
    )
    parser.add_argument("--version", action="version", version=f"firesight {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``firesight`` command; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    level = [logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except FiresightError as exc:
        print(f"firesight: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("firesight: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
