"""Known-answer tests for the colour conversions of spec §1."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.color.spaces import (
    _THESIS_MIX,
    lab_thesis_buffers,
    lab_thesis_planes,
    rgb_to_hsi,
    rgb_to_hsv,
    rgb_to_lab_cie,
    rgb_to_lab_thesis,
    rgb_to_ycbcr,
)
from firesight.errors import InputError
from tests.conftest import solid

# Hand-computed values of eq. (3): for pure red, Y' = 0.299, X' = 0.607, Z' = 0, so
# L = 116·0.299^(1/3) − 16 = 61.568, a = 500·(1.006·0.607^(1/3) − 0.299^(1/3)) = 91.546,
# b = 200·0.299^(1/3) = 133.738. White: Y' = 1, X' = 0.982, Z' = 1.183 → L = 100,
# a = 500·(1.006·0.982^(1/3) − 1) = −0.0363, b = 200·(1 − 0.846·1.183^(1/3)) = 21.051.
THESIS_LAB = {
    (255, 0, 0): (61.568, 91.546, 133.738),
    (255, 255, 255): (100.0, -0.0363, 21.051),
    (0, 0, 0): (-16.0, 0.0, 0.0),
    (255, 128, 0): (81.492, 25.185, 113.747),
    (128, 128, 128): (76.190, -0.0288, 16.730),
}

# Standard CIE L*a*b* (D65) of sRGB colours, from the published sRGB ↔ Lab tables.
CIE_LAB = {
    (255, 0, 0): (53.241, 80.092, 67.203),
    (0, 255, 0): (87.735, -86.183, 83.179),
    (0, 0, 255): (32.297, 79.188, -107.860),
    (255, 255, 255): (100.0, 0.0, 0.0),
    (0, 0, 0): (0.0, 0.0, 0.0),
    (128, 128, 128): (53.585, 0.0, 0.0),
    (255, 128, 0): (67.055, 42.826, 74.018),
}


@pytest.mark.parametrize("rgb,expected", THESIS_LAB.items())
def test_thesis_lab_known_values(rgb, expected):
    got = rgb_to_lab_thesis(solid(rgb))[0, 0]
    np.testing.assert_allclose(got, expected, atol=2e-3)


@pytest.mark.parametrize("rgb,expected", CIE_LAB.items())
def test_cie_lab_known_values(rgb, expected):
    got = rgb_to_lab_cie(solid(rgb))[0, 0]
    np.testing.assert_allclose(got, expected, atol=0.01)


def test_cie_lab_agrees_with_opencv_8bit(rng):
    img = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    ours = rgb_to_lab_cie(img)
    ref = cv2.cvtColor(img.astype(np.float32) / 255, cv2.COLOR_RGB2Lab)
    # OpenCV tabulates the gamma and cube root (errors up to ~0.3); ours is exact per formula.
    np.testing.assert_allclose(ours, ref, atol=0.5)


@pytest.mark.parametrize(
    "rgb,expected",
    [
        ((255, 0, 0), (0.0, 1.0, 1 / 3)),
        ((0, 255, 0), (120.0, 1.0, 1 / 3)),
        ((0, 0, 255), (240.0, 1.0, 1 / 3)),
        # orange: θ = arccos(0.749/0.866) = 30.13°
        ((255, 128, 0), (30.13, 1.0, (255 + 128) / 765)),
        ((255, 255, 255), (0.0, 0.0, 1.0)),
        ((0, 0, 0), (0.0, 0.0, 0.0)),
        ((128, 128, 128), (0.0, 0.0, 128 / 255)),
    ],
)
def test_hsi_known_values(rgb, expected):
    got = rgb_to_hsi(solid(rgb))[0, 0]
    np.testing.assert_allclose(got, expected, atol=0.01)


@pytest.mark.parametrize(
    "rgb,expected",
    [
        ((255, 0, 0), (0.0, 1.0, 1.0)),
        ((255, 128, 0), (30.12, 1.0, 1.0)),
        ((255, 0, 255), (300.0, 1.0, 1.0)),
        ((128, 128, 128), (0.0, 0.0, 128 / 255)),
        ((0, 0, 0), (0.0, 0.0, 0.0)),
    ],
)
def test_hsv_known_values(rgb, expected):
    np.testing.assert_allclose(rgb_to_hsv(solid(rgb))[0, 0], expected, atol=0.01)


def test_hsi_hue_matches_hsv_hue_on_primaries_and_secondaries():
    # HSI and HSV hues agree exactly on the six pure hues (conventions coincide there).
    for rgb in [(255, 0, 0), (255, 255, 0), (0, 255, 0), (0, 255, 255), (0, 0, 255),
                (255, 0, 255)]:
        assert rgb_to_hsi(solid(rgb))[0, 0, 0] == pytest.approx(
            rgb_to_hsv(solid(rgb))[0, 0, 0], abs=0.01)


def test_hsi_intensity_and_saturation_properties(rng):
    img = rng.integers(0, 256, (40, 40, 3), dtype=np.uint8)
    hsi = rgb_to_hsi(img)
    np.testing.assert_allclose(hsi[..., 2], img.astype(np.float64).mean(-1) / 255, atol=1e-6)
    assert (hsi[..., 1] >= 0).all() and (hsi[..., 1] <= 1).all()
    assert (hsi[..., 0] >= 0).all() and (hsi[..., 0] < 360).all()


def test_ycbcr_of_grey_is_neutral():
    ycc = rgb_to_ycbcr(solid((100, 100, 100)))[0, 0]
    np.testing.assert_allclose(ycc, (100, 128, 128), atol=1e-3)


@pytest.mark.parametrize("fn", [rgb_to_hsi, rgb_to_hsv, rgb_to_lab_cie, rgb_to_lab_thesis])
@pytest.mark.parametrize(
    "bad,match",
    [
        (np.zeros((4, 4), np.uint8), "shape"),
        (np.zeros((4, 4, 3), np.float32), "uint8"),
        (np.zeros((0, 4, 3), np.uint8), "empty"),
        ([[1, 2, 3]], "numpy array"),
    ],
)
def test_bad_input_is_a_typed_error(fn, bad, match):
    with pytest.raises(InputError, match=match):
        fn(bad)


def _lab_thesis_reference(image):
    """Eq. (3) the straightforward way (astype, scale, transform, split, cube roots)."""
    rgb = image.astype(np.float64)
    rgb *= 1.0 / 255.0
    mixed = cv2.transform(rgb, _THESIS_MIX)
    y3, x3, z3 = (np.cbrt(p) for p in cv2.split(mixed))
    return 116.0 * y3 - 16.0, 500.0 * (1.006 * x3 - y3), 200.0 * (y3 - 0.846 * z3)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 40), st.integers(1, 40), st.integers(0, 2**32 - 1))
def test_lab_thesis_planes_bit_identical_to_the_straightforward_form(h, w, seed):
    """The fast path (strided cube roots, optional reused buffers) changes no bit."""
    img = np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)
    ref = _lab_thesis_reference(img)
    buf = lab_thesis_buffers((h, w))
    for planes in (lab_thesis_planes(img), lab_thesis_planes(img, out=buf)):
        for p, q in zip(planes, ref, strict=True):
            assert p.dtype == np.float64 and p.flags.c_contiguous
            assert np.array_equal(p, q)


def test_lab_thesis_planes_every_colour_bit_identical():
    """All 2^24 colours (as one 4096×4096 image, in blocks of rows) give the same bits."""
    v = np.arange(2**24, dtype=np.uint32)
    img = np.stack([(v >> 16) & 255, (v >> 8) & 255, v & 255], axis=-1).astype(np.uint8)
    img = img.reshape(4096, 4096, 3)
    buf = lab_thesis_buffers((512, 4096))  # also crosses 32-row blocks
    for r in range(0, 4096, 512):
        block = np.ascontiguousarray(img[r:r + 512])
        for p, q in zip(lab_thesis_planes(block, out=buf), _lab_thesis_reference(block),
                        strict=True):
            assert np.array_equal(p, q)
