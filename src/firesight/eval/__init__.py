"""Evaluation harness: dataset readers, metrics, the Dask runner and the report.

``firesight eval DATASET`` scores every registered method on every labelled clip it finds
(:mod:`.datasets`), with the scores of :mod:`.metrics`, running one task per method × clip on
Dask (:mod:`.runner`), and writes ``metrics.json``, ``report.md`` and ``report.html``
(:mod:`.report`), with typed results throughout (:mod:`.results`).
``firesight eval --protocol NAME`` runs one of the named experiments of :mod:`.protocols`
instead. This package is the only one that reads labelled data and computes scores. See
``docs/evaluation.md``.
"""
