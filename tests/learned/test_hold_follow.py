"""The held region follows the camera (``[learned] fire_verifier_hold_follow``,
:meth:`FireHold.follow`: the affine camera fit of tracked corners between consecutive frames)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from firesight.config import Config
from firesight.config.presets import with_settings
from firesight.flow.camera_motion import FrameShift
from firesight.methods.learned import FireHold, LearnedDetector
from firesight.types import Frame


def _scene(h: int = 300, w: int = 480, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return cv2.GaussianBlur(rng.integers(0, 255, (h, w, 3), np.uint8), (9, 9), 3)


def _view(scene: np.ndarray, x: int, y: int, h: int = 240, w: int = 320) -> np.ndarray:
    """The camera's view with its top-left corner at scene pixel (x, y)."""
    return np.ascontiguousarray(scene[y:y + h, x:x + w])


class _Hold:
    """A :class:`FireHold` and the camera-motion estimate the detector gives it."""

    def __init__(self, follow: bool):
        self.hold = FireHold(with_settings(Config(), {"learned": {
            "fire_verifier_hold": 0.3, "fire_verifier_hold_radius": 0,
            "fire_verifier_hold_frames": 5, "fire_verifier_hold_follow": follow}}))
        self.motion = FrameShift()
        self.get, self.update = self.hold.get, self.hold.update

    def follow(self, image: np.ndarray) -> None:
        self.motion.advance(image)
        self.hold.follow(self.motion)

    def reset(self) -> None:
        self.hold.reset()
        self.motion.reset()


def _hold(follow: bool) -> _Hold:
    return _Hold(follow)


def test_the_held_region_moves_with_the_camera_and_stays_without_follow() -> None:
    """The scene pans 8 px to the right per frame: the region verified on the first frame is
    where the flame is on the next three (to a pixel), and stays put without follow."""
    s = _scene()
    views = [_view(s, 60 - 8 * k, 30) for k in range(4)]  # the scene pans right 8 px / frame
    flame = np.zeros((240, 320), bool)
    flame[100:110, 150:160] = True
    for follow, expected_x in ((True, [150, 158, 166, 174]), (False, [150] * 4)):
        h = _hold(follow)
        for k, v in enumerate(views):
            h.follow(v)
            if k == 0:
                h.update(flame)  # verified on the first frame only
                continue
            got = h.get(v.shape)
            assert got is not None and abs(int(got.sum()) - 100) <= 20
            y0, x0 = np.argwhere(got).min(0)
            assert abs(y0 - 100) <= 1 and abs(x0 - expected_x[k]) <= 1
            h.update(np.zeros_like(flame))
    # the part shifted out of the frame is not held; reset forgets the last frame
    edge = np.zeros_like(flame)
    edge[100:110, 300:310] = True
    h = _hold(True)
    h.follow(views[0])
    h.update(edge)
    h.follow(views[2])  # 16 px to the right: columns 316 … 319 are left
    got = h.get((240, 320))
    assert got is not None and 30 <= got.sum() <= 50 and got[101:109, 317:320].all()
    assert not got[:, :300].any()
    h.reset()
    h.follow(views[3])
    assert h.get((240, 320)) is None


def test_the_detector_times_the_following_hold_only_when_on() -> None:
    from firesight.synth import render_clip

    clip = render_clip(8, pan_px_per_frame=4.0)
    for follow in (True, False):
        det = LearnedDetector(with_settings(Config(), {"learned": {
            "fire_verifier": "shipped", "fire_verifier_hold": 0.3,
            "fire_verifier_hold_follow": follow}}), ("fire",))
        r = [det.process(Frame(np.asarray(f), k, k / 25, "pan")) for k, f in
             enumerate(clip.frames)]
        assert all(("hold" in x.timings) == follow for x in r)


def test_a_textureless_view_leaves_the_held_region_where_it_was() -> None:
    h = _hold(True)
    flat = np.full((240, 320, 3), 90, np.uint8)
    flame = np.zeros((240, 320), bool)
    flame[100:110, 150:160] = True
    h.follow(flat)
    h.update(flame)
    h.follow(flat.copy())  # no corners: no fit
    assert np.array_equal(h.get((240, 320)), flame)


def _clip_folder(root, n: int = 10) -> None:
    from firesight.synth import render_clip

    clip = render_clip(n)
    d = root / "clip-1"
    (d / "frames").mkdir(parents=True)
    (d / "masks").mkdir()
    for k, (f, m) in enumerate(zip(clip.frames, clip.masks, strict=True)):
        cv2.imwrite(str(d / "frames" / f"{k + 1:04d}.png"), cv2.cvtColor(np.asarray(f),
                                                                         cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(d / "masks" / f"{k + 1:04d}.png"), (np.asarray(m) > 0).astype(np.uint8)
                    * 255)


def test_the_pan_script_scores_a_clip_as_filmed_and_panned(tmp_path, capsys) -> None:
    from tests.conftest import load_script

    m = load_script("learned_pan")
    _clip_folder(tmp_path)
    assert m.main([str(tmp_path), "--pans", "0,6", "--settings", "a={}",
                   "--settings", 'b={"fire_verifier_hold_follow": true}']) == 0
    rows = [r for r in capsys.readouterr().out.splitlines() if r.startswith("| clip-1")]
    assert [r.split(" | ")[1:3] for r in rows] == [["0", "a"], ["0", "b"], ["6", "a"], ["6", "b"]]
    found = [float(r.split(" | ")[3]) for r in rows]
    assert all(0 < f <= 1 for f in found)  # the synthetic fire is found (from frame 6 on)
    # as filmed (a still camera), following the camera changes nothing
    assert rows[0].split(" | ")[3:] == rows[1].split(" | ")[3:]
    assert m.main([str(tmp_path / "none")]) == 2
    with pytest.raises(SystemExit):
        m.main([str(tmp_path), "--settings", "x=[1]"])


def test_the_pan_script_reads_sections_and_learned_keys() -> None:
    from tests.conftest import load_script

    m = load_script("learned_pan")
    assert m.as_config({"fire_verifier_hold": 0.2, "tracker": {"follow_camera": True}}) == {
        "learned": {"fire_verifier_hold": 0.2}, "tracker": {"follow_camera": True}}
    assert m.as_config({"learned": {"fire_verifier_hold": 0.2}, "fire_verifier_hold_frames": 3}
                       ) == {"learned": {"fire_verifier_hold": 0.2,
                                         "fire_verifier_hold_frames": 3}}


def test_the_learned_preset_tracks_with_the_detectors_own_motion_estimate() -> None:
    """One camera-motion fit a frame serves the hold and the tracker: the tails share the
    detector's estimate (the detector advances it), and only the preset turns tracking on."""
    from firesight.methods.registry import make_detector

    det = make_detector("learned-fire-smoke")
    assert det.config.tracker.follow_camera
    assert det.motion is not None
    assert all(t.motion is det.motion and not t._own_motion for t in det.tails.values())
    plain = LearnedDetector(Config(), ("fire",))
    assert plain.motion is None and plain.tail.motion is None
