"""Named evaluation protocols: the experiments behind the numbers in ``docs/``.

``firesight eval --protocol list`` lists them; ``firesight eval --protocol NAME [ARGS…]`` runs
one (``firesight eval --protocol NAME --help`` for its arguments). Each protocol is a
:class:`Protocol` in its own module; :data:`PROTOCOLS` maps its name to ``"module:attribute"``,
imported only when the protocol is used. Every protocol reads its labelled data through
:mod:`firesight.eval.datasets` and scores with :mod:`firesight.eval.metrics` (undefined ratios
are ``None``/``null``, printed as ``–``).
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ...errors import InputError

__all__ = ["Protocol", "PROTOCOLS", "protocol_names", "get_protocol", "run_protocol",
           "describe_protocols"]


@dataclass(frozen=True)
class Protocol:
    """One named experiment: its one-line description, its arguments and how it runs.

    ``add_arguments(parser)`` declares the protocol's own arguments; ``run(args)`` runs it and
    returns the exit code (it prints its results and writes any files it names).
    """

    name: str
    description: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    epilog: str = ""


PROTOCOLS: dict[str, str] = {
    "ir-boxes": "firesight.eval.protocols.ir_boxes:IR_BOXES",
    "ir-heldout-sites": "firesight.eval.protocols.ir_boxes:IR_HELDOUT_SITES",
    "ir-blobstats": "firesight.eval.protocols.ir_blobstats:PROTOCOL",
    "ir-uav-pixels": "firesight.eval.protocols.ir_uav:PROTOCOL",
    "registration-cv": "firesight.eval.protocols.registration:PROTOCOL",
    "registration-board": "firesight.eval.protocols.registration_board:PROTOCOL",
    "smoke-split": "firesight.eval.protocols.smoke_split:PROTOCOL",
    "motion-clips": "firesight.eval.protocols.motion:MOTION_CLIPS",
    "motion-warp": "firesight.eval.protocols.motion:MOTION_WARP",
    "motion-pan": "firesight.eval.protocols.motion:MOTION_PAN",
    "motion-breakdown": "firesight.eval.protocols.motion_breakdown:PROTOCOL",
    "fusion-triplets": "firesight.eval.protocols.fusion_triplets:PROTOCOL",
}
"""Protocol name → ``"module:attribute"`` of its :class:`Protocol`."""


def protocol_names() -> list[str]:
    return sorted(PROTOCOLS)


def get_protocol(name: str) -> Protocol:
    """The :class:`Protocol` called ``name``; :class:`~firesight.errors.InputError` if none."""
    if name not in PROTOCOLS:
        raise InputError("--protocol", f"unknown protocol {name!r} (known: "
                         f"{', '.join(protocol_names())}; `firesight eval --protocol list`)")
    module, _, attr = PROTOCOLS[name].partition(":")
    proto = getattr(importlib.import_module(module), attr)
    assert isinstance(proto, Protocol) and proto.name == name, PROTOCOLS[name]
    return proto


def describe_protocols() -> list[tuple[str, str]]:
    """``(name, one-line description)`` of every protocol, by name."""
    return [(n, get_protocol(n).description) for n in protocol_names()]


def parser_for(proto: Protocol) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"firesight eval --protocol {proto.name}",
                                description=proto.description, epilog=proto.epilog or None,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    proto.add_arguments(p)
    return p


def run_protocol(name: str, argv: Sequence[str] = ()) -> int:
    """Parse ``argv`` with the protocol's arguments and run it; ``list`` prints the protocols."""
    if name == "list":
        rows = describe_protocols()
        width = max(len(n) for n, _ in rows)
        for n, d in rows:
            print(f"{n:<{width}}  {d}")
        return 0
    proto = get_protocol(name)
    return int(proto.run(parser_for(proto).parse_args(list(argv))) or 0)
