"""OMT features (20)–(23): essential pixels, transport energy f1, source matching f2."""

from __future__ import annotations

import numpy as np
import pytest

from firesight.errors import InputError
from firesight.flow.omt_features import (
    essential_pixels,
    omt_features,
    source_matching,
    source_template,
    transport_energy,
)

N = 41


def radial(cx=20, cy=20, sign=1.0):
    y, x = np.mgrid[0:N, 0:N].astype(np.float32)
    return sign * (x - cx), sign * (y - cy)


def test_template_is_the_source_of_22():
    ut, vt = source_template(3)
    assert ut.shape == (7, 7)
    assert ut[3, 3] == 0 and vt[3, 3] == 0
    assert ut[3, 4] == pytest.approx(np.exp(-1.0))
    assert vt[5, 3] == pytest.approx(2 * np.exp(-2.0))
    np.testing.assert_allclose(ut, -ut[:, ::-1])          # antisymmetric


def test_f2_peaks_on_a_source_and_is_low_on_translation():
    ut, vt = source_template(3)
    best = float(np.hypot(ut, vt).sum())                  # the Cauchy–Schwarz bound
    f2_source = source_matching(*radial())
    f2_sink = source_matching(*radial(sign=-1.0))
    u = np.full((N, N), 0.7, np.float32)
    v = np.full((N, N), -0.2, np.float32)
    inner = np.zeros((N, N), bool)
    inner[5:-5, 5:-5] = True                              # away from the zero padding
    f2_rigid = source_matching(u, v, inner)
    assert f2_source == pytest.approx(best, rel=1e-4)     # a perfect match at the centre
    assert f2_sink == pytest.approx(best, rel=1e-4)       # |·|: sinks match too
    assert f2_rigid < 1e-5 * best
    # Translation scale does not matter (unit vectors); a noisy field sits in between.
    rng = np.random.default_rng(0)
    noisy = rng.standard_normal((2, N, N)).astype(np.float32)
    assert f2_rigid < source_matching(noisy[0], noisy[1], inner) < f2_source


def test_f1_known_answer():
    u = np.full((10, 10), 2.0, np.float32)
    v = np.zeros((10, 10), np.float32)
    mass = np.full((10, 10), 0.5, np.float32)
    assert transport_energy(u, v, mass) == pytest.approx(0.5 * 0.5 * 4.0)
    u[0, 0] = 0.0                                         # not essential: left out of the mean
    assert transport_energy(u, v, mass, c=0.1) == pytest.approx(1.0)


def test_essential_pixels():
    u = np.array([[0.0, 0.05, 0.5, 1.0]], np.float32)
    v = np.zeros_like(u)
    assert essential_pixels(u, v, c=0.1).tolist() == [[False, False, True, True]]
    assert essential_pixels(u, v, c=0.0).tolist() == [[False, True, True, True]]
    region = np.array([[True, True, False, False]])
    assert essential_pixels(u, v, region, c=0.5).tolist() == [[False, True, False, False]]
    z = np.zeros((3, 3), np.float32)
    assert not essential_pixels(z, z).any()
    with pytest.raises(InputError, match="c"):
        essential_pixels(u, v, c=1.0)


def test_zero_flow_and_empty_region_give_zero_features():
    z = np.zeros((8, 8), np.float32)
    assert omt_features(z, z, z) == {"f1": 0.0, "f2": 0.0}
    u, v = radial()
    empty = np.zeros((N, N), bool)
    assert omt_features(u, v, np.ones((N, N), np.float32), empty) == {"f1": 0.0, "f2": 0.0}


def test_bad_input():
    z = np.zeros((8, 8), np.float32)
    with pytest.raises(InputError, match="v"):
        source_matching(z, z[:4])
    with pytest.raises(InputError, match="region"):
        source_matching(z, z, np.ones((3, 3), bool))
    with pytest.raises(InputError, match="radius"):
        source_template(0)
