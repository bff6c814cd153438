"""Optimal-mass-transport (OMT) optical flow (spec §3, eqs. (13)–(19); Kolesov et al. 2010).

Mass conservation ``I_t + ∇·(I u) = 0`` (13) replaces brightness constancy. Between two frames of
"mass" I0, I1 (a unit time step), with ``I_t = I1 − I0``, ``Ī = diag((I0 + I1)/2 + ε)`` and the
central-difference operators ``D_x``, ``D_y``::

    A = [D_x Ī, D_y Ī],  b = −I_t,
    min_u (α/2) uᵀ Ī u + ½ ‖A u − b‖²          (15)–(16)
    ⇔  (α Ī + AᵀA) u = Aᵀ b                    (17)

``A u = D_x(Ī u) + D_y(Ī v)`` is the discrete divergence of the mass flux, so ``A u − b`` is the
residual of (13). ``D_x f(x) = (f(x+1) − f(x−1))/2`` with zero outside the image (so
``D_xᵀ = −D_x``); ε (default 1e-3) keeps (17) SPD where the mass is 0.

Two solvers of the same system (17):

- :func:`omt_flow_reference` — builds the sparse matrix and solves it directly (SuperLU). Exact,
  slow, memory-hungry: small images and tests only.
- :func:`omt_flow` — matrix-free: the mat-vec is four ``cv2.filter2D`` stencils and pointwise
  products; preconditioned conjugate gradients with the exact diagonal (Jacobi) preconditioner;
  warm start (``u0, v0``, e.g. the previous frame's flow); optional restriction of the unknowns
  to a ``region`` mask (the flow is 0 outside). Returns :class:`OmtResult` with the iteration
  count and the relative residual. :func:`omt_flow_pyramid` runs it on a coarser level.

The generalised mass (18)–(19) — similarity to a flame colour in HSV — is :func:`flame_mass`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InputError
from ..validate import check_gray, check_mask, check_rgb
from .horn_schunck import pyramid_down

__all__ = [
    "OmtResult",
    "flame_mass",
    "omt_operator",
    "omt_rhs",
    "omt_matrix",
    "omt_flow_reference",
    "omt_flow",
    "omt_flow_dual",
    "omt_flow_pyramid",
    "transport_residual",
]

_DX = np.array([[-0.5, 0.0, 0.5]], np.float32)
_DY = _DX.T.copy()
_BORDER = cv2.BORDER_CONSTANT


def flame_mass(
    image: np.ndarray, hc: float = 0.083, a: float = 100.0, b: float = 0.11
) -> np.ndarray:
    """Generalised mass (18)–(19): ``I = f(min(|H_c − H|, 1 − |H_c − H|))·S·V`` in [0, 1].

    HSV with H, S, V ∈ [0, 1]; ``f(x) = 1 − 1/(1 + exp(−a(x − b)))``; defaults ``H_c = 0.083``
    (saturated orange), ``a = 100``, ``b = 0.11``. ``image`` is uint8 RGB; returns float32 H×W.
    """
    check_rgb(image)
    hsv = cv2.cvtColor(image.astype(np.float32) * np.float32(1 / 255), cv2.COLOR_RGB2HSV)
    h = hsv[..., 0] * np.float32(1 / 360)
    d = np.abs(np.float32(hc) - h)
    d = np.minimum(d, 1 - d)
    # 1 − 1/(1 + e^{−a(d−b)}) = 1/(1 + e^{a(d−b)}); clip the exponent to stay finite.
    f = 1.0 / (1.0 + np.exp(np.clip(np.float32(a) * (d - np.float32(b)), -60, 60)))
    return (f * hsv[..., 1] * hsv[..., 2]).astype(np.float32)


def _check_masses(m0: np.ndarray, m1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    check_gray(m0, "mass0")
    check_gray(m1, "mass1")
    if m0.shape != m1.shape:
        raise InputError("mass1", f"size {m1.shape} differs from mass0's {m0.shape}")
    if min(m0.shape) < 3:
        raise InputError("mass0", f"image of shape {m0.shape} too small (need ≥ 3×3)")
    return m0.astype(np.float32, copy=False), m1.astype(np.float32, copy=False)


def _check_params(alpha: float, eps: float) -> None:
    if not alpha > 0:
        raise InputError("alpha", f"must be positive, got {alpha}")
    if not eps > 0:
        raise InputError("eps", f"must be positive, got {eps}")


def _dx(f: np.ndarray) -> np.ndarray:
    return cv2.filter2D(f, -1, _DX, borderType=_BORDER)


def _dy(f: np.ndarray) -> np.ndarray:
    return cv2.filter2D(f, -1, _DY, borderType=_BORDER)


def transport_residual(
    mass0: np.ndarray, mass1: np.ndarray, u: np.ndarray, v: np.ndarray, eps: float = 1e-3
) -> np.ndarray:
    """``A u − b = I_t + D_x(Ī u) + D_y(Ī v)`` — the residual of mass conservation (13)."""
    m0, m1 = _check_masses(mass0, mass1)
    mbar = 0.5 * (m0 + m1) + np.float32(eps)
    return (m1 - m0) + _dx(mbar * u) + _dy(mbar * v)


def omt_operator(mbar: np.ndarray, alpha: float):
    """The mat-vec ``(u, v) ↦ (α Ī + AᵀA)(u, v)`` of (17) for mass ``mbar`` (= Ī, ε included)."""
    a = np.float32(alpha)

    def matvec(u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        div = _dx(mbar * u)
        div += _dy(mbar * v)
        # Aᵀ = [Ī D_xᵀ; Ī D_yᵀ] and D_xᵀ = −D_x.
        return mbar * (a * u - _dx(div)), mbar * (a * v - _dy(div))

    return matvec


def omt_rhs(m0: np.ndarray, m1: np.ndarray, mbar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Aᵀ b`` of (17) with ``b = −I_t = I0 − I1``."""
    b = m0 - m1
    return -mbar * _dx(b), -mbar * _dy(b)


def _diagonal(mbar: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact diagonal of (17): ``α Ī_i + Ī_i² Σ_j (D_x)_{ji}²`` (¼ per in-image neighbour)."""
    h, w = mbar.shape
    nx = np.full((1, w), 0.5, np.float32)
    nx[0, 0] = nx[0, -1] = 0.25
    ny = np.full((h, 1), 0.5, np.float32)
    ny[0, 0] = ny[-1, 0] = 0.25
    base = np.float32(alpha) * mbar
    sq = mbar * mbar
    return base + sq * nx, base + sq * ny


def _diff_matrix(n: int) -> sp.csr_matrix:
    """1-D central difference with zero outside: ``(f[i+1] − f[i−1])/2``."""
    return sp.diags([-0.5 * np.ones(n - 1), 0.5 * np.ones(n - 1)], [-1, 1], format="csr")


def omt_matrix(
    mass0: np.ndarray, mass1: np.ndarray, alpha: float = 1e-3, eps: float = 1e-3
) -> tuple[sp.csc_matrix, np.ndarray]:
    """The sparse system (17): ``(α Ī + AᵀA, Aᵀ b)`` in float64.

    Unknowns are ``[u.ravel(), v.ravel()]``.
    """
    _check_params(alpha, eps)
    m0, m1 = _check_masses(mass0, mass1)
    m0 = m0.astype(np.float64)
    m1 = m1.astype(np.float64)
    h, w = m0.shape
    dx = sp.kron(sp.identity(h), _diff_matrix(w), format="csr")
    dy = sp.kron(_diff_matrix(h), sp.identity(w), format="csr")
    mbar = (0.5 * (m0 + m1) + eps).ravel()
    ibar = sp.diags(mbar)
    a_mat = sp.hstack([dx @ ibar, dy @ ibar], format="csr")
    b = (m0 - m1).ravel()
    lhs = alpha * sp.block_diag([ibar, ibar]) + a_mat.T @ a_mat
    return lhs.tocsc(), a_mat.T @ b


def omt_flow_reference(
    mass0: np.ndarray, mass1: np.ndarray, alpha: float = 1e-3, eps: float = 1e-3
) -> tuple[np.ndarray, np.ndarray]:
    """OMT flow by a direct sparse solve of (17) — the reference (small images only)."""
    lhs, rhs = omt_matrix(mass0, mass1, alpha, eps)
    h, w = mass0.shape
    if h * w > 250_000:
        raise InputError("mass0", f"{h}×{w} is too large for the direct reference solver")
    x = spla.spsolve(lhs, rhs, permc_spec="COLAMD")
    n = h * w
    return x[:n].reshape(h, w).astype(np.float32), x[n:].reshape(h, w).astype(np.float32)


@dataclass(frozen=True, eq=False)
class OmtResult:
    """The fast solver's output: flow ``(u, v)`` (float32 H×W, px/frame) and convergence data.

    ``residual`` is ``‖r‖/‖Aᵀb‖`` of (17) at exit (0 when the right-hand side is 0).
    ``potential`` is the dual variable μ of :func:`omt_flow_dual` (``u = D_ᵀμ``), its warm start.
    """

    u: np.ndarray
    v: np.ndarray
    iterations: int
    residual: float
    converged: bool
    potential: np.ndarray | None = None


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.dot(a.ravel(), b.ravel()))


def _prepare(
    mass0: np.ndarray, mass1: np.ndarray, alpha: float, eps: float, max_iter: int,
    region: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Checked inputs of the fast solvers: ``(m0, m1, Ī = (m0 + m1)/2 + ε, region as float32
    0/1 or None)``."""
    _check_params(alpha, eps)
    if int(max_iter) != max_iter or max_iter < 0:
        raise InputError("max_iter", f"must be a non-negative integer, got {max_iter}")
    m0, m1 = _check_masses(mass0, mass1)
    mbar = 0.5 * (m0 + m1) + np.float32(eps)
    if region is None:
        return m0, m1, mbar, None
    check_mask(region, "region")
    if region.shape != m0.shape:
        raise InputError("region", f"shape {region.shape} differs from the mass {m0.shape}")
    return m0, m1, mbar, region.astype(np.float32)


def _pcg(
    matvec: Callable[[np.ndarray, np.ndarray], np.ndarray],
    pre: np.ndarray,
    b: np.ndarray,
    x: np.ndarray,
    tol: float,
    max_iter: int,
    warm: bool,
    bnorm: float,
) -> tuple[int, float]:
    """Jacobi-preconditioned conjugate gradients on ``A x = b``, updating ``x`` in place.

    ``matvec(x, out)`` writes ``A x`` into ``out``; ``pre`` is the inverse diagonal. Stops when
    ``‖r‖ ≤ tol·‖b‖`` or after ``max_iter`` iterations (or on a non-positive curvature, which an
    SPD system never gives). ``bnorm`` is ``‖b‖`` (the callers have it). Returns
    ``(iterations, ‖r‖)``.
    """
    ap = np.empty_like(b)
    tmp = np.empty_like(b)
    r = b - matvec(x, ap) if warm else b.copy()
    z = pre * r
    q = z.copy()
    rz = _dot(r, z)
    rnorm = np.sqrt(_dot(r, r))
    k = 0
    while k < max_iter and rnorm > tol * bnorm:
        matvec(q, ap)
        pap = _dot(q, ap)
        if pap <= 0.0:
            break
        step = np.float32(rz / pap)
        np.multiply(q, step, out=tmp)
        x += tmp
        np.multiply(ap, step, out=tmp)
        r -= tmp
        k += 1
        rnorm = np.sqrt(_dot(r, r))
        np.multiply(pre, r, out=z)
        rz_new = _dot(r, z)
        beta = np.float32(rz_new / rz) if rz > 0 else np.float32(0)
        rz = rz_new
        q *= beta
        q += z
    return k, float(rnorm)


def omt_flow(
    mass0: np.ndarray,
    mass1: np.ndarray,
    alpha: float = 1e-3,
    eps: float = 1e-3,
    max_iter: int = 50,
    tol: float = 1e-3,
    u0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    region: np.ndarray | None = None,
) -> OmtResult:
    """OMT flow (17) by matrix-free Jacobi-preconditioned conjugate gradients.

    Stops after ``max_iter`` iterations or when ``‖r‖ ≤ tol·‖Aᵀb‖``. ``u0, v0`` warm-start the
    iteration. With a bool ``region`` mask the unknowns outside it are fixed at 0 (the system is
    restricted to the region; the mat-vec still runs on the whole array, so crop first when the
    region is small). Constant or zero mass gives a zero right-hand side and a zero flow.
    """
    m0, m1, mbar, reg = _prepare(mass0, mass1, alpha, eps, max_iter, region)
    shape = m0.shape
    # Planar (2, H, W) arrays: one pass per vector operation for both flow components.
    mb2 = np.stack([mbar, mbar])
    b = np.stack(omt_rhs(m0, m1, mbar))
    pre = 1.0 / np.stack(_diagonal(mbar, alpha))
    keep = None
    if reg is not None:
        keep = np.stack([reg, reg])
        b *= keep
        pre *= keep
    a = np.float32(alpha)
    div = np.empty(shape, np.float32)
    tmp = np.empty_like(b)
    grad = np.empty_like(b)

    def matvec(x: np.ndarray, out: np.ndarray) -> np.ndarray:
        np.multiply(mb2, x, out=tmp)
        cv2.filter2D(tmp[0], -1, _DX, dst=div, borderType=_BORDER)
        np.add(div, cv2.filter2D(tmp[1], -1, _DY, borderType=_BORDER), out=div)
        cv2.filter2D(div, -1, _DX, dst=grad[0], borderType=_BORDER)
        cv2.filter2D(div, -1, _DY, dst=grad[1], borderType=_BORDER)
        np.multiply(x, a, out=out)
        np.subtract(out, grad, out=out)
        np.multiply(out, mb2, out=out)
        if keep is not None:
            np.multiply(out, keep, out=out)
        return out

    def start(w: np.ndarray | None, name: str) -> np.ndarray:
        if w is None:
            return np.zeros(shape, np.float32)
        if not isinstance(w, np.ndarray) or w.shape != shape:
            raise InputError(name, f"warm start must have shape {shape}")
        return w.astype(np.float32)

    x = np.stack([start(u0, "u0"), start(v0, "v0")])
    if keep is not None:
        x *= keep
    bnorm = np.sqrt(_dot(b, b))
    if bnorm == 0.0:
        z = np.zeros(shape, np.float32)
        return OmtResult(z, z.copy(), 0, 0.0, True)
    k, rnorm = _pcg(matvec, pre, b, x, tol, max_iter, u0 is not None or v0 is not None, bnorm)
    rel = float(rnorm / bnorm)
    return OmtResult(x[0].copy(), x[1].copy(), k, rel, rel <= tol)


_NEIGH_X = np.array([[0.25, 0.0, 0.25]], np.float32)
_NEIGH_Y = _NEIGH_X.T.copy()


def omt_flow_dual(
    mass0: np.ndarray,
    mass1: np.ndarray,
    alpha: float = 1e-3,
    eps: float = 1e-3,
    max_iter: int = 200,
    tol: float = 1e-3,
    mu0: np.ndarray | None = None,
    region: np.ndarray | None = None,
) -> OmtResult:
    """OMT flow (17) through its dual: half the unknowns, same solution.

    With ``W = Ī`` (``Ī·1_region`` when restricted), the optimality condition of (16),
    ``α Ī u + Ī Dᵀ(D Ī u − b) = 0``, gives ``u = Dᵀμ`` with ``μ = −(D Ī u − b)/α``, i.e.

        ``(α I + D W Dᵀ) μ = b``,   ``u = 1_region · Dᵀ μ``,   ``D = [D_x, D_y]``,

    one scalar SPD system (a weighted, wide-stencil Laplacian) instead of the 2N system (17); the
    OMT velocity is a discrete gradient field, as transport theory says. Solved matrix-free by
    Jacobi-preconditioned CG, stopping when the dual residual is ≤ ``tol·‖b‖``; ``mu0`` (the
    previous call's ``potential``) warm-starts it. ``residual`` reports (17)'s relative residual.
    """
    m0, m1, mbar, keep = _prepare(mass0, mass1, alpha, eps, max_iter, region)
    shape = m0.shape
    weight = mbar if keep is None else mbar * keep
    a = np.float32(alpha)
    b = (m0 - m1).astype(np.float32)
    pre = 1.0 / (a + cv2.filter2D(weight, -1, _NEIGH_X, borderType=_BORDER)
                 + cv2.filter2D(weight, -1, _NEIGH_Y, borderType=_BORDER))
    gx = np.empty(shape, np.float32)
    gy = np.empty(shape, np.float32)

    def matvec(x: np.ndarray, out: np.ndarray) -> np.ndarray:
        # (α I + D W Dᵀ) x with Dᵀ = −D: α x − D_x(W D_x x) − D_y(W D_y x).
        cv2.filter2D(x, -1, _DX, dst=gx, borderType=_BORDER)
        cv2.filter2D(x, -1, _DY, dst=gy, borderType=_BORDER)
        np.multiply(gx, weight, out=gx)
        np.multiply(gy, weight, out=gy)
        np.multiply(x, a, out=out)
        np.subtract(out, cv2.filter2D(gx, -1, _DX, borderType=_BORDER), out=out)
        np.subtract(out, cv2.filter2D(gy, -1, _DY, borderType=_BORDER), out=out)
        return out

    bnorm = np.sqrt(_dot(b, b))
    if bnorm == 0.0:
        z = np.zeros(shape, np.float32)
        return OmtResult(z, z.copy(), 0, 0.0, True, z.copy())
    if mu0 is not None and (not isinstance(mu0, np.ndarray) or mu0.shape != shape):
        raise InputError("mu0", f"warm start must have shape {shape}")
    x = np.zeros(shape, np.float32) if mu0 is None else mu0.astype(np.float32)
    k, rnorm = _pcg(matvec, pre, b, x, tol, max_iter, mu0 is not None, bnorm)
    u = -cv2.filter2D(x, -1, _DX, borderType=_BORDER)
    v = -cv2.filter2D(x, -1, _DY, borderType=_BORDER)
    if keep is not None:
        u *= keep
        v *= keep
    # Report the residual of the primal system (17) for the returned flow.
    bu, bv = omt_rhs(m0, m1, mbar)
    mu_, mv_ = omt_operator(mbar, alpha)(u, v)
    ru, rv = bu - mu_, bv - mv_
    if keep is not None:
        ru *= keep
        rv *= keep
    pn = np.sqrt(_dot(bu, bu) + _dot(bv, bv))
    rel = float(np.sqrt(_dot(ru, ru) + _dot(rv, rv)) / pn) if pn > 0 else 0.0
    return OmtResult(u, v, k, rel, bool(rnorm <= tol * bnorm), x)


def omt_flow_pyramid(
    mass0: np.ndarray,
    mass1: np.ndarray,
    level: int = 1,
    alpha: float = 1e-3,
    eps: float = 1e-3,
    max_iter: int = 50,
    tol: float = 1e-3,
    u0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
) -> OmtResult:
    """:func:`omt_flow` on pyramid level ``level``; flow resized back and scaled by ``2**level``.

    The warm start ``u0, v0`` is at the coarse level in coarse pixels (``result.u`` of the
    previous call is at full size — keep the coarse flow yourself, or use :func:`omt_flow` on an
    image you downsampled).
    """
    m0, m1 = _check_masses(mass0, mass1)
    h, w = m0.shape
    c0, c1 = pyramid_down(m0, level), pyramid_down(m1, level)
    r = omt_flow(c0, c1, alpha, eps, max_iter, tol, u0, v0)
    s = np.float32(2.0 ** level)
    up = cv2.INTER_LINEAR
    return OmtResult(
        cv2.resize(r.u, (w, h), interpolation=up) * s,
        cv2.resize(r.v, (w, h), interpolation=up) * s,
        r.iterations,
        r.residual,
        r.converged,
    )
