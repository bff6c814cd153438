"""The two-scale fire verifier: its two extra features (the network's probability over a piece
from a second run at a fixed long side), its file, the detector's second run and the trainer's
``--second-side`` (docs/learned.md, "A two-scale verifier")."""

from __future__ import annotations

import json
from pathlib import Path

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
    SECOND,
    FireVerifier,
    candidate_features,
    candidate_pieces,
    file_sha256,
    load_fire_verifier,
)
from firesight.methods.learned import LearnedDetector, _model, second_scale
from firesight.types import Frame

from .test_fire_verifier import _photos, _two_pieces

sklearn = pytest.importorskip("sklearn.ensemble")

COL = {n: i for i, n in enumerate(FEATURES + SECOND)}


def test_second_scale_features_are_the_max_and_mean_of_the_second_map() -> None:
    rgb, p, cand = _two_pieces()
    n, labels, stats = candidate_pieces(cand)
    p2 = np.zeros_like(p)
    p2[10:20, 10:30] = 0.2
    p2[15, 20] = 0.7  # one pixel of the orange bar
    p2[40:50, 50:55] = 0.05
    one = candidate_features(rgb, p, labels, stats)
    two = candidate_features(rgb, p, labels, stats, p2)
    assert two.shape == (2, len(FEATURES) + 2)
    assert np.array_equal(two[:, :len(FEATURES)], one)  # the one-scale columns unchanged
    assert two[0, COL["scale2_p_max"]] == pytest.approx(0.7)
    assert two[0, COL["scale2_p_mean"]] == pytest.approx((199 * 0.2 + 0.7) / 200, rel=1e-5)
    assert two[1, COL["scale2_p_max"]] == pytest.approx(0.05)
    none = candidate_pieces(np.zeros(p.shape, bool))
    assert candidate_features(rgb, p, *none[1:], p2).shape == (0, len(FEATURES) + 2)


def _two_scale_verifier(tmp_path: Path, side: int = 64) -> Path:
    """Trees that say 'fire' exactly when the second scale's max probability is above 0.5."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, len(FEATURES) + 2)).astype(np.float32)
    x[:, COL["scale2_p_max"]] = rng.uniform(0, 1, 400)
    y = (x[:, COL["scale2_p_max"]] > 0.5).astype(int)
    clf = sklearn.HistGradientBoostingClassifier(max_iter=30, random_state=0).fit(x, y)
    v = FireVerifier(TreeEnsemble.from_sklearn(clf), FEATURES + SECOND, 0.5,
                     file_sha256(DEFAULT_MODEL), {"test": True}, second_side=side)
    path = tmp_path / "v2.json"
    v.save(path)
    return path


def test_the_second_map_decides_and_is_asked_for_only_when_there_is_a_piece(tmp_path: Path
                                                                            ) -> None:
    v = load_fire_verifier(str(_two_scale_verifier(tmp_path)))
    assert v.second_side == 64 and v.features[-2:] == SECOND
    rgb, p, cand = _two_pieces()
    calls = []

    def second(value: float):
        def f():
            calls.append(value)
            return np.full(p.shape, value, np.float32)
        return f

    assert v.keep(rgb, p, cand, second=second(0.9))[0].sum() == 250  # both kept
    assert v.keep(rgb, p, cand, second=second(0.1))[0].sum() == 0  # both declined
    assert calls == [0.9, 0.1]
    assert v.keep(rgb, p, np.zeros_like(cand), second=second(0.9))[0].sum() == 0
    assert calls == [0.9, 0.1]  # no piece: no second run
    with pytest.raises(InputError, match="v2.json.*second scale"):
        v.keep(rgb, p, cand)


def test_a_two_scale_file_whose_features_do_not_match_its_side_is_refused(tmp_path: Path
                                                                          ) -> None:
    path = _two_scale_verifier(tmp_path)
    d = json.loads(path.read_text())
    for bad in ({**d, "second_side": 0}, {**d, "features": list(FEATURES)}):
        path.write_text(json.dumps(bad))
        with pytest.raises(InputError, match="v2.json"):
            FireVerifier.from_json(json.loads(path.read_text()), str(path))
    # a one-scale file has no second_side and round-trips without one
    one = FireVerifier(load_fire_verifier("").trees, FEATURES, 0.5, "x" * 64, {})
    assert "second_side" not in one.to_json()
    assert FireVerifier.from_json(one.to_json()).second_side == 0


def test_second_scale_is_the_network_at_that_side_and_the_own_map_below_it() -> None:
    model = _model(None, 1)
    rng = np.random.default_rng(1)
    image = rng.integers(0, 255, (96, 160, 3), np.uint8)
    p = model.probabilities(image, ("fire",)).maps["fire"]
    assert second_scale(model, image, p, 128) is p  # 160 ≤ 1.25 × 128: its own map
    q = second_scale(model, image, p, 80)
    assert q.shape == p.shape
    ref = model.probabilities(image, ("fire",), max_side=80).maps["fire"]
    assert np.array_equal(q, ref) and not np.array_equal(q, p)


def test_the_detector_runs_the_second_scale_and_times_it(tmp_path: Path) -> None:
    from firesight.synth import render_clip

    path = _two_scale_verifier(tmp_path, side=300)
    cfg = with_settings(Config(), {"learned": {"fire_verifier": str(path)}})
    det = LearnedDetector(cfg, ("fire",))
    clip = render_clip(10)
    seen = []
    for k, f in enumerate(clip.frames):  # 400×256 frames: above 1.25 × 300 px
        r = det.process(Frame(np.asarray(f), k, k / 25, "scene"))
        # the second run (timed as its own stage) only on frames with a candidate piece
        ran = "network/scale2" in r.timings
        assert ran == bool(r.stages["opening"].any())
        assert not ran or r.timings["network/scale2"] > 0
        seen.append(ran)
    assert any(seen) and not all(seen)


def test_train_fire_verifier_second_side_cli(tmp_path: Path, capsys) -> None:
    root = tmp_path / "data"
    _photos(root)
    out = tmp_path / "out" / "fv2.json"
    assert main(["train", "fire-verifier", str(root), "--out", str(out), "--train",
                 "image-labels/*", "--val", "", "--second-side", "128", "--max-side",
                 "300"]) == 0
    v = load_fire_verifier(str(out))
    assert v.second_side == 128 and v.features == FEATURES + SECOND
    card = json.loads(out.with_suffix(".card.json").read_text())
    assert card["meta"]["second_side"] == 128
    assert card["meta"]["max_side"] == 300
    md = out.with_suffix(".md").read_text()
    assert "Two scales" in md and "long side ≤ 300 px" in md
    for bad in ("--second-side", "--max-side"):
        assert main(["train", "fire-verifier", str(root), "--out", str(out), bad, "-1"]) != 0
        assert bad in capsys.readouterr().err
