"""Feature-based camera model (visible-plus) and the compensated view: known answers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from firesight.errors import InputError
from firesight.flow.camera_motion import affine_map, fit_affine_features, fit_homography_features
from firesight.flow.motion_rule import (
    compensate,
    compensate_map,
    compensated_view,
    fit_affine_flow,
    map_view,
)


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


def _perspective(img: np.ndarray, hom: np.ndarray) -> np.ndarray:
    """The next frame of a camera whose current → previous pixel map is ``hom`` (3×3)."""
    h, w = img.shape[:2]
    return cv2.warpPerspective(img, hom, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_REFLECT)


def _tilt(w: int = 640, h: int = 360, angle: float = 0.12, f: float = 480.0) -> np.ndarray:
    """``K·R·K⁻¹`` of a camera pitching by ``angle`` rad (a nadir camera over flat ground):
    current → previous pixel."""
    k = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
    c, s = np.cos(angle), np.sin(angle)
    r = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    m = k @ r @ np.linalg.inv(k)
    return m / m[2, 2]


def test_homography_recovers_a_pitching_camera_the_affine_model_cannot():
    img = _texture()
    hom = _tilt(angle=0.06)   # ≈ 29 px/frame, the perspective terms reach ≈ 6 px at the edges
    nxt = _perspective(img, hom)
    fit = fit_homography_features(img, nxt)
    assert fit.homography is not None and fit.affine is None and fit.inliers >= 200
    assert fit.residual < 0.2
    aff = fit_affine_features(img, nxt)
    pts = np.array([[x, y, 1.0] for x in (40.0, 320.0, 600.0) for y in (30.0, 180.0, 330.0)])

    def err(m):
        q = pts @ m.T
        p = pts @ hom.T
        return np.hypot(*(q[:, :2] / q[:, 2:] - p[:, :2] / p[:, 2:]).T).max()

    assert err(fit.map) < 0.3
    assert err(aff.map) > 3.0          # the perspective terms an affine model lacks
    assert aff.residual > fit.residual


def test_homography_of_a_translation_and_no_texture():
    img = _texture()
    nxt = _move(img, np.array([[1, 0, -9.0], [0, 1, 4.0]]))
    fit = fit_homography_features(img, nxt)
    np.testing.assert_allclose(fit.map @ [320.0, 180.0, 1.0], [311.0, 184.0, 1.0], atol=0.3)
    flat = np.full((240, 320), 128, np.uint8)
    assert fit_homography_features(flat, flat).map is None
    with pytest.raises(InputError, match="current"):
        fit_homography_features(np.zeros((10, 10), np.uint8), np.zeros((12, 10), np.uint8))


@pytest.mark.parametrize("scale", [1.0, 2.0, 4.0])
def test_map_functions_against_an_independent_resampler(scale):
    """compensate_map / map_view of an affine camera flow equal a direct evaluation of their
    definition: level pixel i sits at full-resolution X = s·i + (s − 1)/2, its scene point was at
    X − (A·X + c) in the previous frame, sampled bilinearly (edges replicated) —
    scipy.ndimage, not OpenCV."""
    from scipy import ndimage

    rng = np.random.default_rng(0)
    prev = rng.random((90, 160)).astype(np.float32)
    a = np.array([[0.01, -0.02, 3.3], [0.015, 0.005, -2.1]])
    s = float(scale)
    y, x = np.mgrid[0:90, 0:160].astype(np.float64)
    fx, fy = s * x + (s - 1) / 2, s * y + (s - 1) / 2
    px = fx - (a[0, 0] * fx + a[0, 1] * fy + a[0, 2])
    py = fy - (a[1, 0] * fx + a[1, 1] * fy + a[1, 2])
    lx, ly = (px - (s - 1) / 2) / s, (py - (s - 1) / 2) / s
    ref = ndimage.map_coordinates(prev, [ly, lx], order=1, mode="nearest")
    got = compensate_map(prev, affine_map(a), scale)
    np.testing.assert_allclose(got[2:-2, 2:-2], ref[2:-2, 2:-2], atol=2e-3)
    inside = (lx >= 2.0) & (lx <= 159 - 2.0) & (ly >= 2.0) & (ly <= 89 - 2.0)
    view = map_view(prev.shape, affine_map(a), scale, 2.0)
    assert (view != inside).mean() < 0.002  # only rounding at the boundary may differ
    np.testing.assert_array_equal(compensated_view(prev.shape, a, scale, 2.0), view)
    # a pure translation by whole level pixels is an exact shift
    shift = np.array([[0.0, 0.0, 2 * s], [0.0, 0.0, -s]])
    moved = compensate_map(prev, affine_map(shift), scale)
    np.testing.assert_allclose(moved[5:-5, 5:-5], prev[6:-4, 3:-7], atol=1e-6)


def test_map_view_under_a_homography():
    hom = _tilt(160, 90, 0.1, 120.0)   # pitching: the top rows show ground not seen before
    view = map_view((90, 160), hom, 1.0, margin=0.0)
    y, x = np.mgrid[0:90, 0:160].astype(np.float64)
    q = np.stack([x, y, np.ones_like(x)], -1) @ hom.T
    px, py = q[..., 0] / q[..., 2], q[..., 1] / q[..., 2]
    inside = (px >= 0) & (px <= 159) & (py >= 0) & (py <= 89)
    np.testing.assert_array_equal(view, inside)
    assert not view[0].any() and view[-1, 40:120].all()


def test_frame_compensation_leaves_no_residual_mass_on_a_rigid_sharp_edged_object():
    """Why ``compensation = "frame"``: warping the coarse-level mass of a sharp-edged rigid
    object by a sub-pixel camera motion leaves a residual mass change along its outline
    (bilinear resampling of a coarse level, and the mass is non-linear in colour); warping the
    full-resolution frame and building its level as for the current frame does not."""
    from firesight.flow.omt import flame_mass

    rng = np.random.default_rng(1)
    img = np.empty((240, 320, 3), np.uint8)
    img[...] = (40, 90, 35)
    img += rng.integers(0, 20, img.shape, dtype=np.uint8)
    cv2.rectangle(img, (100, 60), (200, 150), (165, 55, 40), -1, cv2.LINE_AA)
    hom = _tilt(320, 240, 0.01, 240.0) @ np.array([[1, 0, 1.37], [0, 1, -0.61], [0, 0, 1.0]])
    nxt = _perspective(img, hom)

    def level(x):
        return cv2.pyrDown(cv2.pyrDown(x))

    cur = flame_mass(level(nxt))
    by_mass = compensate_map(flame_mass(level(img)), hom, 4.0)
    by_frame = flame_mass(level(_perspective(img, hom)))
    inner = (slice(5, -5), slice(5, -5))
    assert np.abs(cur - by_frame)[inner].max() < 1e-6
    assert np.abs(cur - by_mass)[inner].sum() > 20 * max(np.abs(cur - by_frame)[inner].sum(),
                                                         1e-3)


def test_registration_slack_removes_the_change_a_misregistration_explains():
    from firesight.flow.motion_rule import registration_slack

    x = np.arange(40, dtype=np.float32)
    cur = np.tile(np.clip((x - 20) / 4 + 0.5, 0, 1), (10, 1))       # a ramp edge, |∇I| = 1/4
    prev = np.tile(np.clip((x - 20.4) / 4 + 0.5, 0, 1), (10, 1))    # the edge 0.4 px away
    full = registration_slack(prev, cur, 0.5)                      # inside the ramp: all of it
    np.testing.assert_allclose(full[:, 19:22], cur[:, 19:22], atol=1e-6)
    assert np.abs(cur - full).max() < np.abs(cur - prev).max()
    part = registration_slack(prev, cur, 0.2)                      # half of it is explained
    np.testing.assert_allclose((cur - part)[:, 19:22], 0.05, atol=1e-6)
    flicker = cur + np.float32(0.3) * (np.abs(x - 5) < 3)          # a change on a flat part
    kept = registration_slack(prev, flicker, 0.5)
    np.testing.assert_allclose((flicker - kept)[:, 4:7], 0.3, atol=1e-6)
    assert registration_slack(prev, cur, 0.0) is prev


@pytest.mark.parametrize("fitter", [fit_affine_features, fit_homography_features])
def test_the_working_size_cache_gives_the_same_fits_and_is_used(fitter):
    """``cache``: along a stream, each frame's working-size image is reused as the next call's
    previous one — the same fits as without the cache; and the cached image really is what the
    next call tracks from (a planted wrong one changes the fit)."""
    frames = [_texture(seed=0)]
    for k in range(1, 5):
        frames.append(_move(frames[0], np.array([[1, 0, -3.0 * k], [0, 1, 2.0 * k]])))
    cache: dict = {}
    for a, b in zip(frames, frames[1:], strict=False):
        plain, cached = fitter(a, b), fitter(a, b, cache=cache)
        assert cache["src"] is b
        assert plain.tracked == cached.tracked and plain.inliers == cached.inliers
        for x, y in ((plain.affine, cached.affine), (plain.homography, cached.homography)):
            assert (x is None) == (y is None) and (x is None or np.array_equal(x, y))
        assert plain.residual == cached.residual or np.isnan(plain.residual)
    # the cache is keyed on the array object: plant another view for frames[-1]
    cache["small"] = cv2.resize(frames[0], cache["size"], interpolation=cv2.INTER_AREA)
    planted = fitter(frames[-1], frames[-1], cache=cache)
    assert planted.map is not None
    assert np.abs(planted.map - np.eye(3)).max() > 1.0  # tracked from frames[0]: a 12 px shift
    again = fitter(frames[-1], frames[-1].copy(), cache={})  # an equal copy: no reuse, identity
    assert again.map is not None and np.abs(again.map - np.eye(3)).max() < 0.05
