"""``firesight methods``: list the detection methods and colour rules."""

from __future__ import annotations

import argparse

from ..methods.registry import method_names

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("methods", help="list detection methods (values of --method)")
    p.set_defaults(func=lambda args: print("\n".join(method_names())) or 0)
