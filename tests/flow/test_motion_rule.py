"""The motion rule (20), (24): f_α, Δf, P_FM — unit cases and the panning-camera scene."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firesight.errors import InputError
from firesight.flow.horn_schunck import horn_schunck_coarse
from firesight.flow.motion_rule import (
    angle_difference,
    camera_flow,
    camera_orientation,
    motion_rule,
    motion_rule_gated,
    pyramid_level,
)
from firesight.flow.omt import flame_mass, omt_flow
from tests.flow.motion_scene import render_scene


def test_angle_difference_wraps_to_0_pi():
    assert float(angle_difference(0.1, 2 * math.pi - 0.1)) == pytest.approx(0.2, abs=1e-6)
    assert float(angle_difference(0.0, math.pi)) == pytest.approx(math.pi, abs=1e-6)
    assert float(angle_difference(math.pi / 2, -math.pi / 2)) == pytest.approx(math.pi, abs=1e-6)
    assert float(angle_difference(-3.0, 3.0)) == pytest.approx(2 * math.pi - 6.0, abs=1e-6)
    d = angle_difference(np.linspace(-10, 10, 101), 1.0)
    assert (d >= 0).all() and (d <= math.pi + 1e-6).all()


def test_camera_orientation_is_a_circular_mean():
    u = np.ones((4, 4), np.float32)
    assert camera_orientation(u, u) == pytest.approx(math.pi / 4)
    # Angles near ±π: the arithmetic mean of angles would say 0, the circular mean says π.
    u = np.array([[-1.0, -1.0]], np.float32)
    v = np.array([[0.1, -0.1]], np.float32)
    assert abs(camera_orientation(u, v)) == pytest.approx(math.pi)
    # Magnitude weighting vs unit vectors.
    u = np.array([[10.0, 0.0, 0.0]], np.float32)
    v = np.array([[0.0, 1.0, 1.0]], np.float32)
    assert camera_orientation(u, v, "magnitude") == pytest.approx(math.atan2(2, 10))
    assert camera_orientation(u, v, "unit") == pytest.approx(math.atan2(2, 1))
    z = np.zeros((3, 3), np.float32)
    assert camera_orientation(z, z) == 0.0 and camera_orientation(z, z, "unit") == 0.0
    assert camera_flow(u, v, "median") == (0.0, 1.0)
    with pytest.raises(InputError, match="weighting"):
        camera_orientation(u, v, "mode")


def test_motion_rule_keeps_pixels_moving_unlike_the_camera():
    u = np.zeros((3, 4), np.float32)
    v = np.zeros((3, 4), np.float32)
    u[0] = 1.0                      # row 0: with the camera (f_α = 0)
    v[1] = 1.0                      # row 1: perpendicular (Δf = π/2)
    u[2, :2] = -1.0                 # row 2: against it (Δf = π) ... and two still pixels
    r = motion_rule(u, v, f_alpha=0.0, f_bar=math.pi / 4, c=0.1)
    assert r.mask.tolist() == [[False] * 4, [True] * 4, [True, True, False, False]]
    assert not r.essential[2, 2:].any()          # negligible flow (20): never fire-moving
    assert r.delta_f[1, 0] == pytest.approx(math.pi / 2)
    with pytest.raises(InputError, match="f_bar"):
        motion_rule(u, v, 0.0, f_bar=4.0)


def test_gated_rule_uses_speed_when_the_camera_is_still():
    u = np.array([[1.0, 0.5, 0.01, 0.0]], np.float32)
    v = np.zeros_like(u)
    still = motion_rule_gated(u, v, (0.0, 0.0), c=0.0, min_speed=0.05)
    assert still.mask.tolist() == [[True, True, False, False]]
    moving = motion_rule_gated(u, v, (1.0, 0.0), c=0.0, min_speed=0.05)
    assert not moving.mask.any()                   # all parallel to the camera


def test_pyramid_level():
    assert pyramid_level((256, 400), 200) == 1
    assert pyramid_level((360, 640), 200) == 2
    assert pyramid_level((720, 1280), 200) == 3
    assert pyramid_level((100, 100), 200) == 0
    assert pyramid_level((16, 4000), 100) == 1     # never below 8 px on the short side


def _fractions(scene, masks):
    rigid = np.mean([(m & r).sum() / r.sum() for m, r in zip(masks, scene.rigid[1:], strict=True)])
    flick = np.mean([(m & f).sum() / f.sum()
                     for m, f in zip(masks, scene.flicker[1:], strict=True)])
    return rigid, flick


@pytest.mark.parametrize("pan", [(1.5, 0.5), (-1.0, 1.0)])
def test_rule_rejects_rigid_patch_and_keeps_flickering_one_under_camera_motion(pan):
    scene = render_scene(n=6, pan=pan)
    grays = [f.mean(axis=2).astype(np.float32) / 255 for f in scene.frames]
    masses = [flame_mass(f) for f in scene.frames]
    masks = []
    for k in range(1, len(scene.frames)):
        hu, hv = horn_schunck_coarse(grays[k - 1], grays[k], level=2, n_iter=100)
        f_alpha = camera_orientation(hu, hv)
        # The apparent scene motion is −pan (the view moves by +pan).
        assert float(angle_difference(f_alpha, math.atan2(-pan[1], -pan[0]))) < 0.25
        r = omt_flow(masses[k - 1], masses[k], max_iter=100)
        region = (masses[k - 1] + masses[k]) > 0.2
        masks.append(motion_rule(r.u, r.v, f_alpha, math.pi / 4, 0.1, region).mask)
    rigid, flick = _fractions(scene, masks)
    assert rigid < 0.03
    assert flick > 0.2


def test_rule_with_static_camera_and_rigid_copy_has_no_motion():
    scene = render_scene(n=3, pan=(0.0, 0.0), flicker=False)
    m0, m1 = flame_mass(scene.frames[1]), flame_mass(scene.frames[2])
    r = omt_flow(m0, m1)
    assert r.iterations == 0
    assert not motion_rule(r.u, r.v, 0.0).mask.any()


def test_affine_camera_fit_and_compensation():
    from firesight.flow.motion_rule import compensate, fit_affine_flow

    h, w, s = 30, 40, 4.0
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    X, Y = (x + 0.5) * s - 0.5, (y + 0.5) * s - 0.5                 # full-resolution centres
    a = np.array([[0.01, -0.02, 1.5], [0.015, 0.005, -0.7]])       # zoom/rotation + pan
    u = a[0, 0] * X + a[0, 1] * Y + a[0, 2]
    v = a[1, 0] * X + a[1, 1] * Y + a[1, 2]
    u[5:9, 5:9] += 6.0                                             # a "fire" moving on its own
    fit = fit_affine_flow(u.astype(np.float32), v.astype(np.float32), s)
    np.testing.assert_allclose(fit, a, atol=1e-4)
    # Compensating a translated texture by a pure pan brings it back.
    from firesight.synth import forest_floor

    tex = forest_floor(64, 96, 2).mean(axis=2).astype(np.float32) / 255
    pan = np.array([[0.0, 0.0, 4.0], [0.0, 0.0, 2.0]])             # full-res px, level s = 2
    shifted = np.roll(np.roll(tex, 1, axis=0), 2, axis=1)          # content moved by (2, 1)
    back = compensate(tex, pan, scale=2.0)
    inner = (slice(4, -4), slice(4, -4))
    np.testing.assert_allclose(back[inner], shifted[inner], atol=1e-5)
