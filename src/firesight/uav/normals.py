"""Standard normal draws in blocks, handed out as Python floats in the generator's order.

The simulator's noise processes (sensors, turbulence) need a few normals per physics step; a
NumPy call per step costs more than the arithmetic, and NumPy scalars are slower than floats.
:class:`NormalStream` draws ``block`` at a time and hands them out in sequence. NumPy's
``Generator.standard_normal`` fills its output one value after the other from the bit stream,
so ``k`` values taken here are exactly the ``k`` values that ``standard_normal(k)`` would have
returned at that point (tests/uav/test_normals.py) — only the generator's state *after* a run
differs (it has drawn up to one block ahead), so a stream must own its generator.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NormalStream"]


class NormalStream:
    """Sequential standard normals from ``rng`` (which this stream then owns)."""

    def __init__(self, rng: np.random.Generator, block: int = 4096):
        self.rng = rng
        self.block = int(block)
        self._buf: list[float] = []
        self._i = 0

    def take(self, k: int) -> list[float]:
        """The next ``k`` normals (as ``rng.standard_normal(k).tolist()`` would give)."""
        i = self._i
        j = i + k
        buf = self._buf
        if j > len(buf):
            buf = self._buf = buf[i:] + self.rng.standard_normal(max(self.block, k)).tolist()
            i, j = 0, k
        self._i = j
        return buf[i:j]
