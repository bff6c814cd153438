"""Static overlay pixels found from the sequence itself (``ir.overlay``)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from firesight.config import config_from_dict
from firesight.errors import InputError
from firesight.ir.overlay import StaticOverlay, overlay_enabled
from firesight.ir.thermal import gray_to_rgb
from firesight.methods.registry import make_detector
from firesight.types import Frame

from ..conftest import require_data


def _moving_scene(rng: np.random.Generator, n: int = 20, h: int = 96, w: int = 128):
    """Frames of a textured terrain panning 3 px/frame under a fixed white text overlay."""
    big = cv2.GaussianBlur(rng.integers(0, 255, (h, w + 3 * n + 8)).astype(np.uint8), (5, 5), 0)
    text = np.zeros((h, w), np.uint8)
    cv2.putText(text, "ALT 1028", (5, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, 255, 2)
    cv2.rectangle(text, (50, 40), (80, 70), 255, 1)  # a reticle
    over = text > 0
    frames = []
    for k in range(n):
        f = big[:, 3 * k:3 * k + w].copy()
        f[over] = 255
        frames.append(f)
    return frames, over


def test_overlay_found_on_a_moving_scene(rng):
    frames, over = _moving_scene(rng)
    ov = StaticOverlay()
    masks = [ov.update(f) for f in frames]
    assert not masks[0].any() and not masks[5].any()  # too few frames yet
    m = masks[-1]
    assert m[over].mean() > 0.98
    # the blur halo of static text is static too: look beyond 6 px of the overlay
    assert m[~cv2.dilate(over.view(np.uint8), np.ones((13, 13), np.uint8)).astype(bool)].mean() \
        < 0.01
    assert ov.moving


def test_fixed_camera_scene_with_the_motion_gate(rng):
    base = cv2.GaussianBlur(rng.integers(0, 255, (64, 64)).astype(np.uint8), (3, 3), 0)
    gated, plain = StaticOverlay(min_shift=0.3), StaticOverlay()
    for k in range(30):
        f = base.copy()
        f[30:34, 30:34] = 200 + (k % 5) * 10  # a flickering fire on a still scene
        m, m_plain = gated.update(f), plain.update(f)
    # with the gate, a still scene is never overlay; without it (the default: the user says
    # the camera moves) its static structure is, which is why ir.overlay is off by default
    assert not gated.moving and not m.any()
    assert m_plain[30:34, 30:34].all()


def test_overlay_setting():
    for m in ("ir-learned", "ir-plus", "ir", "ir-otsu"):  # off by default (module Limits)
        assert not overlay_enabled("auto", m)
    assert overlay_enabled("on", "ir") and not overlay_enabled("off", "ir-plus")
    with pytest.raises(InputError):
        overlay_enabled("maybe", "ir")


@pytest.mark.parametrize("method", ["ir-plus", "ir-learned", "ir", "ir-otsu"])
def test_every_thermal_method_ignores_the_overlay(rng, method):
    frames, over = _moving_scene(rng, n=24, h=128, w=160)  # ir-learned needs ≥ 160×120
    cfg = config_from_dict({"ir": {"overlay": "on"}})
    det = make_detector(method, cfg)
    for k, f in enumerate(frames):
        res = det.process(Frame(gray_to_rgb(f), k, k / 25, f"{k}", "s", ir=f))
    assert not (res.mask & over).any()
    assert res.stages["overlay"][over].mean() > 0.98


@pytest.mark.realdata
def test_airborne_flir_overlay_is_suppressed():
    clip = require_data("thermal-video", "airborne-flir-fire.mp4")
    cap = cv2.VideoCapture(str(clip))
    ov = StaticOverlay()
    frames = []
    for _ in range(120):
        ok, img = cap.read()
        assert ok
        a = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        frames.append(a)
        m = ov.update(a)
    cap.release()
    # the burned-in header text "A.L.E." and the heading scale sit in the top band (rows
    # 20–75 of 480) between the black side bars; the scene centre is not overlay
    top = m[20:75, 100:540]
    bright = frames[-1][20:75, 100:540] > 200
    assert top[bright].mean() > 0.8
    assert m[150:330, 150:490].mean() < 0.05
