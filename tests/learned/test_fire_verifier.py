"""The fire candidate verifier of method ``learned`` (firesight.learned.verifier) and its
trainer (firesight train fire-verifier)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from firesight.cli import main
from firesight.config import Config
from firesight.config.presets import with_settings
from firesight.errors import InputError
from firesight.ir.verifier import TreeEnsemble
from firesight.learned.model_file import DEFAULT_MODEL
from firesight.learned.verifier import (
    FEATURES,
    FireVerifier,
    candidate_features,
    candidate_pieces,
    file_sha256,
    load_fire_verifier,
)
from firesight.methods.learned import LearnedDetector
from firesight.pipeline.morphology import opening
from firesight.train.fire_verifier import PieceData, choose_threshold, source_scores
from firesight.types import Frame

sklearn = pytest.importorskip("sklearn.ensemble")

COL = {n: i for i, n in enumerate(FEATURES)}


def _two_pieces() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rgb = np.full((60, 80, 3), (40, 90, 50), np.uint8)
    rgb[10:20, 10:30] = (240, 160, 40)  # a 10×20 orange bar
    rgb[40:50, 50:55] = (255, 255, 255)  # a 10×5 white bar
    p = np.zeros((60, 80), np.float32)
    p[10:20, 10:30] = 0.8
    p[12, 12] = 0.95
    p[40:50, 50:55] = 0.6
    return rgb, p, p >= 0.5


def test_features_of_known_pieces() -> None:
    rgb, p, cand = _two_pieces()
    n, labels, stats = candidate_pieces(cand)
    x = candidate_features(rgb, p, labels, stats)
    assert n == 3 and x.shape == (2, len(FEATURES))
    a, b = x[0], x[1]
    assert a[COL["p_max"]] == pytest.approx(0.95)
    assert a[COL["p_mean"]] == pytest.approx((199 * 0.8 + 0.95) / 200, rel=1e-5)
    assert a[COL["log_area_fraction"]] == pytest.approx(np.log(200 / 4800), rel=1e-5)
    assert a[COL["aspect"]] == pytest.approx(2.0) and b[COL["aspect"]] == pytest.approx(0.5)
    assert a[COL["fill"]] == pytest.approx(1.0)
    lab_orange = cv2.cvtColor(np.array([[[240, 160, 40]]], np.uint8), cv2.COLOR_RGB2LAB)[0, 0]
    lab_bg = cv2.cvtColor(np.array([[[40, 90, 50]]], np.uint8), cv2.COLOR_RGB2LAB)[0, 0]
    assert a[COL["L_mean"]] == pytest.approx(lab_orange[0]) and a[COL["L_std"]] < 1e-2
    assert a[COL["a_mean"]] == pytest.approx(lab_orange[1])
    assert a[COL["ring_L"]] == pytest.approx(lab_bg[0])  # the ring is all background
    assert a[COL["L_contrast"]] == pytest.approx(float(lab_orange[0]) - lab_bg[0])
    assert a[COL["R_minus_G"]] == pytest.approx(80) and a[COL["G_minus_B"]] == pytest.approx(120)
    assert b[COL["V_saturated"]] == pytest.approx(1.0) and a[COL["V_saturated"]] == 0
    assert a[COL["centre_y"]] == pytest.approx(14.5 / 60)
    assert a[COL["centre_x"]] == pytest.approx(19.5 / 80)
    assert a[COL["pieces"]] == 2
    # a 10×20 rectangle: 56 boundary pixels
    assert a[COL["compactness"]] == pytest.approx(56 ** 2 / (4 * np.pi * 200), rel=1e-5)
    # frame columns are the same for every piece
    assert np.array_equal(x[0, len(FEATURES) - 9:], x[1, len(FEATURES) - 9:])
    assert x[0, COL["frame_p_max"]] == pytest.approx(0.95)


def test_no_piece_gives_no_rows() -> None:
    rgb, p, _ = _two_pieces()
    n, labels, stats = candidate_pieces(np.zeros(p.shape, bool))
    assert candidate_features(rgb, p, labels, stats).shape == (0, len(FEATURES))


def _verifier(tmp_path: Path, network: Path = DEFAULT_MODEL,
              candidate_threshold: float | None = None) -> Path:
    """A verifier whose trees say 'fire' for orange (R − G large) and not for white pieces."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, len(FEATURES))).astype(np.float32)
    y = (x[:, COL["R_minus_G"]] > 0.4).astype(int)
    x[:, COL["R_minus_G"]] *= 100
    clf = sklearn.HistGradientBoostingClassifier(max_iter=20, random_state=0).fit(x, y)
    v = FireVerifier(TreeEnsemble.from_sklearn(clf), FEATURES, 0.5, file_sha256(network),
                     {"test": True}, candidate_threshold=candidate_threshold)
    path = tmp_path / ("v.json" if candidate_threshold is None else f"v{candidate_threshold}.json")
    v.save(path)
    return path


def test_keep_drops_the_declined_piece_and_round_trips(tmp_path: Path) -> None:
    path = _verifier(tmp_path)
    v = load_fire_verifier(str(path))
    rgb, p, cand = _two_pieces()
    n, labels, stats = candidate_pieces(cand)
    prob = v.predict_proba(candidate_features(rgb, p, labels, stats))
    assert prob.shape == (2,) and prob[0] > 0.5 > prob[1]
    kept, score = v.keep(rgb, p, cand)
    assert kept[10:20, 10:30].all() and not kept[40:50, 50:55].any()
    assert np.count_nonzero(kept) == 200
    # the score map holds the kept piece's P (temperature 1: uncalibrated = calibrated)
    assert np.allclose(score[10:20, 10:30], prob[0]) and not score[~kept].any()
    assert v.keep(rgb, p, np.zeros_like(cand))[0].sum() == 0
    # the explicit threshold overrides the file's
    assert v.keep(rgb, p, cand, threshold=prob[1] / 2)[0].sum() == 250
    assert v.temperature == 1.0


def test_temperature_calibrates_the_score_and_keeps_the_order(tmp_path: Path) -> None:
    import dataclasses

    from firesight.train.fire_verifier import fit_temperature

    v = dataclasses.replace(load_fire_verifier(str(_verifier(tmp_path))), temperature=2.0)
    q = np.array([0.1, 0.5, 0.8, 0.99])
    c = v.calibrated(q)
    assert c == pytest.approx(1 / (1 + np.exp(-np.log(q / (1 - q)) / 2)))
    assert np.all(np.diff(c) > 0) and c[1] == pytest.approx(0.5)
    path = tmp_path / "t.json"
    v.save(path)
    assert load_fire_verifier(str(path)).temperature == 2.0
    # overconfident probabilities (right 3 times in 4 at 0.99 / 0.01) → T > 1 shrinks them
    rng = np.random.default_rng(0)
    y = rng.integers(0, 2, 400)
    wrong = rng.random(400) < 0.25
    prob = np.where((y == 1) ^ wrong, 0.99, 0.01)
    t = fit_temperature(prob, y)
    pc = 1 / (1 + np.exp(-np.log(0.99 / 0.01) / t))
    assert t > 1 and pc == pytest.approx(1 - wrong.mean(), abs=0.01)  # its hit rate
    assert fit_temperature(prob, np.zeros(400, int)) == 1.0


def test_bad_verifier_files_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="fire_verifier.*no such model file"):
        load_fire_verifier(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="bad.json.*not JSON"):
        load_fire_verifier(str(bad))
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(InputError, match="other.json.*not a firesight-fire-verifier-1"):
        load_fire_verifier(str(other))
    d = json.loads(_verifier(tmp_path).read_text())
    d["features"] = d["features"][:-1]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(d))
    with pytest.raises(InputError, match="another version"):
        load_fire_verifier(str(old))
    d = json.loads(_verifier(tmp_path).read_text())
    del d["trees"]
    cut = tmp_path / "cut.json"
    cut.write_text(json.dumps(d))
    with pytest.raises(InputError, match="cut.json.*malformed"):
        load_fire_verifier(str(cut))


def test_a_verifier_of_another_network_is_refused(tmp_path: Path) -> None:
    other = tmp_path / "net.onnx"
    other.write_bytes(b"another network")
    path = _verifier(tmp_path, other)
    cfg = with_settings(Config(), {"learned": {"fire_verifier": str(path)}})
    with pytest.raises(InputError, match="trained on the network"):
        LearnedDetector(cfg, ("fire",))


def test_detector_with_a_keep_all_threshold_equals_the_detector_without(tmp_path: Path) -> None:
    from firesight.synth import render_clip

    path = _verifier(tmp_path)
    img = np.asarray(render_clip(10).frames[8])  # a fire the shipped network finds
    off = LearnedDetector(Config(), ("fire",)).process(Frame(img, 0, 0.0, "scene"))
    on = LearnedDetector(with_settings(Config(), {"learned": {
        "fire_verifier": str(path), "fire_verifier_threshold": 1e-9}}), ("fire",)
    ).process(Frame(img, 0, 0.0, "scene"))
    assert off.detections and np.array_equal(off.mask, on.mask)
    assert [d.bbox for d in off.detections] == [d.bbox for d in on.detections]
    assert "verifier" in on.timings and "fire/verified" in on.stages
    none = LearnedDetector(with_settings(Config(), {"learned": {
        "fire_verifier": str(path), "fire_verifier_threshold": 0.999999}}), ("fire",)
    ).process(Frame(img, 0, 0.0, "scene"))
    assert not none.mask.any() and not none.detections
    # with the verifier a detection's score is the mean of its pieces' calibrated P over the
    # blob, not the network's mean p
    det = LearnedDetector(with_settings(Config(), {"learned": {
        "fire_verifier": str(path), "fire_verifier_threshold": 1e-9}}), ("fire",))
    p = det.model.probabilities(img, ("fire",)).maps["fire"]
    cfg = det.config
    opened = opening(p >= det.thresholds["fire"], cfg.opening.size, cfg.opening.shape)
    _, score = det.verifier.keep(img, p, opened, 1e-9)
    assert on.detections
    for d in on.detections:
        x, y, w, h = d.bbox
        blob = on.mask[y:y + h, x:x + w]
        assert d.score == pytest.approx(float(score[y:y + h, x:x + w][blob].mean()), rel=1e-4)


def test_shipped_verifier_loads_and_matches_the_shipped_network() -> None:
    v = load_fire_verifier("")
    v.check_network(DEFAULT_MODEL)
    assert v.features == FEATURES and 0 < v.threshold < 1


def test_threshold_rule_keeps_every_source_above_the_share_of_the_network_alone() -> None:
    # source A: items a0, a1 (fire), a2 (fire-free); B: b0 (fire). Candidate pieces (below the
    # network's threshold too): a0 P 0.9 (area 100, 80 fire px), a1 P 0.35 (5 px, all fire),
    # a2 a not-fire piece P 0.5, b0 P 0.6 (40 px fire). The network alone found a0 (60 fire
    # px) and b0 (40 px), not a1 (its piece is a faint candidate), and flagged a2.
    d = PieceData()
    rows = [("A", 0, 1, 100, 80, 0.9), ("A", 1, 1, 5, 5, 0.35), ("A", 2, 0, 50, 0, 0.5),
            ("B", 3, 1, 40, 40, 0.6)]
    d.items = [("A", "a0", 1), ("A", "a1", 1), ("A", "a2", 0), ("B", "b0", 1)]
    d.network_found = [True, False, True, True]
    d.network_fire_px = [60, 0, 0, 40]
    for s, item, lab, area, fire_px, _ in rows:
        d.x.append(np.zeros(len(FEATURES), np.float32))
        d.label.append(lab)
        d.area.append(area)
        d.fire_px.append(fire_px)
        d.source.append(s)
        d.item.append(item)
    prob = np.array([r[5] for r in rows])
    base = source_scores(d, prob, None)
    assert base["A"]["network_found"] == 0.5 and base["A"]["found"] == 1.0
    assert base["A"]["network_flagged"] == 1.0 and base["A"]["fire_px_vs_network"] == 85 / 60
    # keep 0.95 of the network alone: A needs found ≥ 0.475 (a0 suffices) and ≥ 57 fire px
    # (a0's 80), B needs its piece (P 0.6): 0.6 is the top; the faint a1 may go, a2 goes
    t, sc = choose_threshold(d, prob, keep=0.95)
    assert t == 0.6 and sc["A"]["found"] == 0.5 and sc["A"]["flagged"] == 0.0
    assert sc["B"]["found"] == 1.0 and sc["B"]["fire_px_vs_network"] == 1.0
    # the network alone finding a1 too: A must keep it (found 1.0 ≥ 0.95) → 0.35
    d.network_found[1] = True
    t, sc = choose_threshold(d, prob, keep=0.95)
    assert t == 0.35 and sc["A"]["found"] == 1.0 and sc["A"]["flagged"] == 1.0


def test_a_kept_piece_is_cut_to_its_core_only_when_the_core_is_big_enough(tmp_path: Path
                                                                          ) -> None:
    """The orange bar (200 px, kept) holds a 4×5 core: with ``core_min`` 10 it is cut to those
    20 px, with ``core_min`` 50 it stays whole; the declined white bar stays out either way."""
    v = load_fire_verifier(str(_verifier(tmp_path)))
    rgb, p, cand = _two_pieces()
    core = np.zeros_like(cand)
    core[12:16, 12:17] = True  # inside the orange bar
    core[42:45, 51:54] = True  # inside the white bar
    cut, score = v.keep(rgb, p, cand, core=core, core_min=10)
    assert np.array_equal(cut, core & (np.arange(80)[None, :] < 30))
    assert np.count_nonzero(cut) == 20 and not score[~cut].any() and score[cut].min() > 0
    whole, _ = v.keep(rgb, p, cand, core=core, core_min=50)
    assert np.count_nonzero(whole) == 200 and whole[10:20, 10:30].all()
    assert np.array_equal(v.keep(rgb, p, cand)[0], whole)  # no core: no cut


def test_the_detector_cuts_candidates_at_the_verifiers_threshold(tmp_path: Path) -> None:
    """A verifier trained on candidates below the network's threshold cuts them there; the
    user's ``fire_threshold`` wins; a file without one keeps the network's."""
    path = _verifier(tmp_path, candidate_threshold=0.3)
    assert load_fire_verifier(str(path)).candidate_threshold == 0.3
    on = with_settings(Config(), {"learned": {"fire_verifier": str(path)}})
    assert LearnedDetector(on, ("fire",)).thresholds["fire"] == 0.3
    assert LearnedDetector(on, ("fire",)).core_threshold == 0.5
    own = with_settings(on, {"learned": {"fire_threshold": 0.7}})
    assert LearnedDetector(own, ("fire",)).thresholds["fire"] == 0.7
    old = with_settings(Config(), {"learned": {"fire_verifier": str(_verifier(tmp_path))}})
    det = LearnedDetector(old, ("fire",))
    assert load_fire_verifier(str(_verifier(tmp_path))).candidate_threshold is None
    assert det.thresholds["fire"] == det.model.info.thresholds["fire"]
    assert LearnedDetector(Config(), ("fire",)).thresholds["fire"] == 0.5  # no verifier
    from firesight.methods.learned_motion import LearnedRule

    assert LearnedRule(on).threshold == 0.3


def _write(path: Path, rgb: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def _photos(root: Path) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """A synthetic clip's frames and masks; frames 6–11 (the shipped network finds the fire
    from frame 6 on) written to ``root/image-labels/photos`` as fire photos and as the same
    kind of scene labelled flame-free (a stand-in for look-alikes: both classes of piece must
    occur)."""
    from firesight.synth import render_clip

    clip = render_clip(12)
    frames = [np.asarray(f) for f in clip.frames]
    for k in range(6, 12):
        _write(root / "image-labels" / "photos" / ("fire" if k % 2 else "normal") / f"{k}.png",
               frames[k])
    return frames, [np.asarray(m) for m in clip.masks]


def test_train_fire_verifier_cli_end_to_end(tmp_path: Path) -> None:
    root = tmp_path / "data"
    frames, masks = _photos(root)
    for name, ks in (("clip-a", range(4, 12, 2)), ("clip-b", range(5, 12, 2))):
        d = root / "visible-fire-video" / name
        for j, k in enumerate(ks):
            _write(d / "frames" / f"{j + 1:04d}.png", frames[k])
            (d / "masks").mkdir(exist_ok=True)
            cv2.imwrite(str(d / "masks" / f"{j + 1:04d}.png"),
                        (masks[k] > 0).astype(np.uint8) * 255)
    out = tmp_path / "out" / "fv.json"
    args = ["--train", "image-labels/*,visible-fire-video/clip-a",
            "--val", "visible-fire-video/clip-b", "--frame-step", "1"]
    assert main(["train", "fire-verifier", str(root), "--out", str(out), *args]) == 0
    v = load_fire_verifier(str(out))
    v.check_network(DEFAULT_MODEL)
    card = json.loads(out.with_suffix(".card.json").read_text())
    assert set(card["meta"]["training"]) == {"image-labels/photos", "visible-fire-video/clip-a"}
    assert "visible-fire-video/clip-b" in card["meta"]["validation"]["at_threshold"]
    assert "visible-fire-video/clip-b" not in card["meta"]["training"]
    assert "Protocol" in out.with_suffix(".md").read_text()
    assert v.candidate_threshold == card["candidate_threshold"] == 0.3
    val = card["meta"]["validation"]["at_threshold"]["visible-fire-video/clip-b"]
    assert val["network_found"] is not None and val["found"] is not None
    # a frame step below 1 is refused by argparse, naming the option
    with pytest.raises(SystemExit):
        main(["train", "fire-verifier", str(root), "--out", str(out), "--val-frame-step", "0"])
    # same command, same file
    out2 = tmp_path / "out2" / "fv.json"
    assert main(["train", "fire-verifier", str(root), "--out", str(out2), *args]) == 0
    a, b = json.loads(out.read_text()), json.loads(out2.read_text())
    assert a["trees"] == b["trees"] and a["threshold"] == b["threshold"]


def test_a_frame_and_its_twice_enlarged_copy_give_the_same_piece_features() -> None:
    """Above 320 px the piece features are computed on a subsampled grid: a 640×480 frame that
    is a 2× nearest-neighbour enlargement of a 320×240 one gives the small frame's values."""
    rng = np.random.default_rng(3)
    small = np.clip(rng.normal(90, 25, (240, 320, 3)), 0, 255).astype(np.uint8)
    p = np.zeros((240, 320), np.float32)
    for y, x, c in ((60, 80, (250, 150, 30)), (150, 220, (230, 200, 190))):
        small[y:y + 20, x:x + 30] = c
        p[y:y + 20, x:x + 30] = 0.7
    big = small.repeat(2, axis=0).repeat(2, axis=1)
    pb = p.repeat(2, axis=0).repeat(2, axis=1)
    xs = candidate_features(small, p, *candidate_pieces(p >= 0.5)[1:])
    xb = candidate_features(big, pb, *candidate_pieces(pb >= 0.5)[1:])
    same = [c for c in FEATURES if not c.startswith("frame_") and c != "compactness"]
    for c in same:
        assert xb[:, COL[c]] == pytest.approx(xs[:, COL[c]], rel=1e-4, abs=1e-4), c


def test_a_piece_off_the_feature_grid_is_declined(tmp_path: Path) -> None:
    """In a 640×480 frame the features use every 2nd pixel: a piece only on odd columns has no
    sampled pixel; it keeps its row (zeros) and leaves the mask whatever the trees say, while
    the same piece one column over (sampled) is judged by the trees."""
    v = load_fire_verifier(str(_verifier(tmp_path)))
    rgb = np.full((480, 640, 3), (240, 160, 40), np.uint8)
    p = np.zeros((480, 640), np.float32)
    p[100:140, 301] = 0.9  # one column, odd
    cand = p >= 0.5
    n, labels, stats = candidate_pieces(cand)
    x = candidate_features(rgb, p, labels, stats)
    assert x.shape == (1, len(FEATURES)) and x[0, COL["L_mean"]] == 0
    assert not v.keep(rgb, p, cand, threshold=1e-9)[0].any()
    p2 = np.zeros_like(p)
    p2[100:140, 300] = 0.9  # the even column: on the grid
    assert np.array_equal(v.keep(rgb, p2, p2 >= 0.5, threshold=1e-9)[0], p2 >= 0.5)


def test_a_piece_touching_the_hold_is_kept_at_the_lower_threshold(tmp_path: Path) -> None:
    """Hysteresis in time: the white bar (declined at the file's 0.5) is kept when the previous
    frame's verified fire touches it and its P reaches the hold threshold; not when the hold
    lies elsewhere, not below the hold threshold, not when the hold is off (0)."""
    v = load_fire_verifier(str(_verifier(tmp_path)))
    rgb, p, cand = _two_pieces()
    n, labels, stats = candidate_pieces(cand)
    white = v.predict_proba(candidate_features(rgb, p, labels, stats))[1]
    assert white < 0.5
    hold = np.zeros_like(cand)
    hold[49, 54] = True  # one pixel of the white bar
    kept, score = v.keep(rgb, p, cand, hold=hold, hold_threshold=white / 2)
    assert np.count_nonzero(kept) == 250 and np.allclose(score[40:50, 50:55], white)
    assert np.count_nonzero(v.keep(rgb, p, cand, hold=hold, hold_threshold=white * 1.01)[0]) \
        == 200
    assert np.count_nonzero(v.keep(rgb, p, cand, hold=hold, hold_threshold=0.0)[0]) == 200
    away = np.zeros_like(cand)
    away[0:5, 70:80] = True  # touches no piece
    assert np.count_nonzero(v.keep(rgb, p, cand, hold=away, hold_threshold=white / 2)[0]) == 200


def test_fire_hold_grows_the_verified_mask_and_forgets_on_reset_and_resize() -> None:
    from firesight.methods.learned import FireHold

    on = with_settings(Config(), {"learned": {"fire_verifier_hold": 0.3,
                                              "fire_verifier_hold_radius": 2}})
    h = FireHold(on)
    assert h.get((10, 10)) is None
    m = np.zeros((10, 10), bool)
    m[5, 5] = True
    h.update(m)
    got = h.get((10, 10, 3))
    assert got is not None and np.array_equal(np.argwhere(got).min(0), [3, 3])
    assert np.count_nonzero(got) == 25  # a 5×5 square around the pixel
    assert h.get((20, 10)) is None  # another frame size: nothing held
    h.update(np.zeros((10, 10), bool))
    assert h.get((10, 10)) is None  # nothing verified: nothing held
    h.update(m)
    h.reset()
    assert h.get((10, 10)) is None
    off = FireHold(Config())  # fire_verifier_hold 0: never holds
    off.update(m)
    assert off.get((10, 10)) is None


def test_fire_hold_lasts_its_frames_after_the_last_verified_frame() -> None:
    """``fire_verifier_hold_frames`` = 3: the region of the last frame with verified fire is
    there for the 3 frames after it (``get`` before each frame's ``update``), even when they
    verify nothing; a newer verification replaces it; the 4th frame after has none."""
    from firesight.methods.learned import FireHold

    h = FireHold(with_settings(Config(), {"learned": {
        "fire_verifier_hold": 0.3, "fire_verifier_hold_radius": 0,
        "fire_verifier_hold_frames": 3}}))
    a, b, empty = (np.zeros((10, 10), bool) for _ in range(3))
    a[2, 2] = True
    b[7, 7] = True
    h.update(a)
    for _ in range(2):
        h.update(empty)
        assert np.array_equal(h.get((10, 10)), a)
    h.update(b)  # a newer verification replaces the region and restarts the count
    for _ in range(2):
        h.update(empty)
        assert np.array_equal(h.get((10, 10)), b)
    h.update(empty)
    assert h.get((10, 10)) is None


@pytest.mark.parametrize("key,value", [("fire_verifier_hold", 1.0),
                                       ("fire_verifier_hold", -0.1),
                                       ("fire_verifier_hold_radius", -1),
                                       ("fire_verifier_hold_frames", 0),
                                       ("fire_verifier_hold_candidate", 1.0)])
def test_bad_hold_settings_are_refused(key: str, value: float) -> None:
    with pytest.raises(Exception, match=key):
        with_settings(Config(), {"learned": {key: value}})


def test_the_detector_holds_a_verified_fire_into_the_next_frame_only(tmp_path: Path) -> None:
    """With a verifier whose threshold keeps no piece, the hold is empty, so nothing is found;
    with one that keeps everything on frame 1, frame 2 (the same image) at a threshold above
    every piece's P is kept through the hold; a reset forgets it."""
    from firesight.synth import render_clip

    path = _verifier(tmp_path)
    img = np.asarray(render_clip(10).frames[8])
    det = LearnedDetector(with_settings(Config(), {"learned": {
        "fire_verifier": str(path), "fire_verifier_threshold": 1e-9,
        "fire_verifier_hold": 1e-9}}), ("fire",))
    first = det.process(Frame(img, 0, 0.0, "scene"))
    assert first.mask.any()
    # raise the verifier's threshold above every piece's P: only the hold keeps them
    det.config = with_settings(det.config, {"learned": {"fire_verifier_threshold": 0.999999}})
    second = det.process(Frame(img, 1, 0.1, "scene"))
    assert np.array_equal(second.mask, first.mask)
    det.reset()
    assert not det.process(Frame(img, 2, 0.2, "scene")).mask.any()


@pytest.mark.parametrize("low,held,expect", [(0.15, True, 196), (0.0, True, 0),
                                             (0.15, False, 0), (0.25, True, 0)])
def test_inside_the_hold_fainter_pixels_are_candidates(tmp_path: Path, low: float, held: bool,
                                                       expect: int) -> None:
    """The orange bar at p 0.2, below the candidate threshold (the network's 0.5): a candidate
    only inside the held region (last frame's verified fire, grown) and at
    ``fire_verifier_hold_candidate`` ≤ 0.2 (then kept, opened: the 3×3 ellipse takes its four
    corners, 200 → 196 px)."""
    from firesight.pipeline.detector import Stopwatch

    det = LearnedDetector(with_settings(Config(), {"learned": {
        "fire_verifier": str(_verifier(tmp_path)), "fire_verifier_threshold": 1e-9,
        "fire_verifier_hold": 1e-9 / 2, "fire_verifier_hold_candidate": low}}), ("fire",))
    rgb, _, _ = _two_pieces()
    p = np.zeros((60, 80), np.float32)
    p[10:20, 10:30] = 0.2
    if held:
        det.hold.mask = np.zeros((60, 80), bool)
        det.hold.mask[8:22, 8:32] = True  # last frame's verified bar, grown by 2 px
    mask, _ = det._verify(rgb, p, p >= det.thresholds["fire"], {}, Stopwatch(), det.verifier,
                          det.core_threshold)
    assert np.count_nonzero(mask) == expect


def test_the_core_threshold_is_the_networks_unless_set(tmp_path: Path) -> None:
    """``[learned] fire_core_threshold`` replaces the network's threshold as the core a kept
    piece is cut to; at or below the candidate threshold there is no cut; bad values are
    refused naming the key."""
    path = _verifier(tmp_path, candidate_threshold=0.3)
    on = {"fire_verifier": str(path)}
    assert LearnedDetector(with_settings(Config(), {"learned": on}), ("fire",)
                           ).core_threshold == 0.5
    tight = with_settings(Config(), {"learned": {**on, "fire_core_threshold": 0.7}})
    assert LearnedDetector(tight, ("fire",)).core_threshold == 0.7
    low = with_settings(Config(), {"learned": {**on, "fire_core_threshold": 0.2}})
    assert LearnedDetector(low, ("fire",)).core_threshold is None
    with pytest.raises(Exception, match="fire_core_threshold"):
        with_settings(Config(), {"learned": {"fire_core_threshold": 1.5}})


def test_still_side_gives_stills_the_methods_still_map_and_video_frames_one_run(
        tmp_path: Path) -> None:
    """``collect(still_side=…)`` (``firesight train fire-verifier --still-side``): the pieces of
    still images come from the map method ``learned`` gives a still with ``[learned]
    still_second_side`` (two runs, combined), those of video frames from one run, as the
    method runs a video's frames after the first."""
    from firesight.learned.runtime import SegmentationModel
    from firesight.train.fire_verifier import collect

    root = tmp_path / "data"
    frames, masks = _photos(root)
    d = root / "visible-fire-video" / "clip-a"
    (d / "masks").mkdir(parents=True)
    for j, k in enumerate(range(6, 12)):
        _write(d / "frames" / f"{j + 1:04d}.png", frames[k])
        cv2.imwrite(str(d / "masks" / f"{j + 1:04d}.png"), (masks[k] > 0).astype(np.uint8) * 255)
    model = SegmentationModel(DEFAULT_MODEL)
    side = max(frames[0].shape[:2]) // 2
    runs = {s: collect(root, model, ["image-labels/*", "visible-fire-video/*"], frame_step=1,
                       progress=False, still_side=s) for s in (0, side)}

    def rows(data, source):
        return np.array([x for x, s in zip(data.x, data.source, strict=True) if s == source])

    video = "visible-fire-video/clip-a"
    assert np.array_equal(rows(runs[0], video), rows(runs[side], video))
    a, b = rows(runs[0], "image-labels/photos"), rows(runs[side], "image-labels/photos")
    assert len(a) and (a.shape != b.shape or not np.allclose(a, b))


def test_the_threshold_rule_is_met_only_when_every_source_keeps_its_share() -> None:
    from firesight.train.fire_verifier import meets_rule

    ok = {"fire_px_vs_network": 0.97, "found": 0.96, "network_found": 1.0}
    assert meets_rule({"a": ok, "b": {**ok, "fire_px_vs_network": None}}, 0.95)
    assert not meets_rule({"a": ok, "b": {**ok, "found": 0.90}}, 0.95)
    assert not meets_rule({"a": {**ok, "fire_px_vs_network": 0.5}}, 0.95)
    # a source where the network alone finds nothing cannot fail the found part
    assert meets_rule({"a": {**ok, "found": 0.0, "network_found": 0.0}}, 0.95)
