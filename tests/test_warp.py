"""The camera-motion helper :mod:`firesight.warp`: known homographies, exact warped masks."""

from __future__ import annotations

import numpy as np
import pytest

from firesight.errors import InputError
from firesight.synth import render_clip
from firesight.warp import camera_path, warp_clip


@pytest.fixture(scope="module")
def clip():
    return render_clip(n_frames=12, size=(96, 160), fire_start=0, distractor=False)


def test_zero_motion_is_the_identity(clip):
    w = warp_clip(clip.frames, clip.masks, pan_px=0, zoom_amp=0, shake_px=0, rotate_deg=0,
                  base_zoom=1.0)
    np.testing.assert_allclose(w.homographies, np.broadcast_to(np.eye(3), (12, 3, 3)),
                               atol=1e-12)
    np.testing.assert_array_equal(w.frames, clip.frames)
    np.testing.assert_array_equal(w.masks, clip.masks)


def test_masks_follow_the_homography(clip):
    w = warp_clip(clip.frames, clip.masks, seed=3)
    assert w.frames.shape == clip.frames.shape and w.masks.dtype == bool
    for k in (0, 6, 11):
        ys, xs = np.nonzero(clip.masks[k])
        src = np.array([xs.mean(), ys.mean(), 1.0])
        dst = w.homographies[k] @ src
        ys2, xs2 = np.nonzero(w.masks[k])
        assert np.hypot(xs2.mean() - dst[0] / dst[2], ys2.mean() - dst[1] / dst[2]) < 1.5
        zoom = np.sqrt(abs(np.linalg.det(w.homographies[k][:2, :2])))
        assert w.masks[k].sum() == pytest.approx(clip.masks[k].sum() * zoom**2, rel=0.1)


def test_camera_path_is_smooth_and_moving():
    hs = camera_path(60, (256, 400), seed=1, pan_px=1.5, shake_px=0.6)
    centre = np.array([199.5, 127.5, 1.0])
    pts = np.array([h @ centre for h in np.linalg.inv(hs)])[:, :2]   # where the view looks
    steps = np.hypot(*np.diff(pts, axis=0).T)
    assert steps.max() < 4.0                 # smooth: a few px per frame at most
    assert steps.mean() > 0.5                # and really moving
    zooms = [np.sqrt(np.linalg.det(h[:2, :2])) for h in hs]
    assert 1.15 < min(zooms) < max(zooms) < 1.35


def test_bad_input(clip):
    with pytest.raises(InputError, match="frames"):
        warp_clip(clip.frames.astype(np.float32), clip.masks)
    with pytest.raises(InputError, match="masks"):
        warp_clip(clip.frames, clip.masks[:3])
    with pytest.raises(InputError, match="n"):
        camera_path(0, (10, 10))
