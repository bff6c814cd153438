"""Tests of :mod:`firesight.eval.datasets`, one module per layout."""


def items(clip, plane="visible"):  # noqa: ANN001, ANN201
    return list(clip.samples(plane))
