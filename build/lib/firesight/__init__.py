"""firesight — forest-fire detection from UAVs (visible, infrared, fusion, smoke, mission).

See the README for the command line; the main entry points of the API are
:func:`firesight.methods.make_detector`, :func:`firesight.io.open_source` and the colour rules in
:mod:`firesight.color`.
"""

from ._malloc import tune_allocator

__version__ = "0.1.0"

tune_allocator()
