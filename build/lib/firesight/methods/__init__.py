"""Every ``--method``: one module per family, and the registry of names.

- :mod:`.colour` — ``rule:<name>`` and ``colour`` (flame-colour layer, spec §2);
- :mod:`.visible` — ``visible`` (thesis two-layer detector, §2–§4), ``visible-plus``,
  ``visible-plus-lab``;
- :mod:`.ir` — ``ir`` and ``ir-otsu`` (§5); :mod:`.ir_plus` — ``ir-plus``;
- :mod:`.smoke` — ``smoke``, ``smoke-fixed``, ``smoke-otsu`` (§7);
- :mod:`.fusion` — ``fusion`` (§6); :mod:`.combined` — ``A+B``;
- :mod:`.registry` — name → factory.
"""

from .registry import METHODS, make_detector, method_names, register_method

__all__ = ["METHODS", "make_detector", "method_names", "register_method"]
