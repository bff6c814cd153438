"""Horn–Schunck (5)–(7): known global translations of a textured image."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from firesight.errors import InputError
from firesight.flow.horn_schunck import (
    HS_AVERAGE_KERNEL,
    horn_schunck,
    horn_schunck_coarse,
    horn_schunck_level,
)
from firesight.synth import forest_floor


def _texture(h: int = 256, w: int = 400) -> np.ndarray:
    img = forest_floor(h, w, seed=3)
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255


def _shift(im: np.ndarray, dx: float, dy: float) -> np.ndarray:
    m = np.float32([[1, 0, dx], [0, 1, dy]])
    return cv2.warpAffine(im, m, im.shape[::-1], flags=cv2.INTER_CUBIC,
                          borderMode=cv2.BORDER_REFLECT)


INNER = (slice(24, -24), slice(24, -24))


def test_average_kernel_sums_to_one():
    assert HS_AVERAGE_KERNEL.sum() == pytest.approx(1.0)
    assert HS_AVERAGE_KERNEL[1, 1] == 0


@pytest.mark.parametrize("dx, dy", [(0.6, -0.3), (-0.4, 0.5)])
def test_subpixel_translation_full_resolution(dx, dy):
    g = _texture()
    u, v = horn_schunck(g, _shift(g, dx, dy), level=0, alpha=0.01, n_iter=100)
    mu, mv = float(np.median(u[INNER])), float(np.median(v[INNER]))
    assert mu == pytest.approx(dx, rel=0.15)
    assert mv == pytest.approx(dy, rel=0.15)


@pytest.mark.parametrize("level, dx, dy", [(2, 3.0, -2.0), (3, -6.0, 4.0)])
def test_large_translation_on_a_coarse_level(level, dx, dy):
    g = _texture()
    u, v = horn_schunck_coarse(g, _shift(g, dx, dy), level=level, alpha=0.01, n_iter=100)
    mu, mv = float(np.median(u)), float(np.median(v))
    # HS's linearisation biases the magnitude low by a few %; the direction is what f_α uses.
    assert np.hypot(mu - dx, mv - dy) < 0.15 * np.hypot(dx, dy)
    ang = np.degrees(np.arctan2(mv, mu) - np.arctan2(dy, dx))
    assert abs((ang + 180) % 360 - 180) < 3
    # horn_schunck() returns the same flow resized to the input.
    uf, vf = horn_schunck(g, _shift(g, dx, dy), level=level, alpha=0.01, n_iter=100)
    assert uf.shape == g.shape and vf.shape == g.shape
    assert float(np.median(uf)) == pytest.approx(mu, rel=0.05)


def test_warm_start_converges_faster():
    g = _texture()
    g1 = _shift(g, 0.5, 0.25)
    cold = horn_schunck_level(g, g1, 0.01, 5)
    ref = horn_schunck_level(g, g1, 0.01, 200)
    warm = horn_schunck_level(g, g1, 0.01, 5, ref[0] * 0.9, ref[1] * 0.9)
    err = lambda f: float(np.abs(f[0] - ref[0])[INNER].mean())  # noqa: E731
    assert err(warm) < 0.5 * err(cold)


def test_static_and_constant_images_give_zero_flow():
    g = _texture(64, 80)
    u, v = horn_schunck(g, g, n_iter=20)
    assert np.abs(u).max() < 1e-6 and np.abs(v).max() < 1e-6
    c = np.full((32, 32), 0.5, np.float32)
    u, v = horn_schunck(c, c + 0.1, n_iter=20)
    assert np.isfinite(u).all() and np.isfinite(v).all()
    assert np.abs(u).max() == 0 and np.abs(v).max() == 0


def test_uint8_is_scaled():
    g = _texture(64, 96)
    g8 = (g * 255).astype(np.uint8)
    s8 = (_shift(g, 0.5, 0) * 255).astype(np.uint8)
    u8, _ = horn_schunck(g8, s8, n_iter=50)
    uf, _ = horn_schunck(g8.astype(np.float32) / 255, s8.astype(np.float32) / 255, n_iter=50)
    np.testing.assert_allclose(u8, uf, atol=1e-5)


def test_bad_input():
    g = _texture(64, 80)
    with pytest.raises(InputError, match="frame1"):
        horn_schunck(g, g[:32])
    with pytest.raises(InputError, match="alpha"):
        horn_schunck(g, g, alpha=0)
    with pytest.raises(InputError, match="u0"):
        horn_schunck_level(g, g, u0=np.zeros((3, 3), np.float32))
    with pytest.raises(InputError, match="frame0"):
        horn_schunck(np.zeros((4, 4, 3)), g)
