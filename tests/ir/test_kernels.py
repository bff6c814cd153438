"""The fast kernels of ``ir-plus`` / ``ir-learned`` against brute-force references: the
windowed flood-fill growth (:func:`firesight.ir.spots.grow_spots`) against one full-frame
labelling per level (scipy), the flattened tree walk of the verifier against a per-sample,
per-tree walk of the node arrays."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy import ndimage

from firesight.ir.spots import grow_spots, local_background, region_at_level

EIGHT = np.ones((3, 3), bool)


def grow_reference(a: np.ndarray, spots: np.ndarray, fraction: float = 0.14,
                   spread: float = 2.0, scale: int = 64, max_fraction: float = 0.05,
                   step: int = 4, block: int = 8, summit: str = "spots") -> np.ndarray:
    """The growth rule of the ``grow_spots`` docstring, literally: per spot, its level; per
    distinct level, the 8-connected components of ``{A ≥ L}`` of the whole frame; per spot,
    every component it touches, kept when small enough and the spot's level's seeds hold its
    summit."""
    out = spots.copy()
    lab, n = ndimage.label(spots, EIGHT)
    if n == 0:
        return out
    bgs, dev = local_background(a, scale, block)
    bgi = np.kron(bgs, np.ones((block, block), np.uint8))[:a.shape[0], :a.shape[1]]
    devi = np.kron(dev, np.ones((block, block), np.uint8))[:a.shape[0], :a.shape[1]]
    level = np.full(n + 1, 256)
    for i in range(1, n + 1):
        m = lab == i
        p, b, d = int(a[m].max()), int(bgi[m].min()), int(devi[m].max())
        lv = b + max(fraction * (p - b), spread * d)
        level[i] = max(int(np.ceil(lv / step) * step), b + 1)
    for lv in sorted(set(level[1:].tolist())):
        if lv > 255:
            continue
        comps, _ = ndimage.label(a >= lv, EIGHT)
        seeds = np.isin(lab, np.nonzero(level == lv)[0]) & (lab > 0)
        for c in np.unique(comps[seeds & (comps > 0)]):
            region = comps == c
            if region.sum() > max_fraction * a.size:
                continue
            own = a[region & seeds].max()
            if summit == "spots" and a[region & spots].max() > own:
                continue
            if summit == "image" and a[region].max() > own:
                continue
            out |= region
    return out


@st.composite
def scenes(draw):
    """Small uint8 scenes: smooth random texture plus a few hot blobs and ridges, and spots
    taken as the pixels above a random level inside random boxes."""
    h = draw(st.integers(8, 40))
    w = draw(st.integers(8, 40))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, (h // 4 + 2, w // 4 + 2)).astype(np.float32)
    a = np.asarray(cv2_resize(base, w, h), np.float64)
    a += rng.normal(0, draw(st.sampled_from([0.0, 4.0, 20.0])), (h, w))
    for _ in range(draw(st.integers(0, 4))):
        y, x = rng.integers(0, h), rng.integers(0, w)
        r = int(rng.integers(1, 6))
        a[max(0, y - r):y + r, max(0, x - r):x + r] += rng.integers(20, 150)
    a = np.clip(a, 0, 255).astype(np.uint8)
    spots = np.zeros((h, w), bool)
    for _ in range(draw(st.integers(1, 6))):
        y, x = rng.integers(0, h), rng.integers(0, w)
        r = int(rng.integers(0, 4))
        box = np.s_[max(0, y - r):y + r + 1, max(0, x - r):x + r + 1]
        spots[box] |= a[box] >= rng.integers(0, 256)
    return a, spots


def cv2_resize(img: np.ndarray, w: int, h: int) -> np.ndarray:
    import cv2

    return cv2.resize(img, (w, h), interpolation=cv2.INTER_LINEAR)


@settings(max_examples=300, deadline=None)
@given(scenes(), st.sampled_from(["spots", "image", "off"]),
       st.sampled_from([0.0, 0.14, 0.6]), st.sampled_from([0.0, 2.0]),
       st.sampled_from([0.02, 0.05, 0.5, 1.0]), st.sampled_from([1, 2, 16]),
       st.sampled_from([1, 4]), st.sampled_from([4, 8]))
def test_grow_spots_matches_full_frame_labelling(scene, summit, fraction, spread, max_fraction,
                                                 margin, step, block):
    a, spots = scene
    fast = grow_spots(a, spots, fraction, spread, scale=16, max_fraction=max_fraction,
                      step=step, block=block, summit=summit, margin=margin)
    ref = grow_reference(a, spots, fraction, spread, scale=16, max_fraction=max_fraction,
                         step=step, block=block, summit=summit)
    np.testing.assert_array_equal(fast, ref)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 30), st.integers(1, 30),
       st.integers(0, 255), st.integers(1, 8), st.sampled_from([5.0, 1e9]))
def test_region_at_level_is_the_connected_component(seed, h, w, level, margin, limit):
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 256, (h, w)).astype(np.uint8)
    a = cv2_resize(cv2_resize(a, max(1, w // 3), max(1, h // 3)), w, h)
    hot = np.argwhere(a >= level)
    if not len(hot):
        return
    sy, sx = (int(v) for v in hot[rng.integers(len(hot))])
    region, (y0, x0), area = region_at_level(a, sy, sx, level, limit, (sx, sy, 1, 1), margin)
    comps, _ = ndimage.label(a >= level, EIGHT)
    truth = comps == comps[sy, sx]
    full = np.zeros_like(truth)
    full[y0:y0 + region.shape[0], x0:x0 + region.shape[1]] = region
    if truth.sum() <= limit:
        assert area == truth.sum()
        np.testing.assert_array_equal(full, truth)
    else:  # stopped early: a part of the component, already larger than the limit
        assert area > limit and area == full.sum()
        assert not (full & ~truth).any()


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 40), st.integers(1, 40),
       st.sampled_from([0.5, 0.8, 0.97]), st.sampled_from([4, 8]))
def test_components_match_opencv_stats(seed, h, w, density, connectivity):
    import cv2

    from firesight.ir.components import components

    mask = np.random.default_rng(seed).random((h, w)) > density
    c = components(mask, connectivity)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.view(np.uint8),
                                                        connectivity=connectivity,
                                                        ltype=cv2.CV_32S)
    assert c.n == n
    np.testing.assert_array_equal(c.labels, lab)
    np.testing.assert_array_equal(c.stats[1:], stats[1:])
    ys, xs = np.nonzero(mask)
    np.testing.assert_array_equal(c.ys, ys)
    np.testing.assert_array_equal(c.xs, xs)
    np.testing.assert_array_equal(c.ids, lab[ys, xs])


# --- the verifier's tree evaluation -------------------------------------------------------

def random_ensemble(rng: np.random.Generator, n_trees: int, max_leaves: int, n_feat: int,
                    grid: np.ndarray):
    """Random binary trees in the flattened layout of ``TreeEnsemble`` (global node indices,
    trees concatenated), thresholds drawn from ``grid`` (so ties with the data are common)."""
    from firesight.ir.verifier import TreeEnsemble

    feat, thr, ml, left, right, leaf, val, roots = [], [], [], [], [], [], [], []
    depth = 0

    def node(d: int, budget: int) -> int:
        nonlocal depth
        i = len(feat)
        for arr in (feat, thr, ml, left, right, leaf, val):
            arr.append(0)
        depth = max(depth, d)
        if budget <= 1 or rng.random() < 0.15:
            leaf[i], val[i] = True, float(rng.normal())
            return i
        feat[i] = int(rng.integers(n_feat))
        thr[i] = float(rng.choice(grid))
        ml[i] = bool(rng.random() < 0.5)
        k = int(rng.integers(1, budget))
        left[i] = node(d + 1, k)
        right[i] = node(d + 1, budget - k)
        return i

    for _ in range(n_trees):
        roots.append(node(0, int(rng.integers(1, max_leaves + 1))))
    return TreeEnsemble(np.asarray(feat, np.int32), np.asarray(thr, np.float64),
                        np.asarray(ml, bool), np.asarray(left, np.int32),
                        np.asarray(right, np.int32), np.asarray(leaf, bool),
                        np.asarray(val, np.float64), np.asarray(roots, np.int32),
                        float(rng.normal()), depth)


def walk_one(trees, row: np.ndarray, root: int) -> int:
    """One sample down one tree, as scikit-learn does it."""
    node = root
    while not trees.leaf[node]:
        v = row[trees.feature[node]]
        go_left = v <= trees.threshold[node] if not np.isnan(v) else trees.missing_left[node]
        node = trees.left[node] if go_left else trees.right[node]
    return int(node)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 12), st.sampled_from([1, 2, 5, 15, 40, 70]),
       st.integers(1, 6), st.integers(0, 60), st.integers(1, 9))
def test_tree_evaluation_matches_per_sample_walk(seed, n_trees, max_leaves, n_feat, n, chunk):
    rng = np.random.default_rng(seed)
    grid = np.array([-np.inf, -2.0, -0.5, 0.0, 0.5, 1.0, 3.0, np.inf])
    trees = random_ensemble(rng, n_trees, max_leaves, n_feat, grid)
    x = rng.choice(np.concatenate([grid, [np.nan, 0.25, -1.0, 7.0]]), size=(n, n_feat))
    fast = trees.exit_leaves(x, chunk=chunk)
    ref = np.array([[walk_one(trees, row, r) for row in x] for r in trees.roots],
                   np.intp).reshape(len(trees.roots), n)
    np.testing.assert_array_equal(fast, ref)
    np.testing.assert_array_equal(trees.decision(x), trees.decision_walk(x))  # same floats
    ends = [*trees.roots[1:].tolist(), len(trees.leaf)]
    most = max(int(trees.leaf[r:e].sum()) for r, e in
               zip(trees.roots.tolist(), ends, strict=True))
    assert (trees._quickscorer() is None) == (most > 64)  # more than 64 leaves: the walk


def test_shipped_model_evaluation_equals_walk_on_real_like_rows():
    from firesight.ir.verifier import load_verifier

    trees = load_verifier().trees
    assert trees._quickscorer() is not None  # the shipped model takes the fast path
    rng = np.random.default_rng(3)
    x = rng.normal(size=(700, 33)) * rng.choice([0.1, 1, 10, 100], size=33)
    x[rng.random(x.shape) < 0.15] = np.nan
    # values exactly on the thresholds, where ≤ and < differ
    split = ~trees.leaf
    f, t = trees.feature[split], trees.threshold[split]
    pick = rng.integers(len(f), size=500)
    x[rng.integers(700, size=500), f[pick]] = t[pick]
    np.testing.assert_array_equal(trees.exit_leaves(x), trees._walk(x))
    np.testing.assert_array_equal(trees.decision(x), trees.decision_walk(x))


@given(arrays(np.uint8, (5, 7, 3)))
def test_palette_cells_are_the_quantised_rgb_cube_index(rgb) -> None:
    from firesight.ir.thermal import _cells

    q = rgb.astype(np.int64) >> 3
    assert np.array_equal(_cells(rgb), (q[..., 0] << 10) | (q[..., 1] << 5) | q[..., 2])
