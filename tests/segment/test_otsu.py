"""Otsu (44)–(50): vectorised threshold vs brute force and OpenCV."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.errors import InputError
from firesight.segment import otsu_threshold, otsu_threshold_bruteforce


def test_bimodal_image_splits_between_modes():
    img = np.concatenate([np.full(500, 40), np.full(300, 200)]).astype(np.uint8).reshape(40, 20)
    t = otsu_threshold(img)
    assert 40 < t <= 200
    assert ((img >= t) == (img == 200)).all()


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 64))
def test_matches_bruteforce_on_random_histograms(seed, levels):
    rng = np.random.default_rng(seed)
    img = rng.integers(0, levels, size=(17, 13)).astype(np.uint16)
    assert otsu_threshold(img, levels) == otsu_threshold_bruteforce(img, levels)


def test_a_symmetric_histogram_resolves_its_tie_to_the_first_maximum():
    """Levels 0 … 4 with counts 41, 46, 47, 46, 41: σ_b² is the same at thresholds 2 and 3, and
    the rounding of the cumulative sums must not pick 3 (hypothesis found this one)."""
    rng = np.random.default_rng(705412)
    img = rng.integers(0, 5, size=(17, 13)).astype(np.uint16)
    assert np.bincount(img.ravel()).tolist() == [41, 46, 47, 46, 41]
    assert otsu_threshold(img, 5) == otsu_threshold_bruteforce(img, 5) == 2


def test_matches_opencv(rng):
    for _ in range(20):
        a = rng.normal(rng.uniform(30, 100), 15, 3000)
        b = rng.normal(rng.uniform(140, 220), 20, 1500)
        img = np.clip(np.concatenate([a, b]), 0, 255).astype(np.uint8).reshape(50, 90)
        t_cv, _ = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        # OpenCV: class 1 is img > t_cv  ⇔  img ≥ t_cv + 1 (ours)
        assert otsu_threshold(img) == int(t_cv) + 1


def test_constant_image_has_nothing_above():
    img = np.full((5, 5), 7, np.uint8)
    assert not (img >= otsu_threshold(img)).any()


def test_bad_input():
    with pytest.raises(InputError, match="integer"):
        otsu_threshold(np.zeros((3, 3), np.float32))
    with pytest.raises(InputError, match="values"):
        otsu_threshold(np.full((3, 3), 300, np.uint16), levels=256)
