"""Methods ``visible`` / ``visible-plus``: stages, defined edge cases, bad input, real data."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest

from firesight.config import Config, config_from_dict
from firesight.errors import ConfigError, InputError
from firesight.methods.registry import make_detector, method_names
from firesight.methods.visible import VisibleDetector
from firesight.types import Frame
from tests.flow.motion_scene import render_scene

from ..conftest import require_data


def frames_of(images, source="test"):
    return [Frame(img, k, k / 25, f"{k:04d}", source) for k, img in enumerate(images)]


@pytest.fixture(scope="module")
def scene():
    return render_scene(n=8, pan=(1.5, 0.5))


def test_registered_methods():
    assert {"visible", "visible-plus"} <= set(method_names())
    assert make_detector("visible").name == "visible"
    assert make_detector("visible-plus").name == "visible-plus"


def test_stages_timings_and_blob_features(scene):
    det = make_detector("visible")
    results = [det.process(f) for f in frames_of(scene.frames)]
    first = results[0]
    assert not first.stages["motion"].any() and not first.mask.any()   # no previous frame
    assert first.detections == ()
    for r in results:
        assert set(r.stages) >= {"colour", "motion", "candidate", "opening"}
        assert all(m.dtype == bool and m.shape == r.frame.shape for m in r.stages.values())
        assert set(r.timings) >= {"colour", "flow_hs", "mass", "flow_omt", "motion", "opening",
                                  "blobs", "tracking"}
        np.testing.assert_array_equal(r.stages["candidate"],
                                      r.stages["colour"] & r.stages["motion"])
    dets = [d for r in results[1:] for d in r.detections]
    assert dets, "the flickering patch is detected"
    for d in dets:
        assert {"f1", "f2", "delta_f"} <= set(d.features)
        assert all(np.isfinite(v) for v in d.features.values())
        assert 0 <= d.features["delta_f"] <= np.pi
    # The detections lie on the flickering patch, not on the rigid one.
    hit = [r.mask & f for r, f in zip(results[1:], scene.flicker[1:], strict=True)]
    rigid = [r.mask & g for r, g in zip(results[1:], scene.rigid[1:], strict=True)]
    assert sum(int(h.sum()) for h in hit) > 20 * max(1, sum(int(g.sum()) for g in rigid))


def test_constant_images_give_empty_masks_not_nan():
    det = VisibleDetector()
    for img in [np.zeros((64, 96, 3), np.uint8), np.full((64, 96, 3), 200, np.uint8),
                np.full((64, 96, 3), (255, 140, 0), np.uint8)] * 2:
        r = det.process(Frame(img, 0, 0.0, "c"))
        assert not r.stages["motion"].any()
        assert all(np.isfinite(v) for v in det.last.values())


def test_frames_of_different_size_raise_and_reset_recovers(scene):
    det = VisibleDetector()
    det.process(frames_of(scene.frames)[0])
    small = cv2.resize(scene.frames[1], (100, 64))
    with pytest.raises(InputError, match="differs from the previous frame"):
        det.process(Frame(small, 1, 0.04, "0001"))
    det.reset()
    assert not det.process(Frame(small, 0, 0.0, "0000")).mask.any()   # a new first frame


def test_single_frame_source_has_no_detections(scene):
    r = make_detector("visible-plus").process(frames_of(scene.frames[:1])[0])
    assert not r.mask.any() and not r.alarm


def test_motion_config_section():
    cfg = config_from_dict({"motion": {"rule": {"f_bar": 1.0, "c": 0.2}, "decision": "gated"}})
    assert cfg.motion.rule.f_bar == 1.0 and cfg.motion.decision == "gated"
    with pytest.raises(ConfigError, match="motion"):
        config_from_dict({"motion": {"decision": "magic"}})
    with pytest.raises(ConfigError, match="motion.nope"):
        config_from_dict({"motion": {"nope": 1}})
    assert Config().motion.decision == "thesis"


def _clip(name: str, n: int):
    folder = require_data("visible-fire-video", name)
    frames = sorted((folder / "frames").glob("*.jpg"))[:n]
    imgs = [cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB) for f in frames]
    masks = [cv2.imread(str(Path(folder, "masks", f.stem + ".png")), 0) > 127 for f in frames]
    return imgs, masks


def _precision_recall(method: str, imgs, masks) -> tuple[float, float]:
    det = make_detector(method)
    tp = fp = fn = 0
    for f, gt in zip(frames_of(imgs, "real"), masks, strict=True):
        m = det.process(f).mask
        tp += int((m & gt).sum())
        fp += int((m & ~gt).sum())
        fn += int((~m & gt).sum())
    return tp / max(tp + fp, 1), tp / max(tp + fn, 1)


def _precision(method: str, imgs, masks) -> float:
    return _precision_recall(method, imgs, masks)[0]


@pytest.mark.realdata
def test_visible_beats_the_colour_rule_precision_on_a_real_clip():
    imgs, masks = _clip("visifire-02-controlled2", 40)
    p_rule = _precision("rule:lab-thesis", imgs, masks)
    p_vis = _precision("visible", imgs, masks)
    assert p_vis > p_rule + 0.05


def _detected_on(det, scene) -> tuple[int, int]:
    """Pixels ``det`` detects on the scene's rigid and on its flickering object, all frames."""
    rigid = flick = 0
    for f, r_mask, f_mask in zip(frames_of(scene.frames), scene.rigid, scene.flicker,
                                 strict=True):
        m = det.process(f).mask
        rigid += int((m & r_mask).sum())
        flick += int((m & f_mask).sum())
    return rigid, flick


@pytest.mark.parametrize("method, pan", [
    ("visible", (1.5, 0.5)),
    ("visible-plus", (1.5, 0.5)),
    # A still camera: f_α is the direction of noise, the thesis rule (24) keeps only a random
    # part of the fire (see docs/notes/motion.md); the gated rule of visible-plus handles it.
    ("visible-plus", (0.0, 0.0)),
    # A fast pan (8 px/frame): the rigid patch still has no residual motion.
    ("visible-plus", (8.0, 3.0)),
    ("visible-plus-lab", (8.0, 3.0)),
])
def test_methods_reject_the_rigid_patch_and_keep_the_flickering_one(method, pan):
    scene = render_scene(n=7, pan=pan)
    det = make_detector(method)
    rigid, flick = _detected_on(det, scene)
    assert flick > 200
    assert rigid <= 0.02 * flick


def test_plus_config_respects_user_keys():
    from firesight.config.presets import load_preset
    from firesight.methods.visible import plus_config

    preset = load_preset("visible-plus")
    cfg = plus_config(config_from_dict({"motion": {"support": {"memory": 5},
                                                   "rule": {"f_bar": 1.2}}}))
    assert cfg.motion.support.memory == 5 and cfg.motion.rule.f_bar == 1.2
    assert cfg.motion.decision == preset["motion"]["decision"] == "compensated"
    assert (make_detector("visible-plus").config.motion.support.density
            == preset["motion"]["support"]["density"] == 0.2)


def test_a_user_value_equal_to_the_default_beats_the_preset():
    """Asking for the default explicitly is a choice: the preset must not override it."""
    from firesight.methods.visible import plus_config

    default = Config().motion
    cfg = plus_config(config_from_dict({"motion": {"support": {"memory": 1},
                                                   "camera": {"model": "hs"}}}))
    assert cfg.motion.support.memory == default.support.memory == 1
    assert cfg.motion.camera.model == default.camera.model == "hs"
    assert cfg.motion.support.density == 0.2  # keys the user did not name: the preset's
    # the same through an old flat key
    old = plus_config(config_from_dict({"motion": {"memory": 1}}))
    assert old.motion.support.memory == 1 and old.motion.camera.model == "homography"
    # a config built in code: a value that differs from the default is the user's
    coded = plus_config(Config(motion=dataclasses.replace(
        default, support=dataclasses.replace(default.support, memory=7))))
    assert coded.motion.support.memory == 7


def test_plus_config_uses_chen_unless_the_user_chose_a_rule():
    from firesight.methods.visible import plus_config

    assert make_detector("visible-plus").config.colour.rule == "chen"
    assert make_detector("visible").config.colour.rule == "lab-thesis"
    assert plus_config(config_from_dict({"colour": {"rule": "hsi"}})).colour.rule == "hsi"
    # the thesis rule asked for by name is kept too
    assert plus_config(config_from_dict({"colour": {"rule": "lab-thesis"}})).colour.rule \
        == "lab-thesis"
    # visible-plus-lab keeps the configured rule and takes the motion preset
    lab = make_detector("visible-plus-lab").config
    assert lab.colour.rule == "lab-thesis" and lab.motion.decision == "compensated"


def test_nested_motion_sections_and_old_flat_keys():
    new = config_from_dict({"motion": {"omt": {"iter": 40}, "camera": {"model": "features"}}})
    with pytest.warns(DeprecationWarning, match="motion.omt.iter"):
        old = config_from_dict({"motion": {"omt_iter": 40, "camera_model": "features"}})
    assert new == old and new.motion.omt.iter == 40
    with pytest.raises(ConfigError, match="given twice"):
        config_from_dict({"motion": {"omt_iter": 40, "omt": {"iter": 41}}})
    with pytest.raises(ConfigError, match="motion.camera.model.*'homography'"):
        config_from_dict({"motion": {"camera": {"model": "magic"}}})
    with pytest.raises(ConfigError, match="motion.omt.solver"):
        config_from_dict({"motion": {"omt_solver": "magic"}})


@pytest.mark.realdata
def test_visible_plus_beats_the_thesis_colour_rule_on_a_real_clip():
    """The improved method is more precise than the thesis's rule and keeps ≥ 90 % of its recall
    (visifire-02, first 40 frames; measured 0.82 / 0.88 vs 0.45 / 0.79 on the whole clip)."""
    imgs, masks = _clip("visifire-02-controlled2", 40)
    p_rule, r_rule = _precision_recall("rule:lab-thesis", imgs, masks)
    p_plus, r_plus = _precision_recall("visible-plus", imgs, masks)
    assert p_plus > p_rule + 0.1
    assert r_plus >= 0.9 * r_rule


@pytest.mark.parametrize("method", ["visible-plus", "visible-plus-lab"])
def test_static_roof_under_uav_pitch_and_roll_is_rejected(method):
    """A body-fixed camera on a pitching/rolling quadrotor (the simulator's forest missions):
    a static red roof entering through the frame border must not be detected; the flickering
    patch still is (docs/notes/motion.md, "Static fire-coloured objects under UAV motion")."""
    from tests.flow.motion_scene import render_uav_scene

    scene = render_uav_scene()
    det = make_detector(method)
    rigid, flick = _detected_on(det, scene)
    assert sum(int(r.sum()) for r in scene.rigid) > 15000     # the roof is in view
    assert flick > 0.7 * sum(int(f.sum()) for f in scene.flicker[1:])
    assert rigid <= 0.02 * flick


def test_the_affine_level_compensation_lets_the_roof_through():
    """The failure this guards against: the previous settings (affine camera model, the
    previous frame's mass warped on the coarse OMT level, a fixed residual speed) flag the
    static roof as fire on most frames it is in view."""
    from tests.flow.motion_scene import render_uav_scene

    scene = render_uav_scene()
    old = config_from_dict({"motion": {"camera": {"model": "features", "compensation": "mass",
                                                  "residual_gate": 0.0}}})
    det = make_detector("visible-plus", old)
    rigid = sum(int((det.process(f).mask & r).sum())
                for f, r in zip(frames_of(scene.frames), scene.rigid, strict=True))
    assert rigid > 0.5 * sum(int(r.sum()) for r in scene.rigid)


def test_uav_motion_keys_of_the_motion_section():
    cfg = config_from_dict({"motion": {"camera": {"model": "homography", "compensation": "frame",
                                                  "residual_gate": 2.0}}})
    assert cfg.motion.camera.compensation == "frame" and cfg.motion.camera.residual_gate == 2.0
    for bad in ({"compensation": "image"}, {"residual_gate": -1.0},
                {"model": "projective"}, {"registration_slack": -0.5}):
        with pytest.raises(ConfigError, match="motion.camera"):
            config_from_dict({"motion": {"camera": bad}})
    plus = make_detector("visible-plus").config.motion.camera
    assert (plus.model, plus.compensation, plus.residual_gate) == ("homography", "frame", 0.75)
    thesis = make_detector("visible").config.motion.camera  # the thesis method is unchanged
    assert (thesis.model, thesis.compensation, thesis.residual_gate) == ("hs", "mass", 0.0)


def test_region_decision_keeps_whole_components_and_nothing_without_motion():
    """``support.region_fraction``: a colour component is kept whole iff enough of it moves;
    with no fire-moving pixel at all the result is empty (the fast path skips the labelling)."""
    det = make_detector("visible-plus-lab")
    colour = np.zeros((40, 60), bool)
    colour[5:15, 5:15] = True  # 100 px
    colour[20:30, 30:50] = True  # 200 px
    cand = np.zeros_like(colour)
    cand[5:10, 5:15] = True  # half of the first component
    cand[20:22, 30:35] = True  # 5 % of the second
    out = det._region_decision(colour, cand, 0.3)
    assert out.dtype == bool and out.shape == colour.shape
    assert np.array_equal(out[:16], colour[:16]) and not out[16:].any()
    empty = det._region_decision(colour, np.zeros_like(colour), 0.3)
    assert empty.dtype == bool and empty.shape == colour.shape and not empty.any()


@pytest.mark.parametrize("seed", range(12))
def test_region_decision_equals_the_labelling_with_statistics(seed):
    """The region decision labels without statistics and counts on the colour pixels only:
    the same mask as the straightforward ``connectedComponentsWithStats`` form, on random
    masks of many components (sparse to nearly full, touching the borders) and fractions."""

    rng = np.random.default_rng(seed)
    h, w = 120, 160
    noise = cv2.GaussianBlur(rng.standard_normal((h, w)), (0, 0), 1.0 + seed % 4)
    colour = noise > np.quantile(noise, [0.97, 0.8, 0.5, 0.02][seed % 4])
    motion = cv2.GaussianBlur(rng.standard_normal((h, w)), (0, 0), 3.0) > 0.2
    candidate = colour & motion
    det = make_detector("visible-plus-lab")
    for fraction in (0.0, 0.15, 0.5, 1.0):
        out = det._region_decision(colour, candidate, fraction)
        ref = _region_decision_reference(colour, candidate, fraction)
        assert out.dtype == bool and np.array_equal(out, ref)
    full = np.ones((h, w), bool)
    assert np.array_equal(det._region_decision(full, candidate, 0.15),
                          _region_decision_reference(full, candidate, 0.15))


def _region_decision_reference(colour: np.ndarray, candidate: np.ndarray,
                               fraction: float) -> np.ndarray:
    """:meth:`VisibleDetector._region_decision` by ``cv2.connectedComponentsWithStats`` (the
    straightforward form, the reference of the test below)."""
    if not candidate.any():
        return np.zeros_like(colour)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(colour.view(np.uint8),
                                                           connectivity=8)
    if n <= 1:
        return candidate
    moving = np.bincount(labels[candidate], minlength=n)
    keep = (moving >= fraction * stats[:, cv2.CC_STAT_AREA]) & (moving > 0)
    keep[0] = False
    out = np.zeros_like(colour)
    for lab in np.flatnonzero(keep):
        x, y, w, h = stats[lab, :4]
        box = (slice(y, y + h), slice(x, x + w))
        out[box] |= labels[box] == lab
    return out
