"""The radiometric contextual test (satellite active-fire style) and the counts ↔ °C conversion."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from firesight.config import Config, config_from_dict
from firesight.errors import ConfigError, InputError
from firesight.ir.context import celsius_to_counts, contextual_test, counts_to_celsius
from firesight.methods.ir import thermal_of_frame
from firesight.types import Frame


def _warm_textured(rng: np.random.Generator, h: int = 120, w: int = 160) -> np.ndarray:
    """A sun-warmed textured ground: 30 °C ± 2 K noise plus smooth ±4 K undulation."""
    yy, xx = np.mgrid[0:h, 0:w]
    return (30 + 4 * np.sin(xx / 9.0) * np.cos(yy / 13.0)
            + rng.normal(0, 2, (h, w))).astype(np.float32)


def _labels(mask: np.ndarray) -> tuple[np.ndarray, int]:
    n, lab = cv2.connectedComponents(mask.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    return lab, n - 1


def test_hot_spot_on_warm_textured_background_is_found(rng):
    t = _warm_textured(rng)
    t[60:63, 80:83] = 95.0  # a 3×3 px fire, 65 K above the ground
    lab, n = _labels(t > 60)
    assert n == 1
    assert contextual_test(t, lab, n).tolist() == [True]


def test_large_warm_roof_is_not_a_fire(rng):
    t = _warm_textured(rng, 200, 240)
    t[40:150, 60:180] = 58.0 + rng.normal(0, 0.5, (110, 120))  # a 110×120 px sunlit roof
    lab, n = _labels(t > 50)
    assert n == 1
    # the roof fills every window up to 65×65 around its centre: no valid background
    assert contextual_test(t, lab, n).tolist() == [False]


def test_small_but_faint_spot_fails_the_delta_t(rng):
    t = _warm_textured(rng)
    t[60:62, 80:82] = 42.0  # hotter than 3σ of the noise, but only ~12 K: below ΔT = 15 K
    lab, n = _labels(np.pad(np.ones((2, 2), bool), ((60, 58), (80, 78))))
    assert contextual_test(t, lab, n, k=3.0, min_delta_k=15.0).tolist() == [False]
    assert contextual_test(t, lab, n, k=3.0, min_delta_k=5.0).tolist() == [True]


def test_window_grows_past_neighbouring_candidates(rng):
    t = _warm_textured(rng)
    # a fire ringed by other candidates: the 3×3 and 5×5 windows hold no valid pixels
    t[50:61, 70:81] = 70.0
    t[54:57, 74:77] = 200.0
    ring = np.zeros(t.shape, bool)
    ring[50:61, 70:81] = True
    ring[54:57, 74:77] = False
    lab = np.zeros(t.shape, np.int32)
    lab[54:57, 74:77] = 1
    lab[ring] = 2
    ok = contextual_test(t, lab, 2)
    assert ok[0]  # the window grew beyond the ring to valid ground
    with pytest.raises(InputError):
        contextual_test(t, lab[:10], 2)
    assert contextual_test(t, lab, 0).shape == (0,)


@settings(max_examples=60, deadline=None)
@given(arrays(np.uint16, (7, 9)), st.sampled_from([0.01, 0.1, 0.04]))
def test_counts_celsius_round_trip(counts, gain):
    c = counts_to_celsius(counts, gain)
    assert c.dtype == np.float32
    np.testing.assert_allclose(c, counts * gain - 273.15, atol=1e-3 + 1e-6 * counts.max())
    # float32 °C keeps ~7 significant digits, far finer than one count (≤ 0.1 K here)
    np.testing.assert_array_equal(celsius_to_counts(c, gain), counts)


def test_counts_known_value_and_errors():
    # Lepton TLinear high resolution: 30315 counts × 0.01 K = 303.15 K = 30 °C
    assert counts_to_celsius(np.array([30315], np.uint16), 0.01)[0] == pytest.approx(30.0)
    with pytest.raises(InputError):
        counts_to_celsius(np.array([1.5]), 0.01)
    with pytest.raises(InputError):
        counts_to_celsius(np.array([1], np.uint16), 0.0)


def test_config_conversion_makes_counts_radiometric():
    cfg = config_from_dict({"ir": {"counts_to_kelvin": [0.01, 0.0]}})
    counts = np.full((4, 5), 30315, np.uint16)
    counts[0, 0] = 37315  # 100 °C
    frame = Frame(np.zeros((4, 5, 3), np.uint8), 0, 0.0, "f", "s", ir=counts)
    th = thermal_of_frame(frame, cfg.ir)
    assert th.kind == "celsius"
    assert th.temperature_c[0, 0] == pytest.approx(100.0)
    assert thermal_of_frame(frame, Config().ir).kind == "counts"
    with pytest.raises(ConfigError):
        config_from_dict({"ir": {"counts_to_kelvin": [0.0, 1.0]}})
