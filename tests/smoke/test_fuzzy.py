"""Membership functions, defuzzification, rule tables and the look-up table (spec §7)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.errors import InputError
from firesight.smoke.crisp import CrispRule, crisp_smoke_mask, smoke_inputs
from firesight.smoke.fuzzy import (
    CORRECTED,
    RULE_TABLES,
    TABLE_5_1,
    FuzzySmoke,
    RuleBase,
    centroid_area,
    get_rules,
    jacobian,
    jacobian_fd,
    likelihood,
    membership,
)
from firesight.smoke.params import FuzzyParams, SetParams, initial_params, project


def test_membership_hand_values():
    s = SetParams(centre=[10, 20, 30, 40, 50], lower=[4, 1, 1, 1, 1], upper=[2, 1, 1, 1, 1])
    f = membership(np.array([5.0, 6.0, 8.0, 10.0, 11.0, 12.0, 13.0]), s)
    assert f[0] == pytest.approx([0.0, 0.0, 0.5, 1.0, 0.5, 0.0, 0.0])
    assert f.shape == (5, 7)
    assert np.all(f[1:, :] == 0)


def test_initial_sets_match_fig_5_4():
    p = initial_params()
    assert p.intensity.centre == pytest.approx([150, 176.25, 202.5, 228.75, 255])
    assert p.intensity.lower == pytest.approx([26.25] * 5)
    assert p.spread.centre == pytest.approx([0, 7.5, 15, 22.5, 30])
    assert p.output.centre == pytest.approx([0, 0.25, 0.5, 0.75, 1])
    assert p.output.upper == pytest.approx([0.25] * 5)
    # neighbouring sets cross at 0.5 and sum to 1 inside the range
    f = membership(np.linspace(150, 255, 50), p.intensity)
    assert f.sum(axis=0) == pytest.approx(np.ones(50))


def test_centroid_and_area_of_triangles():
    s = SetParams(centre=[0.5, 0.2, 0.6, 0.7, 0.8], lower=[0.25, 0.3, 1, 1, 1],
                  upper=[0.25, 0.6, 1, 1, 1])
    c, a = centroid_area(s)
    assert c[0] == pytest.approx(0.5) and a[0] == pytest.approx(0.25)
    assert c[1] == pytest.approx(0.3) and a[1] == pytest.approx(0.45)  # 0.2 + 0.3/3, 0.9/2


def test_defuzzification_hand_values():
    p = initial_params()
    # I = 150 (ZE only), Ts = 0 (ZE only): rule ZE,ZE -> Z, y = C_Z = 0
    assert likelihood(p, TABLE_5_1, 150.0, 0.0) == pytest.approx(0.0)
    # I = 255 (PVB), Ts = 0 (ZE): -> B, y = 0.75
    assert likelihood(p, TABLE_5_1, 255.0, 0.0) == pytest.approx(0.75)
    # I = 241.875 (PB .5, PVB .5), Ts = 3.75 (ZE .5, PS .5): M, B, M, B equally -> 0.625
    assert likelihood(p, TABLE_5_1, 241.875, 3.75) == pytest.approx(0.625)
    # I = 255, Ts = 26.25 (PB .5, PVB .5): printed table -> VB, VB = 1; corrected -> B, B = .75
    assert likelihood(p, TABLE_5_1, 255.0, 26.25) == pytest.approx(1.0)
    assert likelihood(p, CORRECTED, 255.0, 26.25) == pytest.approx(0.75)
    # unequal output areas: M widened to b- = .25, b+ = .5 (S = .375, C = .5 + .25/3)
    out = SetParams(centre=p.output.centre, lower=p.output.lower,
                    upper=[0.25, 0.25, 0.5, 0.25, 0.25])
    q = FuzzyParams(p.intensity, p.spread, out)
    # I = 241.875 (PB .5, PVB .5), Ts = 1.875 (ZE .75, PS .25): W_M = .75, W_B = .75
    # y = (.75*.375*(.5+.25/3) + .75*.25*.75) / (.75*.375 + .75*.25) = 0.65
    assert likelihood(q, TABLE_5_1, 241.875, 1.875) == pytest.approx(0.65)


def test_no_rule_fires_gives_zero():
    p = initial_params()
    y = likelihood(p, TABLE_5_1, np.array([0.0, 100.0, 200.0]), np.array([0.0, 5.0, 120.0]))
    assert y == pytest.approx([0.0, 0.0, 0.0])


def test_rule_table_lookup():
    assert TABLE_5_1.output_of("ZE", "ZE") == "Z"
    assert TABLE_5_1.output_of("PM", "PVB") == "VB"
    assert TABLE_5_1.output_of("PS", "PM") == "S"
    assert TABLE_5_1.output_of("PVB", "ZE") == "M"
    assert CORRECTED.output_of("ZE", "PVB") == "VB"
    assert CORRECTED.output_of("PVB", "PVB") == "B"
    # printed table: likelihood never falls with Ts; corrected: never rises with Ts
    assert np.all(np.diff(TABLE_5_1.table, axis=0) >= 0)
    assert np.all(np.diff(CORRECTED.table, axis=0) <= 0)
    assert np.all(np.diff(CORRECTED.table, axis=1) >= 0)  # and grows with I
    assert set(RULE_TABLES) == {"table-5.1", "corrected"}
    assert get_rules("corrected") is CORRECTED
    with pytest.raises(InputError, match="output_of|fuzzy set"):
        TABLE_5_1.output_of("XX", "ZE")


def test_rule_table_from_file_and_bad_entries(tmp_path):
    f = tmp_path / "rules.toml"
    rows = [["VB"] * 5] + [["Z"] * 5] * 4
    f.write_text("name = 'mine'\ntable = " + str(rows).replace("'", '"') + "\n")
    rb = get_rules(str(f))
    assert rb.name == "mine" and rb.output_of("ZE", "PB") == "VB"
    assert rb.output_of("PS", "PB") == "Z"
    with pytest.raises(InputError, match=r"\[1\]\[2\]"):
        RuleBase.from_names([["Z"] * 5, ["Z", "Z", "Q", "Z", "Z"]] + [["Z"] * 5] * 3)
    with pytest.raises(InputError, match="rules"):
        get_rules("no-such-table")


def _random_params(rng) -> FuzzyParams:
    x = initial_params().to_vector()
    x = project(x * (1 + 0.2 * rng.standard_normal(x.size)))
    return FuzzyParams.from_vector(x)


@pytest.mark.parametrize("rules", [TABLE_5_1, CORRECTED])
def test_lut_equals_direct_on_every_integer_input(rules, rng):
    grid_i, grid_t = np.meshgrid(np.arange(256, dtype=np.uint8), np.arange(256, dtype=np.uint8),
                                 indexing="ij")
    for params in (initial_params(), _random_params(rng), _random_params(rng)):
        fs = FuzzySmoke(params, rules)
        assert np.array_equal(fs(grid_i, grid_t), fs.direct(grid_i, grid_t))
        # and float32 direct agrees with the float64 reference
        ref = likelihood(params, rules, grid_i.astype(float), grid_t.astype(float))
        assert np.abs(fs.lut - ref).max() < 1e-5


def test_lut_rebuilt_after_set_params(rng):
    fs = FuzzySmoke(initial_params(), TABLE_5_1)
    before = fs.lut.copy()
    new = _random_params(rng)
    fs.set_params(new)
    assert not np.array_equal(before, fs.lut)
    img = rng.integers(0, 256, (30, 40, 3)).astype(np.uint8)
    i, t = smoke_inputs(img)
    assert np.array_equal(fs(i, t), fs.direct(i, t))
    with pytest.raises(InputError):
        fs(i.astype(np.int32), t)


@pytest.mark.parametrize("rules", [TABLE_5_1, CORRECTED])
def test_analytic_jacobian_matches_finite_differences(rules, rng):
    params = _random_params(rng)
    z1 = rng.uniform(110, 255, 400)
    z2 = rng.uniform(0, 45, 400)
    y, h = jacobian(params, rules, z1, z2)
    assert y == pytest.approx(likelihood(params, rules, z1, z2), abs=1e-12)
    fd = jacobian_fd(params, rules, z1, z2)
    assert h.shape == (400, 45)
    assert np.abs(h).max() > 0.1  # not trivially zero
    np.testing.assert_allclose(h, fd, atol=1e-5 * max(1.0, np.abs(fd).max()))


def test_crisp_rules():
    img = np.array([[[200, 205, 210], [200, 150, 100], [60, 62, 64], [250, 250, 250]]], np.uint8)
    i, t = smoke_inputs(img)
    assert t.tolist() == [[10, 100, 4, 0]]
    assert i.tolist() == [[205, 150, 62, 250]]
    assert crisp_smoke_mask(img).tolist() == [[True, False, False, True]]
    assert crisp_smoke_mask(img, CrispRule(dark=True)).tolist() == [[True, False, True, True]]
    with pytest.raises(InputError, match="i_l1"):
        CrispRule(i_l1=200, i_l2=100)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_output_is_a_convex_combination_of_output_centroids(seed):
    rng = np.random.default_rng(seed)
    params = _random_params(rng)
    z1 = rng.uniform(0, 255, 300)
    z2 = rng.uniform(0, 60, 300)
    for rules in (TABLE_5_1, CORRECTED):
        y = likelihood(params, rules, z1, z2)
        c, _ = centroid_area(params.output)
        fired = y != 0  # y = 0 exactly only where no rule fires (or a centroid is 0)
        assert np.all(y[fired] >= c.min() - 1e-12) and np.all(y[fired] <= c.max() + 1e-12)
