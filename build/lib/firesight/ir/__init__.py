"""Infrared fire detection (spec §5): thermal input, Otsu hot objects (44)–(50), the
Lucas–Kanade motion rule on hot pixels (51)–(54) and the ``ir`` detector.

Submodules: :mod:`.thermal` (reading and normalising thermal frames, paired visible+IR sources),
:mod:`.hot` (α mask, β hot image), :mod:`.motion_rule` ((51)–(54)), :mod:`.detector` (method
``ir``), :mod:`.config` (the ``[ir]`` and ``[fusion]`` config sections), :mod:`.evaluate`.
This package module imports nothing heavy on purpose.
"""
