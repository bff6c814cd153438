"""Feature-based camera model (visible-plus) and the compensated view: known answers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from firesight.detect.camera_motion import fit_affine_features
from firesight.detect.motion import compensate, compensated_view, fit_affine_flow
from firesight.errors import InputError


def _texture(h: int = 360, w: int = 640, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    small = rng.random((h // 8, w // 8)).astype(np.float32)
    img = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def _move(img: np.ndarray, m: np.ndarray) -> np.ndarray:
    """The next frame of a camera whose flow at x is u(x) = x − M·[x; 1] (M maps current →
    previous position, as :func:`fit_affine_features` models it)."""
    h, w = img.shape
    return cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REFLECT)


@pytest.mark.parametrize("dx, dy", [(0.0, 0.0), (3.0, -2.0), (14.0, 9.0), (-25.0, 4.0)])
def test_recovers_a_translation_including_fast_pans(dx, dy):
    img = _texture()
    nxt = _move(img, np.array([[1, 0, -dx], [0, 1, -dy]], np.float64))
    fit = fit_affine_features(img, nxt)
    assert fit.affine is not None and fit.inliers >= 12
    u = fit.affine @ np.array([320.0, 180.0, 1.0])
    assert np.hypot(u[0] - dx, u[1] - dy) < 0.3
    assert np.abs(fit.affine[:, :2]).max() < 2e-3


def test_recovers_rotation_and_zoom():
    img = _texture()
    rot = cv2.getRotationMatrix2D((320, 180), 2.0, 1.03)  # maps current → previous
    nxt = _move(img, rot)
    fit = fit_affine_features(img, nxt)
    assert fit.affine is not None
    for x, y in [(50.0, 40.0), (600.0, 320.0), (320.0, 180.0)]:
        expected = np.array([x, y]) - rot @ np.array([x, y, 1.0])
        got = fit.affine @ np.array([x, y, 1.0])
        assert np.hypot(*(got - expected)) < 0.5


def test_the_hs_affine_fit_underestimates_the_fast_pan_that_features_recover():
    """Why visible-plus uses features: a coarse-level HS flow linearises brightness constancy."""
    from firesight.flow.horn_schunck import horn_schunck_level

    img = _texture()
    nxt = _move(img, np.array([[1, 0, -14.0], [0, 1, 0.0]]))
    lvl = 3  # the level visible uses at 640×360 (long side ≤ 100 px)
    a, b = (x.astype(np.float32) / 255 for x in (img, nxt))
    for _ in range(lvl):
        a, b = cv2.pyrDown(a), cv2.pyrDown(b)
    u, v = horn_schunck_level(a, b, 0.01, 200)
    hs = fit_affine_flow(u * 8, v * 8, 8.0) @ np.array([320.0, 180.0, 1.0])
    feat = fit_affine_features(img, nxt).affine @ np.array([320.0, 180.0, 1.0])
    assert abs(feat[0] - 14.0) < 0.3
    assert abs(hs[0] - 14.0) > 2.0


def test_a_textureless_view_gives_no_model():
    flat = np.full((240, 320), 128, np.uint8)
    fit = fit_affine_features(flat, flat)
    assert fit.affine is None and fit.inliers == 0


def test_mismatched_frames_are_named():
    with pytest.raises(InputError, match="current"):
        fit_affine_features(np.zeros((10, 10), np.uint8), np.zeros((12, 10), np.uint8))


def test_compensated_view_marks_the_ground_that_came_into_view():
    shape = (50, 80)
    pan = np.array([[0.0, 0.0, 6.0], [0.0, 0.0, 0.0]])  # the scene moves 6 px to the right
    view = compensated_view(shape, pan, 1.0, margin=1.0)
    # The leftmost columns show ground the previous frame did not see.
    assert not view[:, :7].any()
    assert view[5:-5, 8:-5].all()
    still = compensated_view(shape, np.zeros((2, 3)), 1.0, margin=0.0)
    assert still.all()
    # Consistent with compensate: inside the view, a panned texture is matched exactly.
    tex = np.tile(np.arange(80, dtype=np.float32), (50, 1))
    moved = np.roll(tex, 6, axis=1)
    back = compensate(tex, pan, 1.0)
    assert np.allclose(back[view], moved[view])
