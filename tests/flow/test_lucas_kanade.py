"""Lucas–Kanade (8)–(9): known translations, ill-conditioned pixels flagged, bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from firesight.errors import InputError
from firesight.flow.lucas_kanade import lucas_kanade_dense, lucas_kanade_sparse, solve_2x2


def textured(h: int = 200, w: int = 240, seed: int = 0, blur: float = 2.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.random((h + 40, w + 40)).astype(np.float32), (0, 0), blur)
    return (img - img.min()) / (img.max() - img.min())


def shifted(base: np.ndarray, dx: float, dy: float) -> tuple[np.ndarray, np.ndarray]:
    h, w = base.shape
    m = np.float32([[1, 0, dx], [0, 1, dy]])
    moved = cv2.warpAffine(base, m, (w, h), flags=cv2.INTER_CUBIC)
    return base[20:-20, 20:-20], moved[20:-20, 20:-20]


@pytest.mark.parametrize("weighting", ["box", "gaussian"])
def test_dense_recovers_subpixel_translation(weighting):
    i0, i1 = shifted(textured(), 0.6, -0.4)
    f = lucas_kanade_dense(i0, i1, window=7, weighting=weighting, iterations=3)
    inner = f.valid[10:-10, 10:-10]
    assert inner.mean() > 0.9
    assert np.median(f.u[10:-10, 10:-10][inner]) == pytest.approx(0.6, abs=0.03)
    assert np.median(f.v[10:-10, 10:-10][inner]) == pytest.approx(-0.4, abs=0.03)
    # one classic step is biased but in the right direction and size
    g = lucas_kanade_dense(i0, i1, window=7, weighting=weighting)
    assert np.median(g.u[g.valid]) == pytest.approx(0.6, abs=0.15)


def test_pyramid_recovers_large_translation():
    i0, i1 = shifted(textured(), 3.2, -2.1)
    f = lucas_kanade_dense(i0, i1, window=9, levels=4, iterations=2)
    inner = f.valid[15:-15, 15:-15]
    assert np.median(f.u[15:-15, 15:-15][inner]) == pytest.approx(3.2, abs=0.1)
    assert np.median(f.v[15:-15, 15:-15][inner]) == pytest.approx(-2.1, abs=0.1)
    single = lucas_kanade_dense(i0, i1, window=9)
    assert abs(np.median(single.u[single.valid]) - 3.2) > 0.5  # one level cannot


def test_flat_region_and_straight_edge_get_no_flow():
    img = textured(160, 200)
    img[:, 130:] = 0.5  # flat right part (of the 240-wide padded image)
    i0, i1 = shifted(img, 0.5, 0.0)
    f = lucas_kanade_dense(i0, i1, window=7)
    flat = np.s_[:, 120:]
    assert not f.valid[flat].any()
    assert (f.u[flat] == 0).all() and (f.v[flat] == 0).all()
    assert np.isfinite(f.u).all() and np.isfinite(f.v).all()
    assert f.valid[:, 10:80].mean() > 0.9
    # vertical stripes: gradient only along x → aperture problem, rank-1 matrix → flagged
    x = np.arange(200, dtype=np.float32)
    stripes = np.tile(0.5 + 0.4 * np.sin(x / 3.0), (150, 1))
    f2 = lucas_kanade_dense(stripes, np.roll(stripes, 1, axis=1), window=7)
    assert not f2.valid.any()


def test_mask_solves_only_there_with_identical_values():
    i0, i1 = shifted(textured(), 0.3, 0.2)
    full = lucas_kanade_dense(i0, i1)
    mask = np.zeros(i0.shape, bool)
    mask[40:90, 50:120] = True
    part = lucas_kanade_dense(i0, i1, mask=mask)
    assert not part.valid[~mask].any()
    np.testing.assert_allclose(part.u[mask], full.u[mask], atol=1e-6)
    np.testing.assert_array_equal(part.valid[mask], full.valid[mask])


def test_solve_2x2_known_answer():
    # [[2, 1], [1, 3]] [u, v] = -[sxt, syt] with u = 1, v = -2 → sxt = -(2 - 2) = 0, syt = 5
    a = np.array([2.0], np.float32)
    b = np.array([1.0], np.float32)
    c = np.array([3.0], np.float32)
    u, v, valid, lam = solve_2x2(a, b, c, np.array([0.0], np.float32),
                                 np.array([5.0], np.float32), 1e-3)
    assert valid[0] and u[0] == pytest.approx(1.0) and v[0] == pytest.approx(-2.0)
    assert lam[0] == pytest.approx((5 - np.sqrt(5)) / 2, rel=1e-5)


def test_sparse_recovers_translation():
    i0, i1 = shifted(textured(), 2.5, 1.5)
    ys, xs = np.mgrid[30:170:20, 30:210:20]
    pts = np.stack([xs.ravel(), ys.ravel()], 1)
    s = lucas_kanade_sparse((i0 * 255).astype(np.uint8), (i1 * 255).astype(np.uint8), pts)
    assert s.valid.mean() > 0.9
    np.testing.assert_allclose(np.median(s.flow[s.valid], axis=0), [2.5, 1.5], atol=0.1)
    flat = np.full((100, 100), 128, np.uint8)
    s2 = lucas_kanade_sparse(flat, flat, [[50, 50], [20, 30]])
    assert not s2.valid.any() and (s2.flow == 0).all()


def test_bad_input():
    a = np.zeros((20, 20), np.float32)
    with pytest.raises(InputError, match="i1"):
        lucas_kanade_dense(a, np.zeros((20, 21), np.float32))
    with pytest.raises(InputError, match="window"):
        lucas_kanade_dense(a, a, window=4)
    with pytest.raises(InputError, match="min_eigenvalue"):
        lucas_kanade_dense(a, a, min_eigenvalue=0)
    with pytest.raises(InputError, match="points"):
        lucas_kanade_sparse(a, a, np.zeros((0, 2)))
