"""Masked dense LK: the tiled crops of ``_masked_sums`` give the same sums, bit for bit, as
filtering the pixels' bounding box (``_box_sums``, the reference: what the masked solve always
did) — interior tiles, tiles at each edge and corner, the right-hand strip; and the masked
solve equals the full-frame one wherever the box is the whole frame."""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.flow import lucas_kanade as lk


def _pair(rng, h, w):
    i0 = cv2.GaussianBlur(rng.integers(0, 256, (h, w)).astype(np.uint8), (5, 5), 0)
    i1 = np.clip(i0.astype(int) + rng.integers(-4, 5, (h, w)), 0, 255).astype(np.uint8)
    return i0, i1


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**31 - 1), st.one_of(st.integers(20, 80), st.integers(100, 260)),
       st.one_of(st.integers(20, 130), st.integers(200, 400)),
       st.sampled_from([0.0003, 0.001, 0.002, 0.02, 0.2]), st.sampled_from([3, 5, 7]),
       st.sampled_from(["gaussian", "box"]), st.booleans())
def test_tiled_sums_equal_bounding_box_sums(seed, h, w, density, window, weighting, edges):
    rng = np.random.default_rng(seed)
    i0, i1 = _pair(rng, h, w)
    mask = rng.random((h, w)) < density
    if edges:  # pixels on every edge and in every corner
        mask[0, rng.integers(w)] = mask[-1, rng.integers(w)] = True
        mask[rng.integers(h), 0] = mask[rng.integers(h), -1] = True
        mask[0, 0] = mask[0, -1] = mask[-1, 0] = mask[-1, -1] = True
    mask[rng.integers(h), rng.integers(w)] = True
    gidx = np.flatnonzero(mask)
    a, b = (lk._as_float(i, "i") for i in (i0, i1))
    fast = lk._masked_sums(a, b, gidx, window, weighting)
    ref = lk._box_sums(a, b, gidx, window, weighting)
    for k, (x, y) in enumerate(zip(fast, ref, strict=True)):
        np.testing.assert_array_equal(x, y, err_msg=f"sum {k}")
    part = lk.lucas_kanade_dense(i0, i1, window, weighting, mask=mask)
    assert not part.valid[~mask].any() and not part.u[~mask].any()


def test_tiles_are_used_and_match_the_full_frame_when_the_box_is_the_frame(monkeypatch):
    rng = np.random.default_rng(1)
    i0, i1 = _pair(rng, 240, 320)
    mask = np.zeros(i0.shape, bool)
    mask[[0, 5, 120, 239, 239, 60, 100], [0, 319, 160, 3, 319, 0, 280]] = True
    calls = []
    real = lk.structure_sums
    monkeypatch.setattr(lk, "structure_sums", lambda *a: calls.append(a[0].shape) or real(*a))
    part = lk.lucas_kanade_dense(i0, i1, mask=mask)
    assert len(calls) == 3  # the tiles side by side, the left-edge crops, the right strip
    monkeypatch.setattr(lk, "structure_sums", real)
    full = lk.lucas_kanade_dense(i0, i1)  # box = whole frame (width 320, whole SIMD blocks)
    for name in ("u", "v", "valid", "min_eig"):
        np.testing.assert_array_equal(getattr(part, name)[mask], getattr(full, name)[mask])
