"""Navigation sensors and the state estimator (issue 16 item 3).

Sensors (all errors per earth axis; horizontal and vertical σ differ):

- **IMU accelerometer** at the physics rate: the true earth-frame acceleration plus a bias (a
  random turn-on value of σ ``accel_bias`` that then random-walks) and white noise
  ``accel_noise`` [m/s²/√Hz·√rate, given per sample].
- **GNSS** at ``gnss_hz`` with ``gnss_latency`` s delay: the true position at the sampling time
  plus a first-order Gauss–Markov error (σ ``gnss_corr``, correlation time ``gnss_tau``: the slow
  wander of an uncorrected single-frequency fix — it does *not* average out over a hover) and
  white noise ``gnss_white``.
- **AHRS** (attitude and rates): the true attitude plus a Gauss–Markov error (σ ``att_sigma``,
  ``att_tau``) and white noise on the rates (``gyro_noise``). Not filtered here: an AHRS output
  model.

Estimator: a linear Kalman filter per earth axis on ``(p, v, b_a, e_g)`` — position, velocity,
accelerometer bias and the GNSS Gauss–Markov error (unobservable, so the position covariance
honestly keeps it). Prediction with the accelerometer at every physics step (scalar ``math``),
covariance propagated in closed blocks at each GNSS update (NumPy, 4×4; x and y share one
covariance since their models are identical). The delayed GNSS fix is compared with the
estimate buffered at its sampling time and the correction applied to the current state (the
usual delayed-measurement approximation). It is the filter the controller and the geolocation
use when ``sim.estimator = "kf"`` (default ``"truth"``: the thesis's lab, where the Qball flew
under motion capture).

Typical numbers of the preset (:data:`FIELD_SENSORS`): u-blox M8-class single-frequency GNSS
(2.5 m CEP horizontal open-sky per its data sheet; split here into 1.0 m correlated + 0.3 m white
per axis, τ = 60 s, 10 Hz, 100 ms latency), MEMS IMU of the ICM-20602 class (accelerometer noise
100 µg/√Hz, turn-on bias ~ 0.05 m/s²), AHRS attitude error 0.5° (τ = 30 s).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .normals import NormalStream

__all__ = ["SensorParams", "FIELD_SENSORS", "Navigation", "NavEstimate"]


@dataclass(frozen=True)
class SensorParams:
    """Sensor error model (see the module docstring). σ in SI units, per axis."""

    gnss_hz: float = 10.0
    gnss_latency: float = 0.1
    gnss_white: float = 0.3
    gnss_corr: float = 1.0
    gnss_tau: float = 60.0
    gnss_vertical_factor: float = 1.8
    accel_noise: float = 0.05
    accel_bias: float = 0.05
    accel_bias_walk: float = 0.002
    att_sigma: float = 0.0087
    att_tau: float = 30.0
    gyro_noise: float = 0.005

    def __post_init__(self) -> None:
        for name in ("gnss_hz", "gnss_tau", "att_tau", "gnss_vertical_factor"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v)
                                           and v > 0):
                raise ConfigError(f"sensors.{name}", f"must be a positive number, got {v!r}")
        for name in ("gnss_latency", "gnss_white", "gnss_corr", "accel_noise", "accel_bias",
                     "accel_bias_walk", "att_sigma", "gyro_noise"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v)
                                           and v >= 0):
                raise ConfigError(f"sensors.{name}", f"must be ≥ 0, got {v!r}")
        if self.gnss_latency > 2.0:
            raise ConfigError("sensors.gnss_latency", "must be ≤ 2 s")


FIELD_SENSORS = SensorParams()
"""The defaults: a u-blox M8-class GNSS and a consumer MEMS IMU (module docstring)."""


@dataclass(frozen=True)
class NavEstimate:
    """The estimated state (16-vector like the true one; thrusts copied) and its covariance:
    ``pos_cov`` (3 per-axis variances of position), ``att_sigma`` [rad]."""

    state: tuple[float, ...]
    pos_var: tuple[float, float, float]
    att_sigma: float
    pos_var_corr: tuple[float, float, float]


def _axis_model(dt: float, tau_g: float) -> np.ndarray:
    """Φ of ``(p, v, b, e)`` over ``dt`` with the accelerometer as input."""
    return np.array([[1.0, dt, -0.5 * dt * dt, 0.0],
                     [0.0, 1.0, -dt, 0.0],
                     [0.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, math.exp(-dt / tau_g)]])


class Navigation:
    """Sensors + estimator. Call :meth:`step` once per physics step with the true state and the
    true acceleration; :attr:`estimate` is what the controller and the geolocation use."""

    def __init__(self, params: SensorParams, dt: float, seed: int, initial: tuple[float, ...]):
        self.p = params
        self.dt = dt
        self.rng = np.random.default_rng(seed + 911)
        sp = params
        # true sensor error states (per axis x, y, z)
        vf = (1.0, 1.0, sp.gnss_vertical_factor)
        self._vf = vf
        self.bias = [sp.accel_bias * float(n) for n in self.rng.standard_normal(3)]
        self.gm = [sp.gnss_corr * f * float(n) for f, n in zip(vf, self.rng.standard_normal(3),
                                                               strict=True)]
        self.att_err = [sp.att_sigma * float(n) for n in self.rng.standard_normal(3)]
        # filter state per axis: [p, v, b, e]
        self.x = [[float(initial[i]), float(initial[6 + i]), 0.0, 0.0] for i in range(3)]
        self.P = []
        for f in (1.0, sp.gnss_vertical_factor):
            self.P.append(np.diag([(sp.gnss_corr * f) ** 2 + (sp.gnss_white * f) ** 2 + 1e-4,
                                   0.01, sp.accel_bias ** 2 + 1e-8,
                                   (sp.gnss_corr * f) ** 2 + 1e-8]))
        self._gnss_period = 1.0 / sp.gnss_hz
        self._n_per = max(1, int(round(self._gnss_period / dt)))
        self._phi = _axis_model(dt * self._n_per, sp.gnss_tau)
        self._q = [self._process_noise(f, dt * self._n_per) for f in (1.0, sp.gnss_vertical_factor)]
        self._lat_steps = int(round(sp.gnss_latency / dt))
        self._hist: deque[tuple[float, ...]] = deque(maxlen=self._lat_steps + 2)
        self._queue: deque[tuple[int, tuple[float, float, float]]] = deque()
        self._k = 0
        # per-step constants of step() (the same products it formed each step, so the same bits)
        self._normals = NormalStream(self.rng)
        self._a_gm = math.exp(-dt / sp.gnss_tau)
        self._a_att = math.exp(-dt / sp.att_tau)
        self._bias_drive = sp.accel_bias_walk * math.sqrt(dt)
        self._gm_drive = [sp.gnss_corr * f * math.sqrt(1 - self._a_gm * self._a_gm) for f in vf]
        self._att_drive = sp.att_sigma * math.sqrt(1 - self._a_att * self._a_att)
        self._white = [sp.gnss_white * f for f in vf]
        self._pv = self._pos_var()
        self.estimate = NavEstimate(tuple(initial), self._pv, sp.att_sigma, self._pv)

    def _process_noise(self, f: float, T: float) -> np.ndarray:
        """Discrete process noise of ``(p, v, b, e)`` over ``T`` (accelerometer white noise as a
        per-sample σ at the physics rate, bias random walk, GNSS Gauss–Markov drive)."""
        sp = self.p
        qa = sp.accel_noise ** 2 * self.dt  # continuous PSD [(m/s²)²·s]
        qb = sp.accel_bias_walk ** 2
        q = np.zeros((4, 4))
        q[0, 0] = qa * T ** 3 / 3
        q[0, 1] = q[1, 0] = qa * T ** 2 / 2
        q[1, 1] = qa * T
        q[2, 2] = qb * T
        s = sp.gnss_corr * f
        q[3, 3] = s * s * (1 - math.exp(-2 * T / sp.gnss_tau))
        return q

    def _pos_var(self) -> tuple[float, float, float]:
        h, v = self.P
        return (float(h[0, 0]), float(h[0, 0]), float(v[0, 0]))

    def _pos_var_corr(self) -> tuple[float, float, float]:
        """The part of the position variance that is correlated over a hover (the GNSS
        Gauss–Markov error and the bias): all but the white share."""
        return self._pos_var()

    def step(self, true_state: tuple[float, ...], true_acc: tuple[float, float, float],
             t: float) -> NavEstimate:
        """One physics step: the sensor error processes, the accelerometer prediction and, when
        a delayed GNSS fix arrives, the update. Scalar ``math`` on Python floats (normals from a
        :class:`~firesight.uav.normals.NormalStream`, constants from ``__init__``): the
        operations of :meth:`reference_step`, in its order, so the same bits
        (tests/uav/test_field.py)."""
        sp, dt = self.p, self.dt
        n = self._normals.take(15)
        # sensor error processes
        a_gm, a_att, bd, ad = self._a_gm, self._a_att, self._bias_drive, self._att_drive
        bias, gm, att, gd = self.bias, self.gm, self.att_err, self._gm_drive
        for i in (0, 1, 2):
            bias[i] += bd * n[i]
            gm[i] = a_gm * gm[i] + gd[i] * n[3 + i]
            att[i] = a_att * att[i] + ad * n[6 + i]
        # prediction with the accelerometer
        an = sp.accel_noise
        x = self.x
        for i in (0, 1, 2):
            am = true_acc[i] + bias[i] + an * n[9 + i]
            p, v, b, e = x[i]
            a = am - b
            x[i] = [p + v * dt + 0.5 * a * dt * dt, v + a * dt, b, e * a_gm]
        self._hist.append((x[0][0], x[1][0], x[2][0]))
        # GNSS sampling (true position at sampling time) and delayed arrival
        if self._k % self._n_per == 0:
            w = self._normals.take(3)
            wh = self._white
            z = (true_state[0] + gm[0] + wh[0] * w[0], true_state[1] + gm[1] + wh[1] * w[1],
                 true_state[2] + gm[2] + wh[2] * w[2])
            self._queue.append((self._k + self._lat_steps, z))
            self.P = [self._phi @ P @ self._phi.T + q for P, q in zip(self.P, self._q,
                                                                     strict=True)]
            self._pv = self._pos_var()
        queue = self._queue
        while queue and queue[0][0] <= self._k:
            self._gnss_update(queue.popleft()[1])
        self._k += 1
        s = true_state
        g = sp.gyro_noise
        est = (x[0][0], x[1][0], x[2][0], s[3] + att[0], s[4] + att[1], s[5] + att[2],
               x[0][1], x[1][1], x[2][1], s[9] + n[12] * g, s[10] + n[13] * g,
               s[11] + n[14] * g, s[12], s[13], s[14], s[15])
        pv = self._pv
        self.estimate = NavEstimate(est, pv, sp.att_sigma, pv)
        return self.estimate

    def _gnss_update(self, z: tuple[float, float, float]) -> None:
        """The Kalman update with the delayed fix ``z`` against the estimate buffered at its
        sampling time."""
        sp = self.p
        past = self._hist[0] if len(self._hist) > self._lat_steps else self._hist[-1]
        Hm = np.array([1.0, 0.0, 0.0, 1.0])
        for j, P in enumerate(self.P):
            f = 1.0 if j == 0 else sp.gnss_vertical_factor
            r = (sp.gnss_white * f) ** 2 + 1e-6
            S = float(Hm @ P @ Hm) + r
            K = (P @ Hm) / S
            axes = (0, 1) if j == 0 else (2,)
            for i in axes:
                y = z[i] - (past[i] + self.x[i][3])
                self.x[i] = [xi + float(ki) * y for xi, ki in zip(self.x[i], K, strict=True)]
            self.P[j] = (np.eye(4) - np.outer(K, Hm)) @ P
        self._pv = self._pos_var()

    def reference_step(self, true_state: tuple[float, ...], true_acc: tuple[float, float, float],
                       t: float) -> NavEstimate:
        """:meth:`step` in its first, plain form (a NumPy draw and NumPy scalars per step, the
        constants recomputed): the reference the fast step is tested against. It draws from
        ``self.rng`` directly, so one :class:`Navigation` must use one form only."""
        sp, dt, rng = self.p, self.dt, self.rng
        n = rng.standard_normal(15)
        # sensor error processes
        a_gm = math.exp(-dt / sp.gnss_tau)
        a_att = math.exp(-dt / sp.att_tau)
        for i in range(3):
            self.bias[i] += sp.accel_bias_walk * math.sqrt(dt) * n[i]
            self.gm[i] = a_gm * self.gm[i] + sp.gnss_corr * self._vf[i] * math.sqrt(
                1 - a_gm * a_gm) * n[3 + i]
            self.att_err[i] = a_att * self.att_err[i] + sp.att_sigma * math.sqrt(
                1 - a_att * a_att) * n[6 + i]
        # prediction with the accelerometer
        for i in range(3):
            am = true_acc[i] + self.bias[i] + sp.accel_noise * n[9 + i]
            p, v, b, e = self.x[i]
            a = am - b
            self.x[i] = [p + v * dt + 0.5 * a * dt * dt, v + a * dt, b, e * a_gm]
        self._hist.append((self.x[0][0], self.x[1][0], self.x[2][0]))
        # GNSS sampling (true position at sampling time) and delayed arrival
        if self._k % self._n_per == 0:
            w = rng.standard_normal(3)
            z = tuple(true_state[i] + self.gm[i] + sp.gnss_white * self._vf[i] * w[i]
                      for i in range(3))
            self._queue.append((self._k + self._lat_steps, z))  # type: ignore[arg-type]
            # covariance prediction over one GNSS period
            self.P = [self._phi @ P @ self._phi.T + q for P, q in zip(self.P, self._q,
                                                                     strict=True)]
        while self._queue and self._queue[0][0] <= self._k:
            _, z = self._queue.popleft()
            self._gnss_update(z)  # the update itself is the same in both forms
        self._k += 1
        s = true_state
        nr = n[12:15] * sp.gyro_noise
        est = (self.x[0][0], self.x[1][0], self.x[2][0],
               s[3] + self.att_err[0], s[4] + self.att_err[1], s[5] + self.att_err[2],
               self.x[0][1], self.x[1][1], self.x[2][1],
               s[9] + nr[0], s[10] + nr[1], s[11] + nr[2], *s[12:16])
        self.estimate = NavEstimate(est, self._pos_var(), sp.att_sigma, self._pos_var_corr())
        return self.estimate
