"""The sparse path of :func:`firesight.pipeline.blobs.blob_labels` equals
``cv2.connectedComponentsWithStats`` value for value (labels, boxes, areas, centroids and the
background row)."""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.pipeline import blobs


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 48), st.integers(1, 48),
       st.sampled_from([0.0, 0.5, 0.9, 0.97, 0.995, 1.0]), st.sampled_from([4, 8]),
       st.booleans())
def test_sparse_blob_stats_equal_opencv(seed, h, w, density, connectivity, full_rows):
    rng = np.random.default_rng(seed)
    mask = rng.random((h, w)) > density
    if full_rows and h > 2:  # whole foreground rows/columns: the background box shrinks
        mask[0] = True
        mask[:, -1] = True
    ref = cv2.connectedComponentsWithStats(mask.view(np.uint8), connectivity=connectivity,
                                           ltype=cv2.CV_32S)
    idx = np.flatnonzero(mask)
    if 0 < len(idx) < mask.size:
        got = blobs._sparse_stats(mask.view(np.uint8), idx, connectivity)
        assert got[0] == ref[0]
        for a, b in zip(got[1:], ref[1:], strict=True):
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)
    out = blobs.blob_labels(mask, connectivity)  # either path: the same answer
    assert out[0] == ref[0]
    for a, b in zip(out[1:], ref[1:], strict=True):
        np.testing.assert_array_equal(a, b)


def test_sparse_path_taken_on_a_large_sparse_mask(monkeypatch):
    mask = np.zeros((512, 640), bool)
    mask[100:110, 200:230] = True
    mask[300, 5] = mask[511, 639] = True
    calls = []
    real = blobs._sparse_stats
    monkeypatch.setattr(blobs, "_sparse_stats", lambda *a: calls.append(1) or real(*a))
    out = blobs.blob_labels(mask)
    ref = cv2.connectedComponentsWithStats(mask.view(np.uint8), connectivity=8,
                                           ltype=cv2.CV_32S)
    assert calls and out[0] == ref[0] == 4
    for a, b in zip(out[1:], ref[1:], strict=True):
        np.testing.assert_array_equal(a, b)
