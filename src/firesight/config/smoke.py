"""The ``[smoke]`` section of :class:`firesight.config.Config` (spec §7)."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError

__all__ = ["SmokeConfig"]


@dataclass(frozen=True)
class SmokeConfig:
    """Settings of the fuzzy smoke methods ``smoke``, ``smoke-fixed`` and ``smoke-otsu``.

    Attributes
    ----------
    params:
        Where the membership functions come from: ``"learned"`` (= ``"learned-corrected"``, the
        model shipped with firesight: EKF-tuned on half of ``smoke-masks`` with the corrected
        rule table), ``"learned-table-5.1"`` (the same tuning with Table 5.1 as printed),
        ``"initial"`` (the untuned sets of Fig. 5.4 with ``rules`` below) or a path to a
        parameter TOML file written by ``firesight train-smoke`` (its own rule table is used).
        See ``docs/notes/smoke.md`` for how each was made and how they score.
    rules:
        Rule table used with ``params = "initial"``: ``"table-5.1"`` (as printed, the spec
        default), ``"corrected"`` (likelihood falling with Ts) or a TOML file.
    threshold:
        Smoke pixel iff likelihood ``y > threshold``.
    i_l1, i_l2, t_max:
        Ranges of the initial sets: ``[I_L1, I_L2]`` for I and ``[0, T_max]`` for Ts (§7).
    online_samples, online_high, online_low, online_min_confident:
        On-line EKF (method ``smoke``): at most this many pixels per frame; targets 1 above
        ``online_high``, 0 below ``online_low``; no update with fewer confident smoke pixels
        than ``online_min_confident``.
    online_p0, online_q, online_r:
        On-line EKF noise: initial and process standard deviations as fractions of each
        parameter's scale, and the per-pixel measurement variance.
    """

    params: str = "learned"
    rules: str = "table-5.1"
    threshold: float = 0.5
    i_l1: float = 150.0
    i_l2: float = 255.0
    t_max: float = 30.0
    online_samples: int = 2000
    online_high: float = 0.8
    online_low: float = 0.4
    online_min_confident: int = 50
    online_p0: float = 0.05
    online_q: float = 0.001
    online_r: float = 0.25

    def __post_init__(self) -> None:
        if not 0.0 <= self.threshold < 1.0:
            raise ConfigError("smoke.threshold", f"must be in [0, 1), got {self.threshold}")
        if not self.i_l2 > self.i_l1:
            raise ConfigError("smoke.i_l2", f"must exceed i_l1 = {self.i_l1}, got {self.i_l2}")
        if not self.t_max > 0:
            raise ConfigError("smoke.t_max", f"must be positive, got {self.t_max}")
        if self.online_samples < 2:
            raise ConfigError("smoke.online_samples", f"need ≥ 2, got {self.online_samples}")
        if not 0.0 <= self.online_low < self.online_high <= 1.0:
            raise ConfigError("smoke.online_high",
                              f"need 0 ≤ online_low < online_high ≤ 1, got "
                              f"{self.online_low}, {self.online_high}")
        for k in ("online_p0", "online_r"):
            if not getattr(self, k) > 0:
                raise ConfigError(f"smoke.{k}", f"must be positive, got {getattr(self, k)}")
        if self.online_q < 0:
            raise ConfigError("smoke.online_q", f"must be ≥ 0, got {self.online_q}")
