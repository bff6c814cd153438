"""The NumPy tree ensemble of ``ir-learned``: equals scikit-learn, refuses foreign input; the
leave-one-site-out split never leaks a site; the threshold is chosen by the stated rule."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.errors import InputError
from firesight.ir.features import FEATURE_NAMES
from firesight.ir.verifier import TreeEnsemble, VerifierModel, load_verifier
from firesight.train.ir_verifier import (
    CandidateData,
    choose_threshold,
    frame_scores,
    leave_one_group_out,
)


def _fitted(seed: int = 0):
    sk = pytest.importorskip("sklearn.ensemble")
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(600, 5))
    x[rng.random(x.shape) < 0.1] = np.nan  # missing values take their learned branch
    y = ((np.nan_to_num(x[:, 0]) + 0.5 * np.nan_to_num(x[:, 1]) ** 2) > 0.5).astype(int)
    m = sk.HistGradientBoostingClassifier(max_iter=30, max_leaf_nodes=7, random_state=0)
    return m.fit(x, y), x


def test_tree_ensemble_equals_sklearn_and_round_trips_json():
    model, x = _fitted()
    trees = TreeEnsemble.from_sklearn(model)
    np.testing.assert_allclose(trees.predict_proba(x), model.predict_proba(x)[:, 1], atol=1e-9)
    again = TreeEnsemble.from_json(trees.to_json())
    np.testing.assert_allclose(again.predict_proba(x), model.predict_proba(x)[:, 1], atol=1e-9)
    assert trees.predict_proba(np.zeros((0, 5))).shape == (0,)


def _model(kinds=("gray8",), lo=(100, 100), hi=(600, 700)) -> VerifierModel:
    m, _ = _fitted()
    trees = TreeEnsemble.from_sklearn(m)
    return VerifierModel(trees, tuple(f"f{i}" for i in range(5)), 0.5,
                         {"prominence": 12.0, "extent": 0.5}, kinds, lo, hi, {})


def test_model_refuses_foreign_depth_and_size():
    m = _model()
    m.check_input((120, 160), "gray8")
    with pytest.raises(InputError, match="kind 'counts'"):
        m.check_input((120, 160), "counts")
    with pytest.raises(InputError, match="size 50×40"):
        m.check_input((40, 50), "gray8")
    with pytest.raises(InputError, match="size 2000×120"):
        m.check_input((120, 2000), "gray8")
    with pytest.raises(InputError, match="columns"):
        m.predict_proba(np.zeros((3, 4)))


def test_model_file_round_trip(tmp_path):
    m = _model()
    p = tmp_path / "m.json"
    m.save(p)
    back = load_verifier(str(p))
    x = np.random.default_rng(1).normal(size=(20, 5))
    np.testing.assert_allclose(back.predict_proba(x), m.predict_proba(x))
    assert back.kinds == m.kinds and back.min_size == m.min_size
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(InputError, match="not a"):
        load_verifier(str(tmp_path / "bad.json"))
    with pytest.raises(InputError, match="no such model"):
        load_verifier(str(tmp_path / "missing.json"))


def test_shipped_model_loads_and_covers_the_features():
    m = load_verifier("")
    assert m.features == FEATURE_NAMES
    assert 0 < m.threshold <= 1
    assert "gray8" in m.kinds and "celsius" in m.kinds
    assert m.meta["seed"] == 0
    m.check_input((512, 640), "gray8")
    with pytest.raises(InputError):
        m.check_input((512, 640), "counts")


@settings(max_examples=50, deadline=None)
@given(st.lists(st.sampled_from(["a", "b", "c", "d", "flame3-x"]), min_size=1, max_size=60))
def test_leave_one_group_out_never_leaks_a_site(groups):
    g = np.asarray(groups)
    folds = leave_one_group_out(g)
    assert sorted(f[0] for f in folds) == sorted(set(groups))
    for name, train, val in folds:
        assert set(g[val].tolist()) == {name}
        assert name not in set(g[train].tolist())
        assert sorted(np.concatenate([train, val]).tolist()) == list(range(len(g)))


def _data() -> CandidateData:
    # 4 frames (3 with fire); candidates: role 2 = fire, 1 = hot object, 0 = other
    frame = np.array([0, 0, 1, 1, 2, 3, 3])
    role = np.array([2, 0, 2, 1, 0, 2, 0], np.int8)
    return CandidateData(np.zeros((7, len(FEATURE_NAMES)), np.float32),
                         (role == 2).astype(np.int8), role, np.array(["a"] * 7),
                         np.array(["cam"] * 7), frame, np.array(["a"] * 4),
                         np.array(["cam"] * 4), np.array([1, 1, 0, 1], np.int8))


def test_frame_scores_and_threshold_rule():
    d = _data()
    p = np.array([0.9, 0.8, 0.4, 0.7, 0.2, 0.6, 0.1])
    sel = np.ones(4, bool)
    s = frame_scores(d, p, 0.5, sel)
    assert s["fire_frames"] == 3 and s["hit_rate"] == pytest.approx(2 / 3)
    assert s["false_per_frame"] == pytest.approx(2 / 4)  # 0.8 (other), 0.7 (hot)
    assert s["hot_false_per_frame"] == pytest.approx(1 / 4)
    # budget 0.25 false/frame over 4 frames: at most 1 negative (0.8) kept → threshold 0.8
    assert choose_threshold(d, p, sel, 0.25) == pytest.approx(0.8)
    assert choose_threshold(d, p, sel, 0.0) == pytest.approx(0.9)
    assert choose_threshold(d, p, sel, 10.0) == pytest.approx(0.1)
