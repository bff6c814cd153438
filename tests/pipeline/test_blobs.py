"""Blob counter: merging pieces within a gap (``[blobs] merge_gap``)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from firesight.pipeline.blobs import BOX_SUM_RADIUS, _grow, count_blobs


def test_merge_gap_joins_pieces_within_the_gap_and_keeps_their_own_pixels() -> None:
    from firesight.pipeline.blobs import label_blobs

    m = np.zeros((20, 40), bool)
    m[5:10, 5:10] = True    # A
    m[5:10, 13:16] = True   # B: 3 px of background between A and B (Chebyshev distance 4)
    m[5:10, 30:33] = True   # C: far away
    assert len(count_blobs(m)) == 3
    assert len(count_blobs(m, merge_gap=3)) == 3   # distance 4 > 3
    blobs, labels = label_blobs(m, merge_gap=5)
    assert len(blobs) == 2
    ab = blobs[0]
    assert ab.area == 25 + 15 and ab.bbox == (5, 5, 11, 5)
    assert ab.centroid == pytest.approx(((7 * 25 + 14 * 15) / 40, 7.0))
    assert ((labels > 0) == m).all()  # labels only on the mask's own pixels
    assert len(set(np.unique(labels[m]))) == 2


@given(arrays(np.bool_, (12, 15)), st.integers(0, 6))
def test_merge_gap_never_splits_and_zero_is_plain_labelling(m, gap) -> None:
    from firesight.pipeline.blobs import label_blobs

    plain, plain_labels = label_blobs(m)
    merged, labels = label_blobs(m, merge_gap=gap)
    assert sum(b.area for b in merged) == sum(b.area for b in plain) == int(m.sum())
    assert len(merged) <= len(plain)
    # every plain component lies inside one merged blob
    for b in plain:
        assert len(np.unique(labels[plain_labels == b.label])) == 1
    if gap == 0:
        assert [(b.area, b.bbox) for b in merged] == [(b.area, b.bbox) for b in plain]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(BOX_SUM_RADIUS, 90),
       st.sampled_from([1.0, 0.999, 0.99, 0.5]))
def test_large_gaps_grow_by_box_sums_exactly_like_the_dilation(seed, r, density) -> None:
    """``_grow`` for large radii (box sums) gives the pixels of the square dilation, also at
    the image border and on an empty mask."""
    rng = np.random.default_rng(seed)
    m = (rng.random((rng.integers(40, 200), rng.integers(40, 200))) > density).astype(np.uint8)
    want = cv2.dilate(m, np.ones((2 * r + 1, 2 * r + 1), np.uint8))
    assert np.array_equal(_grow(m, r), want)
