"""Learned detectors at run time: ONNX Runtime sessions of firesight model files (no PyTorch).

- :mod:`.model_file` — the model-file contract and its validation (:class:`ModelFileError`);
- :mod:`.runtime` — :class:`SegmentationModel`: frame → calibrated per-class probabilities.

The shipped model ``fire_smoke.onnx`` and its ``model_card.md``/``model_card.json`` live in this
package (training: ``firesight train detector``, :mod:`firesight.train`).
"""
