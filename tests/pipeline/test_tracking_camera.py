"""Tracks that follow the camera (``[tracker] follow_camera``): :class:`FrameShift` measures the
camera's translation between consecutive frames, :meth:`Tracker.update` moves every live track
by it before association, and :class:`MaskTracker` wires the two."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from firesight.config import Config
from firesight.config.presets import with_settings
from firesight.flow import camera_motion
from firesight.flow.camera_motion import FrameShift
from firesight.pipeline.detector import MaskTracker, Stopwatch
from firesight.pipeline.tracking import Tracker
from firesight.types import Blob, Frame


def _scene(h: int = 300, w: int = 900, seed: int = 0) -> np.ndarray:
    """Smooth texture (blobs of ~8 px): corners the shift estimate follows at 20 px/frame."""
    rng = np.random.default_rng(seed)
    s = cv2.GaussianBlur(rng.integers(0, 255, (h, w, 3), np.uint8), (0, 0), 4)
    return cv2.normalize(s, None, 0, 255, cv2.NORM_MINMAX)


def _blob(x: int, y: int, size: int = 10) -> Blob:
    return Blob(1, size * size, (x, y, size, size), (x + size / 2 - 0.5, y + size / 2 - 0.5))


def test_a_track_moved_by_the_camera_keeps_its_id_where_image_positions_lose_it() -> None:
    """A fire fixed in the scene, the camera panning 30 px/frame, seen on frames 0, 1 and 4:
    moved by the shift (accumulated over the two missed frames, 90 px in all) it is one track;
    compared in image coordinates (the default) it starts a new one."""
    xs = {0: 300, 1: 330, 4: 420}
    ids = {}
    for follow in (True, False):
        tr = Tracker(max_distance=40)
        got = []
        for k in range(5):
            blobs = [_blob(xs[k], 100)] if k in xs else []
            pairs = tr.update(blobs, k, (30.0, 0.0) if follow and k else None)
            got += [t.id for _b, t in pairs]
        ids[follow] = got
    assert ids[True] == [1, 1, 1]
    assert ids[False] == [1, 1, 2]


def test_the_offset_is_cleared_when_the_track_is_seen_again() -> None:
    tr = Tracker()
    (_, t), = tr.update([_blob(100, 100)], 0)
    tr.update([], 1, (5.0, -2.0))
    tr.update([], 2, (5.0, -2.0))
    assert t.offset == (10.0, -4.0)
    (_, t2), = tr.update([_blob(110, 96)], 3, (0.5, 0.5))
    assert t2 is t and t.offset == (0.0, 0.0)


def test_frame_shift_measures_a_known_pan_once_per_frame(monkeypatch) -> None:
    s = _scene()
    views = [np.ascontiguousarray(s[30:270, 400 - 8 * k:720 - 8 * k]) for k in range(3)]
    assert views[0].shape == (240, 320, 3)
    calls = []
    real = camera_motion.fit_shift_features
    monkeypatch.setattr(camera_motion, "fit_shift_features",
                        lambda *a, **k: calls.append(1) or real(*a, **k))
    m = FrameShift()
    m.advance(views[0])
    assert m.get() is None and m.shape == (240, 320)  # no previous frame
    for v in views[1:]:
        m.advance(v)
        d = m.get()
        assert d is not None and abs(d[0] - 8) <= 0.5 and abs(d[1]) <= 0.5
        assert m.get() == d
    assert len(calls) == 2  # asked twice a frame, fitted once
    m.reset()
    m.advance(views[2])
    assert m.get() is None


def test_frame_shift_gives_none_on_a_still_textureless_or_resized_view() -> None:
    s = _scene()
    view = np.ascontiguousarray(s[30:270, 100:420])
    m = FrameShift()
    m.advance(view)
    m.advance(view.copy())
    assert m.get() is None  # a still camera: under min_px
    m.advance(np.full((240, 320, 3), 90, np.uint8))
    m.advance(np.full((240, 320, 3), 90, np.uint8))
    assert m.get() is None  # no corners
    m.advance(view)
    m.advance(np.ascontiguousarray(s[0:200, 0:300]))
    assert m.get() is None  # another size: no previous frame of it


def test_frame_shift_reads_grey_rgba_and_float_frames() -> None:
    s = _scene()
    a = np.ascontiguousarray(s[30:270, 400:720])
    b = np.ascontiguousarray(s[30:270, 392:712])
    grey = [cv2.cvtColor(x, cv2.COLOR_RGB2GRAY) for x in (a, b)]
    for pair in ([cv2.cvtColor(x, cv2.COLOR_RGB2RGBA) for x in (a, b)], grey,
                 [g.astype(np.float32) * 40.0 + 1000.0 for g in grey]):
        m = FrameShift()
        m.advance(pair[0])
        m.advance(pair[1])
        d = m.get()
        assert d is not None and abs(d[0] - 8) <= 0.5


@pytest.mark.parametrize("follow", [True, False])
def test_the_tail_follows_the_camera_only_when_asked(follow: bool) -> None:
    """Frames of a scene panning 20 px/frame, a fire fixed in the scene detected on frames 0, 1
    and 4 (60 px on, beyond ``max_distance``): with ``[tracker] follow_camera`` the tail keeps
    one id, without it two."""
    s = _scene()
    cfg = with_settings(Config(), {"tracker": {"follow_camera": follow}})
    tail = MaskTracker(cfg, "fire")
    assert (tail.motion is not None) == follow
    ids = []
    for k in range(5):
        x0 = 500 - 20 * k  # the view's left edge in the scene
        img = np.ascontiguousarray(s[30:270, x0:x0 + 320])
        cand = np.zeros((240, 320), bool)
        if k in (0, 1, 4):
            fx = 560 - x0  # the fire at scene column 560
            cand[100:112, fx:fx + 12] = True
        r = tail(Frame(img, k, k / 25.0, f"{k:04d}"), cand, Stopwatch())
        ids += [d.track_id for d in r.detections]
    assert ids == ([1, 1, 1] if follow else [1, 1, 2])
    tail.reset()
    assert tail.motion is None or tail.motion.shape is None


def test_a_shared_estimate_is_not_advanced_by_the_tail() -> None:
    cfg = with_settings(Config(), {"tracker": {"follow_camera": True}})
    shared = FrameShift()
    tail = MaskTracker(cfg, "fire", motion=shared)
    assert tail.motion is shared
    img = np.zeros((40, 40, 3), np.uint8)
    tail(Frame(img, 0, 0.0, "0000"), np.zeros((40, 40), bool), Stopwatch())
    assert shared.shape is None  # the owner advances it, not the tail
