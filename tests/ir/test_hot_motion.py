"""Hot objects (44)–(50) and the LK motion rule (51)–(54) on known cases and synthetic scenes."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from firesight.config import Config
from firesight.errors import InputError
from firesight.flow.lucas_kanade import Flow
from firesight.ir.hot import hot_objects
from firesight.ir.motion_rule import incoherent_blobs, motion_rule
from firesight.ir.thermal import gray_to_rgb
from firesight.methods.ir import IRDetector
from firesight.segment.otsu import otsu_threshold
from firesight.types import Frame


def test_hot_objects_alpha_beta_and_floor(rng):
    a = rng.normal(40, 5, (60, 80)).clip(0, 255).astype(np.uint8)
    a[10:20, 10:20] = 200
    a[40:50, 50:60] = 150
    hot = hot_objects(a)
    assert hot.threshold == otsu_threshold(a)
    assert hot.alpha[10:20, 10:20].all() and hot.alpha[40:50, 50:60].all()
    assert hot.alpha.sum() == 200
    np.testing.assert_array_equal(hot.beta, np.where(hot.alpha, a, 0))
    temp = a.astype(np.float32) * 2.0  # 200 → 400 °C, 150 → 300 °C
    floored = hot_objects(a, temperature_c=temp, min_temperature_c=350.0)
    assert floored.alpha.sum() == 100 and floored.alpha[10:20, 10:20].all()
    with pytest.raises(InputError):
        hot_objects(a.astype(np.float32))


def _flow(u, v, valid=None):
    u = np.asarray(u, np.float32)
    v = np.asarray(v, np.float32)
    valid = np.ones(u.shape, bool) if valid is None else valid
    return Flow(u, v, valid, np.ones(u.shape, np.float32))


def test_rule_known_answer_literal_formulas():
    # 1×5 hot pixels: directions 0, π/2, π, 3π/2, π/4, speeds 1, 1, 1, 1, 3
    ang = np.array([0, np.pi / 2, np.pi, 3 * np.pi / 2, np.pi / 4])
    sp = np.array([1, 1, 1, 1, 3.0])
    f = _flow([sp * np.cos(ang)], [sp * np.sin(ang)])
    res = motion_rule(np.ones((1, 5), bool), f, "literal", "frame")
    a_k = ang.mean()
    b_k = ((ang - a_k) ** 2).sum() / 4
    c_k, e_k = sp.mean(), ((sp - sp.mean()) ** 2).sum() / 4
    assert res.stats.a_k[0] == pytest.approx(a_k, abs=1e-5)
    assert res.stats.b_k[0] == pytest.approx(b_k, abs=1e-5)
    assert res.stats.c_k[0] == pytest.approx(c_k, abs=1e-5)
    assert res.stats.e_k[0] == pytest.approx(e_k, abs=1e-5)
    want = ((ang - a_k) ** 2 > b_k) & ((sp - c_k) ** 2 > e_k)
    np.testing.assert_array_equal(res.fire[0], want)


def test_circular_variant_handles_wraparound():
    # coherent flow pointing right, directions just above 0 and just below 2π
    ang = np.array([0.05, 0.1, 2 * np.pi - 0.05, 2 * np.pi - 0.1, 0.0, 0.02])
    f = _flow([np.cos(ang)], [np.sin(ang)])
    hot = np.ones((1, 6), bool)
    lit = motion_rule(hot, f, "literal")
    circ = motion_rule(hot, f, "circular")
    assert lit.stats.b_k[0] > 5.0  # the literal mean ≈ π: a huge spurious spread
    assert circ.stats.b_k[0] < 0.01
    assert circ.stats.a_k[0] == pytest.approx(0.0, abs=0.05) or \
        circ.stats.a_k[0] == pytest.approx(2 * np.pi, abs=0.05)


def test_invalid_flow_is_never_fire_and_small_groups_decide_nothing():
    u = np.array([[1.0, -2.0, 0.5, 3.0]])
    valid = np.array([[True, False, False, False]])
    res = motion_rule(np.ones((1, 4), bool), _flow(u, np.zeros_like(u), valid))
    assert not res.fire.any() and res.stats.k[0] == 1 and np.isnan(res.stats.b_k[0])
    with pytest.raises(InputError, match="scope"):
        motion_rule(np.ones((1, 4), bool), _flow(u, u), scope="pixel")


def scene(n: int = 8, h: int = 120, w: int = 200, seed: int = 0, dx: int = 1, dy: int = 0):
    """A textured hot square moving rigidly (dx, dy) px/frame and a flickering hot blob."""
    rng = np.random.default_rng(seed)
    tex = cv2.GaussianBlur(rng.random((40, 40)).astype(np.float32), (0, 0), 1.5)
    tex = (tex - tex.min()) / (tex.max() - tex.min())
    bgt = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 3)
    bgt = (bgt - bgt.min()) / (bgt.max() - bgt.min())
    yy, xx = np.mgrid[0:h, 0:w]
    frames = []
    for k in range(n):
        img = 30 + 20 * bgt
        y0, x0 = 40 + dy * k, 30 + dx * k
        img[y0:y0 + 30, x0:x0 + 30] = 170 + 70 * tex[5:35, 5:35]
        r = 14 + 3 * rng.random()
        blob = (xx - 145) ** 2 + (yy - 60) ** 2 < r * r
        flick = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 1.5)
        flick = (flick - flick.min()) / (flick.max() - flick.min())
        img[blob] = (170 + 80 * flick)[blob]
        frames.append(np.clip(img, 0, 255).astype(np.uint8))
    square = np.zeros((h, w), bool)
    y0, x0 = 40 + dy * (n - 1), 30 + dx * (n - 1)
    square[y0:y0 + 30, x0:x0 + 30] = True
    blob = (xx - 145) ** 2 + (yy - 60) ** 2 < 14**2
    return frames, square, blob


def _run(cfg: Config, frames):
    det = IRDetector(cfg)
    res = None
    for k, f in enumerate(frames):
        res = det.process(Frame(gray_to_rgb(f), k, k / 25, f"{k}", "synthetic", ir=f))
    return det, res


def _cfg(**ir):
    c = Config()
    return dataclasses.replace(c, ir=dataclasses.replace(c.ir, **ir))


@pytest.mark.parametrize("variant", ["literal", "circular"])
def test_per_blob_statistics_separate_rigid_square_from_flicker(variant):
    # down-left (direction 3π/4): away from the 0/2π seam that breaks the literal formula
    frames, square, blob = scene(dx=-1, dy=1)
    det, res = _run(_cfg(rule=variant, scope="blob"), frames)
    hot = res.stages["hot"]
    assert hot[square].all() and hot[blob].mean() > 0.9
    from firesight.flow.lucas_kanade import lucas_kanade_dense
    from firesight.ir.hot import hot_objects as ho

    h0, h1 = ho(frames[-2]), ho(frames[-1])
    flow = lucas_kanade_dense(h0.beta, h1.beta)
    r = motion_rule(h1.alpha, flow, variant, "blob")
    lab_sq = np.bincount(r.labels[square]).argmax()
    lab_bl = np.bincount(r.labels[blob]).argmax()
    assert lab_sq != lab_bl and lab_sq > 0 and lab_bl > 0
    # rigid: all directions alike, speeds alike; flicker: spread directions and speeds
    assert r.stats.b_k[lab_sq] < 0.5 and r.stats.b_k[lab_bl] > 1.0
    assert r.stats.e_k[lab_sq] < r.stats.e_k[lab_bl]
    assert 0.7 < r.stats.c_k[lab_sq] < 2.5  # true speed √2 (one-step LK is biased at 1.4 px)


def test_literal_formula_breaks_at_the_seam_circular_does_not():
    frames, square, _ = scene(dx=1, dy=0)  # moving right: directions straddle 0/2π
    from firesight.flow.lucas_kanade import lucas_kanade_dense

    h0, h1 = hot_objects(frames[-2]), hot_objects(frames[-1])
    flow = lucas_kanade_dense(h0.beta, h1.beta)
    lit = motion_rule(h1.alpha, flow, "literal", "blob")
    circ = motion_rule(h1.alpha, flow, "circular", "blob")
    lab = np.bincount(lit.labels[square]).argmax()
    assert lit.stats.b_k[lab] > 3.0 > 0.5 > circ.stats.b_k[lab]


def test_blob_decision_keeps_flicker_drops_rigid_square():
    frames, square, blob = scene()
    _, res = _run(_cfg(decision="blob"), frames)
    assert not res.mask[square].any()
    assert res.mask[blob].mean() > 0.8
    assert len(res.detections) == 1
    x, y, w, h = res.detections[0].bbox
    assert 120 < x + w / 2 < 170 and 40 < y + h / 2 < 80
    feats = res.detections[0].features
    assert feats["ir_speed"] > 0.2 and feats["ir_dir_var"] > 1.0 and feats["ir_flow_valid"] > 0.5


def test_incoherent_blobs_rejects_static_and_rigid():
    hot = np.zeros((20, 40), bool)
    hot[5:15, 2:12] = True   # rigid
    hot[5:15, 25:35] = True  # static (zero flow)
    u = np.zeros((20, 40), np.float32)
    u[5:15, 2:12] = 1.0
    fire, _ = incoherent_blobs(hot, _flow(u, np.zeros_like(u)))
    assert not fire.any()


def test_first_frame_has_no_motion_and_baseline_is_alpha():
    frames, square, blob = scene(n=2)
    det = IRDetector(Config())
    r0 = det.process(Frame(gray_to_rgb(frames[0]), 0, 0.0, "0", ir=frames[0]))
    assert not r0.stages["motion"].any() and r0.stages["hot"].any()
    base = IRDetector(Config(), motion=False)
    r = base.process(Frame(gray_to_rgb(frames[0]), 0, 0.0, "0", ir=frames[0]))
    assert r.stages["hot"][40:70, 30:60].all() and r.mask[41:69, 31:59].all()
    assert len(r.detections) == 2


def test_celsius_frames_floor_and_temperature_feature():
    t = np.full((60, 80), 25.0, np.float32)
    t[5:15, 5:15] = 300.0
    t[30:45, 40:60] = 450.0
    t[50:55, 5:10] = 90.0  # warm but below the floor
    cfg = _cfg(min_temperature_c=100.0)
    res = IRDetector(cfg, motion=False).process(
        Frame(gray_to_rgb(np.zeros((60, 80), np.uint8)), 0, 0.0, "t", ir=t))
    temps = sorted(d.features["temp_max_c"] for d in res.detections)
    assert temps == [300.0, 450.0]
    assert not res.stages["hot"][50:55, 5:10].any()
