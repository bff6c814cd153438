"""Tuning the fuzzy smoke system with an extended Kalman filter (spec §7, eqs. (67)–(71)).

State ``x`` = every membership-function parameter (71); process model ``f`` = identity
(``F = I``, process noise ``Q``); measurement ``d_i`` = target likelihood of training pixel ``i``,
``h(x)`` = the fuzzy output for that pixel, ``H = ∂h/∂x`` (:func:`~firesight.smoke.fuzzy.jacobian`).
Recursion (70)::

    K = P Hᵀ (R + H P Hᵀ)⁻¹,   x ← x + K (d − h(x)),   P ← P − K H P + Q

A batch of ``m`` pixels is one vector measurement. For ``m`` larger than the state the gain is
computed in the algebraically identical information form
``P⁺ = (P⁻¹ + Hᵀ R⁻¹ H)⁻¹``, ``K = P⁺ Hᵀ R⁻¹`` (a 45×45 solve instead of an m×m one; tested equal
to the direct form). After every step the parameters are projected back to valid ones
(:func:`~firesight.smoke.params.project`).

Targets (**Choice** of the spec): (a) :func:`train_supervised` — from labelled masks, smoke = 1,
background = 0; (b) :class:`OnlineTuner` — per frame from the detector's own confident pixels
(likelihood > ``high`` → 1, < ``low`` → 0) on a sample of at most ``samples`` pixels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .fuzzy import FuzzySmoke, RuleBase, jacobian
from .params import N_SETS, FuzzyParams, project

__all__ = [
    "EKFNoise",
    "EKF",
    "TrainingPool",
    "TrainResult",
    "train_supervised",
    "OnlineTuner",
    "parameter_scales",
]


def parameter_scales(params: FuzzyParams) -> np.ndarray:
    """A natural scale of every state entry: the mean spacing of its variable's centres.

    Variances are set relative to it, so intensity (0–255) and likelihood (0–1) parameters get
    comparable relative uncertainty."""
    out = []
    for s in params.sets():
        spacing = max(float(np.mean(np.diff(s.centre))), 1e-6)
        out.append(np.full(N_SETS * 3, spacing))
    return np.concatenate(out)


@dataclass(frozen=True)
class EKFNoise:
    """Noise levels of (67): ``p0``/``q`` are standard deviations as fractions of each
    parameter's scale (:func:`parameter_scales`); ``r`` is the measurement noise variance of one
    pixel's likelihood."""

    p0: float = 0.3
    q: float = 0.003
    r: float = 0.25

    def __post_init__(self) -> None:
        for k in ("p0", "q", "r"):
            v = getattr(self, k)
            if not np.isfinite(v) or v < 0 or (k != "q" and v == 0):
                raise InputError(f"ekf {k}", f"must be positive, got {v}")


class EKF:
    """The recursion (70) on the 45-entry state of (71), with projection after each step."""

    def __init__(self, params: FuzzyParams, rules: RuleBase, noise: EKFNoise | None = None):
        self.noise = noise or EKFNoise()
        self.rules = rules
        self.x = project(params.to_vector())
        scale = parameter_scales(params)
        self.P = np.diag((self.noise.p0 * scale) ** 2)
        self.Q = np.diag((self.noise.q * scale) ** 2)

    @property
    def params(self) -> FuzzyParams:
        return FuzzyParams.from_vector(self.x)

    def step(self, intensity: np.ndarray, spread: np.ndarray, target: np.ndarray,
             r: float | np.ndarray | None = None, form: str = "auto") -> float:
        """One EKF update with a batch of pixels; returns the mean squared error before it.

        ``r`` overrides the measurement noise (scalar or one variance per pixel — a per-pixel
        weight of the least-squares problem). ``form`` = ``"direct"`` (m×m inverse of (70)),
        ``"information"`` (45×45) or ``"auto"`` (the smaller)."""
        d = np.asarray(target, dtype=np.float64).reshape(-1)
        y, h = jacobian(self.params, self.rules, intensity, spread)
        if d.shape != y.shape:
            raise InputError("ekf target", f"expected {y.size} values, got {d.size}")
        rv = np.broadcast_to(np.asarray(self.noise.r if r is None else r, np.float64), d.shape)
        err = d - y
        p = self.P
        n = self.x.size
        if form == "direct" or (form == "auto" and d.size <= n):
            s = h @ p @ h.T + np.diag(rv)
            k = np.linalg.solve(s, h @ p).T  # P Hᵀ S⁻¹ (S symmetric)
            p_post = p - k @ h @ p
        elif form in ("information", "auto"):
            hr = h.T / rv  # Hᵀ R⁻¹
            info = np.linalg.inv(p) + hr @ h
            p_post = np.linalg.inv(info)
            k = p_post @ hr
        else:
            raise InputError("ekf form", f"expected direct, information or auto, got {form!r}")
        self.x = project(self.x + k @ err)
        self.P = 0.5 * (p_post + p_post.T) + self.Q
        return float(np.mean(err**2))


@dataclass(frozen=True)
class TrainingPool:
    """Labelled pixels summarised as counts per integer ``(I, Ts)`` cell — a sufficient
    statistic, since the fuzzy output depends on nothing else. ``pos[I, Ts]``/``neg[I, Ts]`` count
    smoke/background pixels."""

    pos: np.ndarray
    neg: np.ndarray

    @classmethod
    def from_images(cls, images: Sequence[np.ndarray], masks: Sequence[np.ndarray]) -> TrainingPool:
        from .crisp import smoke_inputs

        pos = np.zeros((256, 256), np.int64)
        neg = np.zeros((256, 256), np.int64)
        for k, (img, m) in enumerate(zip(images, masks, strict=True)):
            i, t = smoke_inputs(img)
            if m.shape != i.shape:
                raise InputError(f"mask {k}", f"shape {m.shape} differs from image {i.shape}")
            cell = i.astype(np.int64) * 256 + t
            m = m.astype(bool)
            pos += np.bincount(cell[m], minlength=65536).reshape(256, 256)
            neg += np.bincount(cell[~m], minlength=65536).reshape(256, 256)
        return cls(pos, neg)

    def sample(self, rng: np.random.Generator, n: int, pos_fraction: float,
               region: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``n`` pixels ``(I, Ts, target)``: ``pos_fraction`` of them smoke, drawn in proportion
        to the counts (optionally only from cells where ``region`` is True)."""
        n_pos = int(round(n * pos_fraction))
        out_i, out_t, out_d = [], [], []
        for counts, cnt, target in ((self.pos, n_pos, 1.0), (self.neg, n - n_pos, 0.0)):
            c = counts if region is None else np.where(region, counts, 0)
            tot = c.sum()
            if cnt <= 0 or tot == 0:
                continue
            cells = rng.choice(65536, size=cnt, p=(c.ravel() / tot))
            out_i.append(cells // 256)
            out_t.append(cells % 256)
            out_d.append(np.full(cnt, target))
        if not out_i:
            raise InputError("training pool", "no pixels to sample")
        return (np.concatenate(out_i).astype(np.float64), np.concatenate(out_t).astype(np.float64),
                np.concatenate(out_d))

    def weighted_error(self, y: np.ndarray, pos_fraction: float) -> float:
        """Mean squared error of a likelihood table ``y[I, Ts]`` under the sampling weights."""
        p, q = self.pos.sum(), self.neg.sum()
        e_pos = float((self.pos * (1 - y) ** 2).sum() / max(p, 1))
        e_neg = float((self.neg * y**2).sum() / max(q, 1))
        return pos_fraction * e_pos + (1 - pos_fraction) * e_neg


@dataclass
class TrainResult:
    """Learned parameters and the error trace (weighted MSE on the training pool per epoch)."""

    params: FuzzyParams
    errors: list[float] = field(default_factory=list)


def train_supervised(
    pool: TrainingPool,
    params: FuzzyParams,
    rules: RuleBase,
    *,
    steps: int = 600,
    batch: int = 256,
    pos_fraction: float = 0.5,
    noise: EKFNoise | None = None,
    seed: int = 0,
    active_only: bool = True,
) -> TrainResult:
    """Supervised EKF tuning (Choice (a)) from a labelled pixel pool.

    Each step draws ``batch`` pixels (``pos_fraction`` smoke) and applies one update of (70).
    ``active_only`` draws only pixels where some rule fires under the current parameters (the
    others have ``y = 0`` and a zero Jacobian row, so they carry no information)."""
    if not 0.0 < pos_fraction < 1.0:
        raise InputError("pos_fraction", f"must be in (0, 1), got {pos_fraction}")
    rng = np.random.default_rng(seed)
    ekf = EKF(params, rules, noise)
    fs = FuzzySmoke(ekf.params, rules)
    errors = [pool.weighted_error(fs.lut.astype(np.float64), pos_fraction)]
    for step in range(steps):
        region = fs.active if active_only else None
        try:
            zi, zt, d = pool.sample(rng, batch, pos_fraction, region)
        except InputError:
            zi, zt, d = pool.sample(rng, batch, pos_fraction)
        ekf.step(zi, zt, d)
        fs.set_params(ekf.params)
        if (step + 1) % max(1, steps // 10) == 0 or step == steps - 1:
            errors.append(pool.weighted_error(fs.lut.astype(np.float64), pos_fraction))
    return TrainResult(ekf.params, errors)


class OnlineTuner:
    """On-line self-tuning (Choice (b)): one EKF step per frame from confident pixels.

    Pixels with likelihood > ``high`` become targets 1, pixels where a rule fires and the
    likelihood is < ``low`` become targets 0; at most ``samples`` pixels, half of each kind
    when available, drawn at random. Frames with fewer than ``min_confident`` confident smoke
    pixels get no update (self-training on a handful of pixels only adds noise)."""

    def __init__(self, fuzzy: FuzzySmoke, *, samples: int = 2000, high: float = 0.8,
                 low: float = 0.2, min_confident: int = 50, noise: EKFNoise | None = None,
                 seed: int = 0):
        if samples < 2:
            raise InputError("online samples", f"need at least 2, got {samples}")
        if not 0.0 <= low < high <= 1.0:
            raise InputError("online thresholds", f"need 0 ≤ low < high ≤ 1, got {low}, {high}")
        self.fuzzy = fuzzy
        self.samples = samples
        self.high = high
        self.low = low
        self.min_confident = min_confident
        self.noise = noise or EKFNoise(p0=0.05, q=0.001, r=0.25)
        self.seed = seed
        self.initial = fuzzy.params
        self.reset()

    def reset(self) -> None:
        """Back to the starting parameters and covariance."""
        self.fuzzy.set_params(self.initial)
        self.ekf = EKF(self.initial, self.fuzzy.rules, self.noise)
        self.rng = np.random.default_rng(self.seed)
        self.updates = 0

    def step(self, intensity: np.ndarray, spread: np.ndarray, y: np.ndarray) -> int:
        """Tune on one frame (``uint8`` I, Ts and their current likelihood ``y``); returns the
        number of pixels used (0 when skipped)."""
        flat_y = y.reshape(-1)
        pos = np.flatnonzero(flat_y > self.high)
        if pos.size < self.min_confident:
            return 0
        half = self.samples // 2
        n_pos = min(half, pos.size)
        pick = [self.rng.choice(pos, n_pos, replace=False)]
        # confident negatives: among random candidates, those where a rule fires and y < low
        cand = self.rng.integers(0, flat_y.size, 8 * (self.samples - n_pos))
        flat_i, flat_t = intensity.reshape(-1), spread.reshape(-1)
        ok = self.fuzzy.active[flat_i[cand], flat_t[cand]] & (flat_y[cand] < self.low)
        neg = np.unique(cand[ok])[: self.samples - n_pos]
        if neg.size:
            pick.append(neg)
        idx = np.concatenate(pick)
        d = (flat_y[idx] > self.high).astype(np.float64)
        zi = intensity.reshape(-1)[idx].astype(np.float64)
        zt = spread.reshape(-1)[idx].astype(np.float64)
        self.ekf.step(zi, zt, d)
        self.fuzzy.set_params(self.ekf.params)
        self.updates += 1
        return int(idx.size)

