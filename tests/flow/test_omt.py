"""OMT flow (13)–(19): known answers, mass conservation, fast solver vs the direct reference."""

from __future__ import annotations

import numpy as np
import pytest

from firesight.errors import InputError
from firesight.flow.omt import (
    flame_mass,
    omt_flow,
    omt_flow_dual,
    omt_flow_pyramid,
    omt_flow_reference,
    omt_matrix,
    omt_operator,
    omt_rhs,
    transport_residual,
)


def blob(h, w, cx, cy, sigma=6.0, amp=1.0):
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    return (amp * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * sigma**2))).astype(np.float32)


def weighted_velocity(u, v, m0, m1):
    w = 0.5 * (m0 + m1)
    return float((u * w).sum() / w.sum()), float((v * w).sum() / w.sum())


def rel_diff(a, b):
    (ua, va), (ub, vb) = a, b
    num = np.sqrt(((ua - ub) ** 2 + (va - vb) ** 2).sum(dtype=np.float64))
    return float(num / np.sqrt((ub.astype(np.float64) ** 2 + vb**2).sum()))


H, W = 64, 80
VEL = (0.5, -0.3)


@pytest.fixture(scope="module")
def pair():
    return blob(H, W, 38, 30), blob(H, W, 38 + VEL[0], 30 + VEL[1])


def test_translating_blob_recovers_velocity(pair):
    m0, m1 = pair
    u, v = omt_flow_reference(m0, m1, alpha=1e-4)
    vu, vv = weighted_velocity(u, v, m0, m1)
    # The regulariser α·uᵀĪu shrinks the flow slightly; the direction is exact by symmetry.
    assert np.hypot(vu - VEL[0], vv - VEL[1]) < 0.12 * np.hypot(*VEL)
    ang = np.degrees(np.arctan2(vv, vu) - np.arctan2(VEL[1], VEL[0]))
    assert abs(ang) < 2.0


def test_smaller_alpha_gets_closer(pair):
    m0, m1 = pair
    errs = []
    for alpha in (1e-2, 1e-3, 1e-4):
        vu, vv = weighted_velocity(*omt_flow_reference(m0, m1, alpha=alpha), m0, m1)
        errs.append(np.hypot(vu - VEL[0], vv - VEL[1]))
    assert errs[0] > errs[1] > errs[2]


def test_mass_is_conserved(pair):
    m0, m1 = pair
    u, v = omt_flow_reference(m0, m1, alpha=1e-4)
    resid = transport_residual(m0, m1, u, v)
    it = m1 - m0
    # The flow explains the change of mass (13): I1 ≈ I0 − ∇·(Ī u) ...
    assert np.abs(resid).sum() < 0.1 * np.abs(it).sum()
    # ... and transports it: the divergence of a flux that vanishes at the border sums to 0.
    moved = m0 - (resid - it)
    assert moved.sum() == pytest.approx(m0.sum(), rel=1e-5)


def test_fast_matches_reference(pair):
    rng = np.random.default_rng(5)
    m0 = pair[0] + 0.6 * blob(H, W, 20, 45, 4) + 0.02 * rng.random((H, W), np.float32)
    m1 = pair[1] + 0.7 * blob(H, W, 20.4, 45.2, 4.5) + 0.02 * rng.random((H, W), np.float32)
    ref = omt_flow_reference(m0, m1)
    res = omt_flow(m0, m1, max_iter=2000, tol=1e-4)
    assert res.converged and res.residual <= 1e-4 and res.iterations > 0
    assert rel_diff((res.u, res.v), ref) < 0.01


def test_matrix_free_operator_equals_the_sparse_matrix(pair):
    m0, m1 = pair
    lhs, rhs = omt_matrix(m0, m1, alpha=1e-3)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(2 * H * W)
    mbar = 0.5 * (m0 + m1) + np.float32(1e-3)
    au, av = omt_operator(mbar, 1e-3)(x[: H * W].reshape(H, W).astype(np.float32),
                                       x[H * W:].reshape(H, W).astype(np.float32))
    np.testing.assert_allclose(np.concatenate([au.ravel(), av.ravel()]), lhs @ x,
                               rtol=1e-4, atol=1e-5)
    bu, bv = omt_rhs(m0, m1, mbar)
    np.testing.assert_allclose(np.concatenate([bu.ravel(), bv.ravel()]), rhs, atol=1e-6)


def test_warm_start_saves_iterations(pair):
    m0, m1 = pair
    cold = omt_flow(m0, m1, max_iter=1000, tol=1e-4)
    warm = omt_flow(m0, m1, max_iter=1000, tol=1e-4, u0=cold.u * 0.95, v0=cold.v * 0.95)
    assert warm.iterations < cold.iterations


def test_region_restricts_the_unknowns(pair):
    m0, m1 = pair
    region = np.zeros((H, W), bool)
    region[10:50, 20:60] = True
    r = omt_flow(m0, m1, max_iter=500, tol=1e-5, region=region)
    assert np.abs(r.u[~region]).max() == 0 and np.abs(r.v[~region]).max() == 0
    full = omt_flow(m0, m1, max_iter=500, tol=1e-5, region=np.ones((H, W), bool))
    free = omt_flow(m0, m1, max_iter=500, tol=1e-5)
    assert rel_diff((full.u, full.v), (free.u, free.v)) < 1e-3
    # The blob lies inside the region, so the restricted mass flux Ī·u is close to the free one
    # (velocities where there is no mass are cheap under α·uᵀĪu and so differ, the flux does not).
    mbar = 0.5 * (m0 + m1)
    assert rel_diff((mbar * r.u, mbar * r.v), (mbar * free.u, mbar * free.v)) < 0.05


def test_pyramid_level(pair):
    m0 = blob(128, 160, 76, 60, 12)
    m1 = blob(128, 160, 77, 59.4, 12)
    r = omt_flow_pyramid(m0, m1, level=1, alpha=1e-4, max_iter=1000, tol=1e-5)
    assert r.u.shape == m0.shape
    vu, vv = weighted_velocity(r.u, r.v, m0, m1)
    assert np.hypot(vu - 1.0, vv + 0.6) < 0.2 * np.hypot(1.0, 0.6)


@pytest.mark.parametrize("value", [0.0, 0.4])
def test_zero_or_constant_mass_gives_zero_flow(value):
    m = np.full((20, 30), value, np.float32)
    r = omt_flow(m, m)
    assert r.iterations == 0 and r.converged and r.residual == 0.0
    assert np.isfinite(r.u).all() and not r.u.any() and not r.v.any()
    u, v = omt_flow_reference(m, m)
    assert np.isfinite(u).all() and np.abs(u).max() < 1e-12


def test_flame_mass():
    img = np.array([[[255, 141, 0], [0, 0, 255], [128, 128, 128], [255, 255, 255],
                     [255, 0, 0], [0, 0, 0]]], np.uint8)
    m = flame_mass(img)
    assert m.dtype == np.float32 and m.shape == (1, 6)
    assert m[0, 0] > 0.95          # saturated orange, H ≈ 0.092
    assert m[0, 1] < 1e-6          # blue: far in hue
    assert m[0, 2] == 0 and m[0, 3] == 0 and m[0, 5] == 0   # no saturation / no value
    assert 0.5 < m[0, 4] < 1.0     # pure red: hue distance 0.083 < b = 0.11
    assert (m >= 0).all() and (m <= 1).all()


def test_bad_input(pair):
    m0, _ = pair
    with pytest.raises(InputError, match="mass1"):
        omt_flow(m0, m0[:10])
    with pytest.raises(InputError, match="alpha"):
        omt_flow(m0, m0, alpha=0)
    with pytest.raises(InputError, match="region"):
        omt_flow(m0, m0, region=np.ones((3, 3), bool))
    with pytest.raises(InputError, match="too large"):
        omt_flow_reference(np.zeros((600, 600), np.float32), np.zeros((600, 600), np.float32))
    with pytest.raises(InputError, match="mass0"):
        omt_flow(np.full((4, 4), np.nan, np.float32), m0[:4, :4])


def test_dual_solver_matches_reference_and_primal(pair):
    rng = np.random.default_rng(7)
    m0 = pair[0] + 0.6 * blob(H, W, 20, 45, 4) + 0.02 * rng.random((H, W), np.float32)
    m1 = pair[1] + 0.7 * blob(H, W, 20.4, 45.2, 4.5) + 0.02 * rng.random((H, W), np.float32)
    ref = omt_flow_reference(m0, m1)
    d = omt_flow_dual(m0, m1, max_iter=2000, tol=1e-4)
    assert d.converged and d.iterations > 0 and d.potential.shape == (H, W)
    assert rel_diff((d.u, d.v), ref) < 0.01
    assert d.residual < 1e-2                      # of the primal system (17)
    # u = Dᵀμ: the dual flow is a discrete gradient field.
    mu = d.potential
    dx_mu = 0.5 * (np.pad(mu, ((0, 0), (0, 1)))[:, 1:] - np.pad(mu, ((0, 0), (1, 0)))[:, :-1])
    np.testing.assert_allclose(d.u, -dx_mu, atol=1e-5)
    # Restricted to a region, dual and primal solve the same restricted problem.
    region = np.zeros((H, W), bool)
    region[8:56, 10:70] = True
    dr = omt_flow_dual(m0, m1, max_iter=3000, tol=1e-6, region=region)
    pr = omt_flow(m0, m1, max_iter=3000, tol=1e-6, region=region)
    assert not dr.u[~region].any()
    assert rel_diff((dr.u, dr.v), (pr.u, pr.v)) < 0.01
    # Warm start from the previous potential saves iterations.
    again = omt_flow_dual(m0, m1, max_iter=2000, tol=1e-4, mu0=d.potential * 0.9)
    assert again.iterations < d.iterations


def test_dual_zero_mass_and_bad_input():
    z = np.zeros((10, 12), np.float32)
    r = omt_flow_dual(z, z)
    assert r.iterations == 0 and not r.u.any() and np.isfinite(r.potential).all()
    with pytest.raises(InputError, match="mu0"):
        omt_flow_dual(z, z + 0.1 * np.eye(10, 12, dtype=np.float32), mu0=np.zeros((3, 3)))
