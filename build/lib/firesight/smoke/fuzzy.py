"""The fuzzy smoke-likelihood system of the thesis (spec §7, eqs. (60)–(66)).

Inputs: ``z1 = I`` (HSI intensity on 0–255) and ``z2 = Ts`` (max RGB channel difference on 0–255),
five triangular sets each (60); output: smoke likelihood ``y`` on [0, 1], five triangular sets
(61). Rule ``j`` = (Ts set ``k``, I set ``i``) → output set ``o(j)`` from a :class:`RuleBase`;
activation ``w_j = min(f_i1(z1), f_k2(z2))`` (62); crisp output by centroid defuzzification
``y = Σ w_j C_j S_j / Σ w_j S_j`` (65) with ``C_j = γ + (β⁺ − β⁻)/3`` and
``S_j = (β⁻ + β⁺)/2`` (66). Where no rule fires (``Σ w_j S_j = 0``) ``y = 0``: not smoke.

Everything is vectorised over pixels; :class:`FuzzySmoke` adds the 256×256 look-up table over
integer ``(I, Ts)`` that is built with the very same arithmetic, so it equals the direct path
exactly. :func:`jacobian` gives ``∂y/∂x`` for the EKF (71) analytically,
:func:`jacobian_fd` by central finite differences (tested against each other).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .params import FuzzyParams, SetParams
from .rules import (
    CORRECTED,
    INPUT_SETS,
    N_SETS,
    OUTPUT_SETS,
    RULE_TABLES,
    TABLE_5_1,
    RuleBase,
    get_rules,
)

__all__ = [
    "INPUT_SETS",
    "OUTPUT_SETS",
    "RuleBase",
    "RULE_TABLES",
    "TABLE_5_1",
    "CORRECTED",
    "get_rules",
    "membership",
    "centroid_area",
    "likelihood",
    "jacobian",
    "jacobian_fd",
    "FuzzySmoke",
]

# ------------------------------------------------------------------ membership and inference


def membership(z: np.ndarray, sets: SetParams, dtype: type = np.float64) -> np.ndarray:
    """Triangular memberships (60)/(61) of every set: array ``(5, *z.shape)``.

    ``f = 1 + (z − c)/b⁻`` on ``[c − b⁻, c]``, ``1 − (z − c)/b⁺`` on ``[c, c + b⁺]``, else 0.
    """
    z = np.asarray(z, dtype=dtype)
    c = sets.centre.astype(dtype).reshape((-1,) + (1,) * z.ndim)
    lo = sets.lower.astype(dtype).reshape(c.shape)
    hi = sets.upper.astype(dtype).reshape(c.shape)
    d = z[None] - c
    left = 1 + d / lo
    right = 1 - d / hi
    f = np.where(d <= 0, left, right)
    return np.maximum(f, 0, out=f)


def centroid_area(sets: SetParams) -> tuple[np.ndarray, np.ndarray]:
    """Centroid ``C = γ + (β⁺ − β⁻)/3`` and area ``S = (β⁻ + β⁺)/2`` of each output triangle
    (66)."""
    c = sets.centre + (sets.upper - sets.lower) / 3.0
    s = (sets.lower + sets.upper) / 2.0
    return c, s


def _aggregate(f1: np.ndarray, f2: np.ndarray, rules: RuleBase, dtype: type) -> np.ndarray:
    """``W[o] = Σ_{j: o(j) = o} w_j`` with ``w_j = min(f_i1, f_k2)`` (62), in a fixed order."""
    shape = np.broadcast_shapes(f1.shape[1:], f2.shape[1:])
    agg = np.zeros((N_SETS,) + shape, dtype=dtype)
    for k in range(N_SETS):
        for i in range(N_SETS):
            agg[rules.table[k, i]] += np.minimum(f1[i], f2[k])
    return agg


def _defuzzify(agg: np.ndarray, out: SetParams, dtype: type) -> tuple[np.ndarray, np.ndarray]:
    """Centroid defuzzification (65): returns ``(y, Σ w_j S_j)``; ``y = 0`` where nothing fires."""
    cen, area = centroid_area(out)
    num = np.zeros(agg.shape[1:], dtype=dtype)
    den = np.zeros(agg.shape[1:], dtype=dtype)
    for o in range(N_SETS):
        num += agg[o] * dtype(cen[o] * area[o])
        den += agg[o] * dtype(area[o])
    y = np.zeros_like(num)
    np.divide(num, den, out=y, where=den > 0)
    return y, den


def likelihood(params: FuzzyParams, rules: RuleBase, intensity: np.ndarray, spread: np.ndarray,
               dtype: type = np.float64) -> np.ndarray:
    """Smoke likelihood ``y`` (65) for arrays of inputs ``I`` and ``Ts`` (broadcast together),
    computed directly (no table)."""
    f1 = membership(intensity, params.intensity, dtype)
    f2 = membership(spread, params.spread, dtype)
    y, _ = _defuzzify(_aggregate(f1, f2, rules, dtype), params.output, dtype)
    return y


def _membership_grad(z: np.ndarray, sets: SetParams) -> tuple[np.ndarray, np.ndarray]:
    """Memberships ``f`` (5, N) and their derivatives ``∂f/∂[b⁻, b⁺, c]`` (5, 3, N)."""
    c = sets.centre[:, None]
    lo = sets.lower[:, None]
    hi = sets.upper[:, None]
    d = z[None, :] - c
    on_left = (d <= 0) & (d >= -lo)
    on_right = (d > 0) & (d <= hi)
    f = np.where(on_left, 1 + d / lo, np.where(on_right, 1 - d / hi, 0.0))
    g = np.zeros((N_SETS, 3, z.size))
    g[:, 0] = np.where(on_left, -d / lo**2, 0.0)
    g[:, 1] = np.where(on_right, d / hi**2, 0.0)
    g[:, 2] = np.where(on_left, -1 / lo, np.where(on_right, 1 / hi, 0.0))
    return np.maximum(f, 0.0), g


def jacobian(params: FuzzyParams, rules: RuleBase, intensity: np.ndarray,
             spread: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outputs ``h(x)`` (N,) and the analytic Jacobian ``H = ∂h/∂x`` (N, 45) in the order of
    (71), for N sample pixels.

    ``∂y/∂w_j = (C_o S_o − y S_o)/D`` with ``D = Σ w_j S_j``; ``w_j = min(f_i1, f_k2)`` passes the
    derivative to the smaller membership (the first input on ties); output sets get
    ``∂y/∂γ_o = W_o S_o / D`` and ``∂y/∂β∓_o = W_o (C_o/2 ∓ S_o/3 − y/2)/D``, ``W_o`` the summed
    activation of the rules concluding ``o``. Pixels where no rule fires have ``y = 0`` and a
    zero row. At the kinks of the triangles one one-sided derivative is used.
    """
    z1 = np.asarray(intensity, dtype=np.float64).reshape(-1)
    z2 = np.asarray(spread, dtype=np.float64).reshape(-1)
    if z1.shape != z2.shape:
        raise InputError("jacobian inputs", f"I and Ts differ in size: {z1.size} vs {z2.size}")
    n = z1.size
    f1, g1 = _membership_grad(z1, params.intensity)
    f2, g2 = _membership_grad(z2, params.spread)
    w = np.minimum(f2[:, None, :], f1[None, :, :])  # (k, i, N)
    first = f1[None, :, :] <= f2[:, None, :]  # derivative flows to input 1
    table = rules.table
    agg = np.zeros((N_SETS, n))
    for o in range(N_SETS):
        sel = table == o
        if sel.any():
            agg[o] = w[sel].sum(axis=0)
    cen, area = centroid_area(params.output)
    den = area @ agg
    num = (cen * area) @ agg
    active = den > 0
    safe = np.where(active, den, 1.0)
    y = np.where(active, num / safe, 0.0)
    a_rule = (cen * area)[table][:, :, None]  # (k, i, 1)
    s_rule = area[table][:, :, None]
    dy_dw = (a_rule - y[None, None, :] * s_rule) / safe[None, None, :]
    dy_dw[:, :, ~active] = 0.0
    dy_df1 = np.where(first, dy_dw, 0.0).sum(axis=0)  # (i, N)
    dy_df2 = np.where(first, 0.0, dy_dw).sum(axis=1)  # (k, N)
    h_in1 = dy_df1[:, None, :] * g1  # (5, 3, N)
    h_in2 = dy_df2[:, None, :] * g2
    h_out = np.zeros((N_SETS, 3, n))
    scale = np.where(active, agg / safe[None, :], 0.0)  # W_o / D
    h_out[:, 0] = scale * (cen[:, None] / 2 - area[:, None] / 3 - y[None, :] / 2)
    h_out[:, 1] = scale * (cen[:, None] / 2 + area[:, None] / 3 - y[None, :] / 2)
    h_out[:, 2] = scale * area[:, None]
    big_h = np.concatenate([h_in1, h_in2, h_out], axis=0)  # (15, 3, N)
    return y, big_h.reshape(3 * N_SETS * 3, n).T.copy()


def jacobian_fd(params: FuzzyParams, rules: RuleBase, intensity: np.ndarray,
                spread: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """``∂h/∂x`` (N, 45) by central finite differences of :func:`likelihood` (relative step)."""
    x = params.to_vector()
    z1 = np.asarray(intensity, dtype=np.float64).reshape(-1)
    z2 = np.asarray(spread, dtype=np.float64).reshape(-1)
    out = np.empty((z1.size, x.size))
    for p in range(x.size):  # 45 parameters, each a vectorised evaluation over all pixels
        step = eps * max(1.0, abs(x[p]))
        xp, xm = x.copy(), x.copy()
        xp[p] += step
        xm[p] -= step
        yp = likelihood(FuzzyParams.from_vector(xp), rules, z1, z2)
        ym = likelihood(FuzzyParams.from_vector(xm), rules, z1, z2)
        out[:, p] = (yp - ym) / (2 * step)
    return out


class FuzzySmoke:
    """A fuzzy smoke system with a 256×256 look-up table over integer ``(I, Ts)``.

    ``lut[I, Ts]`` is :func:`likelihood` evaluated (float32) on the grid of all integer inputs,
    with the same operations as the direct path, so table and direct results are identical.
    The table is rebuilt lazily after :meth:`set_params`.
    """

    def __init__(self, params: FuzzyParams, rules: RuleBase):
        self.rules = rules
        self._params = params
        self._lut: np.ndarray | None = None
        self._active: np.ndarray | None = None

    @property
    def params(self) -> FuzzyParams:
        return self._params

    def set_params(self, params: FuzzyParams) -> None:
        """Replace the membership functions (the table is rebuilt on next use)."""
        self._params = params
        self._lut = None
        self._active = None

    @staticmethod
    def _support(sets: SetParams) -> slice:
        """Integer levels where some set of this input is non-zero (outside it no rule fires,
        so the likelihood is exactly 0 there on both paths)."""
        lo = int(np.floor(np.min(sets.centre - sets.lower)))
        hi = int(np.ceil(np.max(sets.centre + sets.upper)))
        return slice(min(max(lo, 0), 256), min(max(hi + 1, 0), 256))

    def _build(self) -> None:
        lut = np.zeros((256, 256), np.float32)
        active = np.zeros((256, 256), bool)
        si, st = self._support(self._params.intensity), self._support(self._params.spread)
        levels = np.arange(256, dtype=np.float32)
        if si.stop > si.start and st.stop > st.start:
            f1 = membership(levels[si], self._params.intensity, np.float32)[:, :, None]
            f2 = membership(levels[st], self._params.spread, np.float32)[:, None, :]
            y, den = _defuzzify(_aggregate(f1, f2, self.rules, np.float32), self._params.output,
                                np.float32)
            lut[si, st] = y
            active[si, st] = den > 0
        self._lut = lut
        self._active = active

    @property
    def lut(self) -> np.ndarray:
        """float32 (256, 256) table ``y[I, Ts]``."""
        if self._lut is None:
            self._build()
        assert self._lut is not None
        return self._lut

    @property
    def active(self) -> np.ndarray:
        """bool (256, 256): at least one rule fires at ``(I, Ts)``."""
        if self._active is None:
            self._build()
        assert self._active is not None
        return self._active

    def direct(self, intensity: np.ndarray, spread: np.ndarray) -> np.ndarray:
        """Likelihood computed pixel-wise without the table (float32)."""
        return likelihood(self._params, self.rules, intensity, spread, np.float32)

    def __call__(self, intensity: np.ndarray, spread: np.ndarray) -> np.ndarray:
        """Likelihood of integer inputs by table look-up (``uint8`` arrays of one shape)."""
        i = np.asarray(intensity)
        t = np.asarray(spread)
        if i.dtype != np.uint8 or t.dtype != np.uint8:
            raise InputError("fuzzy inputs", f"table look-up needs uint8 I and Ts, got "
                             f"{i.dtype}, {t.dtype}")
        return self.lut[i, t]
