"""Flame-colour rules (spec §2) on hand-made images, and the exactness of the thesis rule."""

from __future__ import annotations

import numpy as np
import pytest

from firesight.color.rules import RULES, apply_rule, get_rule, hsi_rule
from firesight.color.spaces import rgb_to_hsi
from firesight.errors import MethodError
from firesight.io import read_image
from tests.conftest import SHARED_DATA, require_data

FLAME = (250, 150, 40)  # bright orange flame
GRASS = (40, 120, 30)
SKY = (120, 160, 220)


def scene(fire: tuple[int, int, int] = FLAME) -> tuple[np.ndarray, np.ndarray]:
    """A green image with a 6×6 flame square and a blue band; returns (image, truth)."""
    img = np.empty((20, 20, 3), np.uint8)
    img[:] = GRASS
    img[:5] = SKY
    truth = np.zeros((20, 20), bool)
    truth[10:16, 8:14] = True
    img[truth] = fire
    return img, truth


def independent_lab_thesis_rule(image: np.ndarray) -> np.ndarray:
    """A straightforward re-implementation of (3), (11), (12) for cross-checking."""
    x = image.astype(np.float64) / 255.0
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    yp = 0.299 * r + 0.587 * g + 0.114 * b
    big_l = 116.0 * yp ** (1 / 3) - 16.0
    a = 500.0 * (1.006 * (0.607 * r + 0.174 * g + 0.201 * b) ** (1 / 3) - yp ** (1 / 3))
    bb = 200.0 * (yp ** (1 / 3) - 0.846 * (0.066 * g + 1.117 * b) ** (1 / 3))
    return (big_l > big_l.mean()) & (a > a.mean()) & (bb > bb.mean())


@pytest.mark.parametrize("name", sorted(RULES))
def test_every_rule_finds_the_flame_and_not_grass_or_sky(name):
    img, truth = scene()
    mask = apply_rule(name, img)
    assert mask.dtype == bool and mask.shape == truth.shape
    assert mask[truth].all(), f"{name} missed flame pixels"
    assert not mask[~truth].any(), f"{name} flagged grass or sky"


@pytest.mark.parametrize("name", sorted(RULES))
def test_every_rule_rejects_a_uniform_green_frame(name):
    img = np.empty((10, 10, 3), np.uint8)
    img[:] = GRASS
    assert not apply_rule(name, img).any()


def test_lab_thesis_rule_equals_independent_implementation(rng):
    img = rng.integers(0, 256, (64, 80, 3), dtype=np.uint8)
    np.testing.assert_array_equal(get_rule("lab-thesis")(img), independent_lab_thesis_rule(img))


def test_lab_mean_rule_is_strict_and_relative():
    # Two colours, half each: the brighter, redder, yellower one is above all three means.
    img = np.zeros((2, 2, 3), np.uint8)
    img[0] = FLAME
    img[1] = GRASS
    mask = get_rule("lab-thesis")(img)
    np.testing.assert_array_equal(mask, [[True, True], [False, False]])
    # A uniform frame equals its mean everywhere: nothing is strictly above it.
    assert not get_rule("lab-thesis")(np.full((3, 3, 3), 200, np.uint8)).any()


def test_rgb_rule_order_and_red_floor():
    img = np.array([[[200, 100, 50], [200, 50, 100], [100, 60, 20], [200, 200, 50]]], np.uint8)
    np.testing.assert_array_equal(get_rule("rgb")(img), [[True, False, False, False]])
    assert get_rule("rgb")(img, r_min=90)[0, 2]


def test_chen_rule_saturation_bound():
    # R = 200: need S ≥ (255−200)·60/125 = 26.4 %. (200,150,120): S = 1 − 3·120/470 = 23.4 %.
    low_sat = np.array([[[200, 150, 120]]], np.uint8)
    high_sat = np.array([[[200, 150, 60]]], np.uint8)  # S = 1 − 180/410 = 56 %
    assert not get_rule("chen")(low_sat).any()
    assert get_rule("chen")(high_sat).all()


def test_celik_rule_needs_cb_cr_separation():
    # Uniform background so the frame means are set by it; a pink (Cr≈Cb+small) patch fails (4).
    img = np.full((10, 10, 3), 60, np.uint8)
    img[2:4, 2:4] = (255, 140, 20)   # flame: |Cb − Cr| ≈ 150
    img[6:8, 6:8] = (230, 200, 190)  # pale pink: |Cb − Cr| ≈ 25 < 40
    m = get_rule("celik")(img)
    assert m[2:4, 2:4].all() and not m[6:8, 6:8].any()


def test_hsi_fast_path_matches_thresholding_the_hsi_conversion(rng):
    img = rng.integers(0, 256, (60, 60, 3), dtype=np.uint8)
    img[:20] = rng.integers(100, 256, (20, 60, 3))  # plenty of bright pixels
    for scene_kind, s_min in (("bright", 30.0), ("dark", 20.0)):
        hsi = rgb_to_hsi(img)
        h, s, i = hsi[..., 0], hsi[..., 1] * 100, hsi[..., 2] * 255
        ref = (h <= 60) & (s >= s_min) & (i >= 127)
        got = hsi_rule(img, scene=scene_kind)
        # float32 rounding may flip pixels lying exactly on a bound; allow none beyond 0.1 %
        assert (got != ref).mean() < 1e-3


def test_unknown_rule_lists_known_ones():
    with pytest.raises(MethodError, match="lab-thesis"):
        get_rule("nope")


@pytest.mark.realdata
def test_lab_thesis_rule_is_exact_on_real_frames():
    clips = sorted(require_data("visible-fire-video").glob("*/frames"))
    assert clips, f"no clips under {SHARED_DATA / 'visible-fire-video'}"
    for frames in clips:
        for path in sorted(frames.glob("*.jpg"))[::60]:
            img = read_image(path)
            np.testing.assert_array_equal(get_rule("lab-thesis")(img),
                                          independent_lab_thesis_rule(img), err_msg=str(path))
