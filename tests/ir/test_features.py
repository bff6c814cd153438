"""Candidate features of ``ir-learned`` agree with a brute-force computation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.flow.lucas_kanade import lucas_kanade_dense
from firesight.ir.features import (
    FEATURE_NAMES,
    RADII,
    candidate_features,
    find_candidates,
    ring_scores,
)
from firesight.ir.motion_rule import motion_rule
from firesight.ir.spots import local_background, spot_score

COL = {n: i for i, n in enumerate(FEATURE_NAMES)}


def _scene(rng: np.random.Generator, h: int = 64, w: int = 80) -> np.ndarray:
    a = rng.integers(40, 70, (h, w)).astype(np.uint8)
    for _ in range(5):
        y, x = rng.integers(4, h - 8), rng.integers(4, w - 8)
        s = rng.integers(1, 5)
        a[y:y + s, x:x + s] = rng.integers(120, 255)
    return a


def _brute_ring(a: np.ndarray, r: int) -> np.ndarray:
    h, w = a.shape
    p = np.pad(a.astype(int), 2 * r, mode="edge")
    out = np.zeros((h, w), int)
    for y in range(h):
        for x in range(w):
            win = p[y:y + 4 * r + 1, x:x + 4 * r + 1].copy()
            win[r:3 * r + 1, r:3 * r + 1] = -1  # inner square |dy|, |dx| ≤ r is not the ring
            out[y, x] = max(0, int(a[y, x]) - win.max())
    return out


def test_ring_scores_match_brute_force_and_spot_score(rng):
    a = _scene(rng, 24, 30)
    rings = ring_scores(a)
    assert rings.shape == (len(RADII), *a.shape)
    for k, r in enumerate(RADII[:3]):
        np.testing.assert_array_equal(rings[k], _brute_ring(a, r))
    np.testing.assert_array_equal(rings.max(0), spot_score(a))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_features_agree_with_brute_force(seed):
    rng = np.random.default_rng(seed)
    a = _scene(rng)
    prev = _scene(rng)
    hist = [_scene(rng), prev]
    past = [rng.random(a.shape) < 0.05, rng.random(a.shape) < 0.05]
    rings = ring_scores(a)
    cands = find_candidates(rings.max(0), 20.0, 0.5)
    bg, dev = local_background(a, 64, 8)
    flow = lucas_kanade_dense(prev, a, 7, "gaussian", 1e-4, mask=cands.mask)
    f = candidate_features(a, cands, rings, (bg, dev, 8), hist, past, flow)
    assert f.shape == (cands.n, len(FEATURE_NAMES))
    stack = np.stack([*hist, a]).astype(float)
    tstd = stack.std(axis=0)
    for i in range(cands.n):
        m = cands.labels == i + 1
        ys, xs = np.nonzero(m)
        w = xs.max() - xs.min() + 1
        h = ys.max() - ys.min() + 1
        assert f[i, COL["area"]] == m.sum()
        assert (f[i, COL["box_w"]], f[i, COL["box_h"]]) == (w, h)
        assert f[i, COL["fill"]] == pytest.approx(m.sum() / (w * h))
        assert f[i, COL["peak"]] == a[m].max()
        assert f[i, COL["mean"]] == pytest.approx(a[m].mean())
        for k, r in enumerate(RADII):
            assert f[i, COL[f"ring_{r}"]] == rings[k][m].max()
        assert f[i, COL["background"]] == bg[ys // 8, xs // 8].min()
        assert f[i, COL["spread"]] == dev[ys // 8, xs // 8].max()
        assert f[i, COL["flicker"]] == pytest.approx(tstd[m].mean(), rel=1e-4)
        assert f[i, COL["diff"]] == pytest.approx(np.abs(a[m].astype(float) - prev[m]).mean())
        assert f[i, COL["persistence"]] == pytest.approx(
            np.mean([bool((pm & m).any()) for pm in past]))
        assert f[i, COL["lk_valid"]] == pytest.approx((flow.valid & m).sum() / m.sum())
    best = [max(rings[k][cands.labels == i + 1].max() for k in range(len(RADII)))
            for i in range(cands.n)]
    peaks = [a[cands.labels == i + 1].max() for i in range(cands.n)]
    for i in range(cands.n):
        assert f[i, COL["score_rank"]] == sum(b > best[i] for b in best)
        assert f[i, COL["peak_rank"]] == sum(p > peaks[i] for p in peaks)
        assert f[i, COL["score_ratio"]] == pytest.approx(best[i] / max(best))
        assert f[i, COL["peak_below_best"]] == max(peaks) - peaks[i]
        assert f[i, COL["frame_pixels"]] == pytest.approx(np.log10(64 * 80))
    # the LK statistics are the thesis's (51), (53) per candidate, circular variant
    res = motion_rule(cands.mask, flow, "circular", "blob")
    for i in range(cands.n):
        m = cands.labels == i + 1
        j = int(np.bincount(res.labels[m]).argmax())
        if res.stats.k[j] >= 2:
            assert f[i, COL["lk_dir_var"]] == pytest.approx(res.stats.b_k[j], rel=1e-4, abs=1e-6)
            assert f[i, COL["lk_speed"]] == pytest.approx(res.stats.c_k[j], rel=1e-4, abs=1e-6)
            assert f[i, COL["lk_speed_var"]] == pytest.approx(res.stats.e_k[j], rel=1e-3,
                                                              abs=1e-6)
        else:
            assert np.isnan(f[i, COL["lk_dir_var"]])


def test_temporal_features_missing_without_history(rng):
    a = _scene(rng)
    rings = ring_scores(a)
    cands = find_candidates(rings.max(0), 20.0)
    assert cands.n > 0
    f = candidate_features(a, cands, rings, (*local_background(a), 8))
    for name in ("flicker", "diff", "persistence", "lk_dir_var", "lk_speed", "lk_valid"):
        assert np.isnan(f[:, COL[name]]).all()
    assert not np.isnan(f[:, COL["peak"]]).any()


def test_no_candidates_gives_empty_table():
    a = np.full((32, 32), 90, np.uint8)
    rings = ring_scores(a)
    cands = find_candidates(rings.max(0), 10.0)
    assert cands.n == 0
    assert candidate_features(a, cands, rings, (*local_background(a), 8)).shape == (
        0, len(FEATURE_NAMES))
