"""Parameter vector (71), validation, TOML round trip, and EKF tuning (67)–(70)."""

from __future__ import annotations

import numpy as np
import pytest

from firesight.errors import InputError
from firesight.smoke.ekf import EKF, EKFNoise, OnlineTuner, TrainingPool, train_supervised
from firesight.smoke.fuzzy import CORRECTED, TABLE_5_1, FuzzySmoke, likelihood
from firesight.smoke.params import (
    FuzzyParams,
    SmokeModel,
    initial_params,
    load_model,
    model_to_toml,
    project,
    save_model,
    validate,
)


def test_state_vector_order_of_71():
    p = initial_params()
    x = p.to_vector()
    assert x.size == 45
    labels = FuzzyParams.labels()
    assert labels[:3] == ["intensity.lower[0]", "intensity.upper[0]", "intensity.centre[0]"]
    assert labels[15] == "spread.lower[0]" and labels[44] == "output.centre[4]"
    assert x[2] == 150 and x[0] == pytest.approx(26.25) and x[17] == 0 and x[44] == 1
    assert FuzzyParams.from_vector(x) == p


def test_project_makes_any_vector_valid(rng):
    for _ in range(50):
        x = initial_params().to_vector() + rng.normal(0, 40, 45)
        x[rng.integers(0, 45)] = np.nan
        q = FuzzyParams.from_vector(project(x))
        validate(q)  # no error
        for s in q.sets():
            assert np.all(np.diff(s.centre) > 0) and np.all(s.lower > 0) and np.all(s.upper > 0)
    x = initial_params().to_vector()
    assert np.array_equal(project(x), x)  # valid vectors are left alone


def test_validate_names_the_field():
    p = initial_params()
    x = p.to_vector()
    x[3 * 2 + 2] = 140.0  # intensity centre[2] below centre[1]
    with pytest.raises(InputError, match=r"intensity\.centre"):
        validate(FuzzyParams.from_vector(x))
    x = p.to_vector()
    x[15 + 3 * 1] = -2.0  # spread.lower[1]
    with pytest.raises(InputError, match=r"spread\.lower\[1\]"):
        validate(FuzzyParams.from_vector(x))
    x = p.to_vector()
    x[30 + 3 * 4 + 1] = 0.0  # output.upper[4]
    with pytest.raises(InputError, match=r"output\.upper\[4\]"):
        validate(FuzzyParams.from_vector(x))


def test_save_load_round_trip(tmp_path, rng):
    x = project(initial_params().to_vector() * (1 + 0.1 * rng.standard_normal(45)))
    model = SmokeModel(FuzzyParams.from_vector(x), CORRECTED, {"split": "half", "n": 3,
                                                                 "files": ["a", "b"]})
    path = save_model(tmp_path / "sub" / "p.toml", model)
    back = load_model(path)
    assert back.params == model.params  # exact: floats written with repr
    assert back.rules == CORRECTED and back.rules.name == "corrected"
    assert back.meta == {"split": "half", "n": 3, "files": ["a", "b"]}


def _write_bad(tmp_path, old: str, new: str):
    text = model_to_toml(SmokeModel(initial_params(), TABLE_5_1))
    assert old in text
    f = tmp_path / "bad.toml"
    f.write_text(text.replace(old, new, 1))
    return f


def test_bad_parameter_files_rejected_naming_the_field(tmp_path):
    f = _write_bad(tmp_path, "centre = [150.0, 176.25", "centre = [180.0, 176.25")
    with pytest.raises(InputError, match=r"bad\.toml: intensity\.centre.*increasing"):
        load_model(f)
    f = _write_bad(tmp_path, "lower = [7.5, 7.5", "lower = [7.5, -7.5")
    with pytest.raises(InputError, match=r"spread\.lower\[1\].*positive"):
        load_model(f)
    f = _write_bad(tmp_path, "upper = [0.25, 0.25", "upper = [0.0, 0.25")
    with pytest.raises(InputError, match=r"output\.upper\[0\]"):
        load_model(f)
    f = _write_bad(tmp_path, "lower = [0.25, 0.25, 0.25, 0.25, 0.25]", "lower = [0.25, 0.25]")
    with pytest.raises(InputError, match=r"output\.lower.*5 values"):
        load_model(f)
    f = _write_bad(tmp_path, '["Z", "Z", "Z", "M", "B"]', '["Z", "Z", "Z", "M", "XL"]')
    with pytest.raises(InputError, match=r"rules\.table\[0\]\[4\]"):
        load_model(f)
    f = tmp_path / "missing.toml"
    f.write_text("[intensity]\ncentre = [1, 2, 3, 4, 5]\n")
    with pytest.raises(InputError, match=r"intensity\.lower.*missing"):
        load_model(f)
    f.write_text("not toml [")
    with pytest.raises(InputError, match="not valid TOML"):
        load_model(f)
    with pytest.raises(InputError, match="cannot read"):
        load_model(tmp_path / "absent.toml")


def _truth() -> FuzzyParams:
    """Known optimal parameters: the initial sets moved and reshaped."""
    p = initial_params()
    x = p.to_vector().reshape(3, 5, 3)
    x[0, :, 2] += np.array([12.0, 8.0, -6.0, 5.0, -4.0])  # intensity centres
    x[0, :, 0] *= 1.3
    x[1, :, 2] += np.array([2.0, -2.0, 3.0, 1.5, -1.0])  # spread centres
    x[1, :, 1] *= 0.8
    x[2, :, 2] = [0.1, 0.2, 0.45, 0.85, 0.95]  # output centres
    return FuzzyParams.from_vector(project(x.ravel()))


def test_ekf_reduces_error_on_synthetic_problem_and_keeps_params_valid(rng):
    truth = _truth()
    z1 = rng.uniform(125, 255, 4000)
    z2 = rng.uniform(0, 36, 4000)
    d = likelihood(truth, TABLE_5_1, z1, z2)
    start = initial_params()
    err0 = np.mean((likelihood(start, TABLE_5_1, z1, z2) - d) ** 2)
    ekf = EKF(start, TABLE_5_1, EKFNoise(p0=0.1, q=0.001, r=0.01))
    for _ in range(200):
        idx = rng.integers(0, z1.size, 100)
        ekf.step(z1[idx], z2[idx], d[idx])
        validate(ekf.params)  # valid after every step
    err1 = np.mean((likelihood(ekf.params, TABLE_5_1, z1, z2) - d) ** 2)
    assert err1 < 0.25 * err0  # at least a 4× reduction
    assert np.mean((likelihood(truth, TABLE_5_1, z1, z2) - d) ** 2) == 0.0  # the optimum
    # it generalises: fresh inputs, same reduction (parameters of sets the data never reach are
    # not identifiable, so the output is compared, not the parameters)
    u1, u2 = rng.uniform(125, 255, 4000), rng.uniform(0, 36, 4000)
    du = likelihood(truth, TABLE_5_1, u1, u2)
    e0 = np.mean((likelihood(start, TABLE_5_1, u1, u2) - du) ** 2)
    e1 = np.mean((likelihood(ekf.params, TABLE_5_1, u1, u2) - du) ** 2)
    assert e1 < 0.25 * e0


def test_direct_and_information_forms_agree(rng):
    z1 = rng.uniform(140, 255, 30)
    z2 = rng.uniform(0, 30, 30)
    d = rng.uniform(0, 1, 30)
    a = EKF(initial_params(), TABLE_5_1)
    b = EKF(initial_params(), TABLE_5_1)
    a.step(z1, z2, d, form="direct")
    b.step(z1, z2, d, form="information")
    np.testing.assert_allclose(a.x, b.x, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-6, atol=1e-9)
    with pytest.raises(InputError, match="form"):
        a.step(z1, z2, d, form="magic")
    with pytest.raises(InputError, match="target"):
        a.step(z1, z2, d[:5])


def test_supervised_training_from_masks_learns_a_separable_pool(rng):
    # smoke: bright and grey (I 215-245, Ts 0-8); background: dimmer or colourful
    h, w = 60, 80
    img = np.zeros((h, w, 3), np.uint8)
    mask = np.zeros((h, w), bool)
    mask[:, :20] = True
    g = rng.integers(215, 245, (h, 20))
    img[:, :20] = np.stack([g, g + 3, g + 6], -1)
    b = rng.integers(150, 190, (h, 60))
    img[:, 20:] = np.stack([b, b + 12, b + 24], -1)
    pool = TrainingPool.from_images([img], [mask])
    assert pool.pos.sum() == 20 * h and pool.neg.sum() == 60 * h
    res = train_supervised(pool, initial_params(), CORRECTED, steps=150, batch=128, seed=1)
    assert res.errors[-1] < 0.6 * res.errors[0]
    validate(res.params)
    fs = FuzzySmoke(res.params, CORRECTED)
    from firesight.smoke.crisp import smoke_inputs

    i, t = smoke_inputs(img)
    y = fs(i, t)
    assert y[mask].mean() > y[~mask].mean() + 0.2


def test_online_tuner_uses_at_most_the_sample_budget(rng):
    fs = FuzzySmoke(initial_params(), CORRECTED)
    tuner = OnlineTuner(fs, samples=300, high=0.7, low=0.3, min_confident=10)
    i = rng.integers(140, 256, (100, 120)).astype(np.uint8)
    t = rng.integers(0, 30, (100, 120)).astype(np.uint8)
    before = fs.params
    used = tuner.step(i, t, fs(i, t))
    assert 0 < used <= 300 and tuner.updates == 1
    assert fs.params != before
    validate(fs.params)
    tuner.reset()
    assert fs.params == before
    # no confident smoke pixels -> no update
    assert tuner.step(np.zeros((10, 10), np.uint8), np.zeros((10, 10), np.uint8),
                      np.zeros((10, 10), np.float32)) == 0
