"""Parameters of the fuzzy smoke system: the EKF state vector (71), validation, TOML files.

Each fuzzy set is a triangle (60)–(61) with a centre ``c`` and half-widths ``b⁻`` (lower) and
``b⁺`` (upper). A :class:`SetParams` holds the five sets of one variable (ZE…PVB for the inputs,
Z…VB for the output); :class:`FuzzyParams` holds the three variables. The state vector of the
EKF is, in the order of (71)::

    x = [b⁻₁₁ b⁺₁₁ c₁₁ … b⁻₅₁ b⁺₅₁ c₅₁   (input 1: intensity I)
         b⁻₁₂ b⁺₁₂ c₁₂ … b⁻₅₂ b⁺₅₂ c₅₂   (input 2: RGB spread Ts)
         β⁻₁ β⁺₁ γ₁ … β⁻₅ β⁺₅ γ₅]ᵀ        (output: smoke likelihood)

A parameter set is *valid* when every half-width is positive and finite and the centres of each
variable are in strictly increasing order. :func:`project` maps any vector back to a valid one
(used after every EKF step); :func:`validate` rejects invalid ones naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..tomlfile import read_toml
from .rules import N_SETS, RULE_TABLES, RuleBase

__all__ = [
    "SetParams",
    "FuzzyParams",
    "SmokeModel",
    "VARIABLES",
    "N_SETS",
    "initial_params",
    "validate",
    "project",
    "save_model",
    "load_model",
    "model_to_toml",
    "model_from_dict",
]

VARIABLES = ("intensity", "spread", "output")
"""Section names: input z1 = I, input z2 = Ts, output y."""

_DOMAIN = {"intensity": (0.0, 255.0), "spread": (0.0, 255.0), "output": (0.0, 1.0)}
_MIN_WIDTH = {"intensity": 0.5, "spread": 0.25, "output": 1e-3}
_MIN_GAP = {"intensity": 0.25, "spread": 0.1, "output": 1e-3}


@dataclass(frozen=True, eq=False)
class SetParams:
    """The five triangles of one variable: ``centre``, ``lower`` (b⁻) and ``upper`` (b⁺)."""

    centre: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        for name in ("centre", "lower", "upper"):
            a = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1).copy()
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    def __eq__(self, other: object) -> bool:
        keys = ("centre", "lower", "upper")
        return isinstance(other, SetParams) and all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in keys
        )

    def as_rows(self) -> np.ndarray:
        """(5, 3) array of ``[b⁻, b⁺, c]`` per set — the order of (71)."""
        return np.stack([self.lower, self.upper, self.centre], axis=1)


@dataclass(frozen=True, eq=True)
class FuzzyParams:
    """Membership functions of both inputs and the output."""

    intensity: SetParams
    spread: SetParams
    output: SetParams

    def sets(self) -> tuple[SetParams, SetParams, SetParams]:
        return self.intensity, self.spread, self.output

    def to_vector(self) -> np.ndarray:
        """The EKF state x of (71) (45 values)."""
        return np.concatenate([s.as_rows().ravel() for s in self.sets()])

    @classmethod
    def from_vector(cls, x: np.ndarray) -> FuzzyParams:
        """Inverse of :meth:`to_vector` (no validation)."""
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        if x.size != 3 * 3 * N_SETS:
            raise InputError("state vector", f"expected {3 * 3 * N_SETS} values, got {x.size}")
        rows = x.reshape(3, N_SETS, 3)
        return cls(*(SetParams(centre=r[:, 2], lower=r[:, 0], upper=r[:, 1]) for r in rows))

    @staticmethod
    def labels() -> list[str]:
        """Human-readable name of every entry of the state vector, e.g. ``intensity.lower[0]``."""
        return [f"{v}.{p}[{k}]" for v in VARIABLES for k in range(N_SETS)
                for p in ("lower", "upper", "centre")]


@dataclass(frozen=True)
class SmokeModel:
    """A complete fuzzy smoke system: membership functions + rule base (+ free-form metadata)."""

    params: FuzzyParams
    rules: RuleBase
    meta: dict[str, Any] = field(default_factory=dict)


def _evenly(lo: float, hi: float) -> SetParams:
    step = (hi - lo) / (N_SETS - 1)
    centre = lo + step * np.arange(N_SETS)
    w = np.full(N_SETS, step)
    return SetParams(centre=centre, lower=w, upper=w)


def initial_params(i_l1: float = 150.0, i_l2: float = 255.0, t_max: float = 30.0) -> FuzzyParams:
    """The initial membership functions of Fig. 5.4: centres evenly spaced over
    ``[I_L1, I_L2]``, ``[0, T_max]`` and ``[0, 1]``, half-widths equal to the spacing."""
    if not i_l2 > i_l1:
        raise InputError("i_l2", f"must exceed i_l1 ({i_l1}), got {i_l2}")
    if not t_max > 0:
        raise InputError("t_max", f"must be positive, got {t_max}")
    return FuzzyParams(_evenly(i_l1, i_l2), _evenly(0.0, t_max), _evenly(0.0, 1.0))


def validate(params: FuzzyParams, where: str = "") -> FuzzyParams:
    """Raise :class:`InputError` naming the field (``intensity.centre``, ``output.lower[2]``…)
    if a half-width is not positive, a value is not finite or the centres are not increasing."""
    pre = f"{where}: " if where else ""
    for var, s in zip(VARIABLES, params.sets(), strict=True):
        for name in ("centre", "lower", "upper"):
            a = getattr(s, name)
            if a.size != N_SETS:
                raise InputError(f"{pre}{var}.{name}", f"expected {N_SETS} values, got {a.size}")
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise InputError(f"{pre}{var}.{name}[{bad[0]}]", f"not finite: {a[bad[0]]}")
        for name in ("lower", "upper"):
            a = getattr(s, name)
            bad = np.flatnonzero(a <= 0)
            if bad.size:
                k = int(bad[0])
                raise InputError(f"{pre}{var}.{name}[{k}]",
                                 f"half-widths must be positive, got {a[k]}")
        d = np.diff(s.centre)
        bad = np.flatnonzero(d <= 0)
        if bad.size:
            k = int(bad[0])
            raise InputError(
                f"{pre}{var}.centre",
                f"centres must be strictly increasing, got {s.centre[k]} then {s.centre[k + 1]} "
                f"at positions {k}, {k + 1}",
            )
    return params


def project(x: np.ndarray) -> np.ndarray:
    """Map a state vector (71) to the nearest-in-spirit valid one (after each EKF step).

    Per variable: centres clipped to the variable's domain (0–255 for I and Ts, 0–1 for the
    output) then made strictly increasing by a minimum gap; half-widths clipped to
    ``[min_width, domain size]``. Non-finite entries are replaced by the domain midpoint / the
    minimum width.
    """
    rows = np.array(x, dtype=np.float64).reshape(3, N_SETS, 3)
    for v, var in enumerate(VARIABLES):
        lo, hi = _DOMAIN[var]
        span = hi - lo
        gap = _MIN_GAP[var]
        r = rows[v]
        c = np.nan_to_num(r[:, 2], nan=(lo + hi) / 2, posinf=hi, neginf=lo)
        c = np.clip(c, lo, hi)
        for k in range(1, N_SETS):  # 5 entries: a tiny loop over sets, not pixels
            c[k] = max(c[k], c[k - 1] + gap)
        if c[-1] > hi:  # pushed past the top: shift down, keeping the gaps
            c[-1] = hi
            for k in range(N_SETS - 2, -1, -1):
                c[k] = min(c[k], c[k + 1] - gap)
        r[:, 2] = c
        w = np.nan_to_num(r[:, :2], nan=_MIN_WIDTH[var], posinf=span, neginf=_MIN_WIDTH[var])
        r[:, :2] = np.clip(w, _MIN_WIDTH[var], span)
    return rows.reshape(-1)


# ------------------------------------------------------------------ TOML files


def _fmt(v: float) -> str:
    return repr(float(v))


def model_to_toml(model: SmokeModel) -> str:
    """TOML text of a :class:`SmokeModel` (readable by :func:`load_model`)."""
    p = model.params
    lines = [
        "# firesight fuzzy smoke model (spec §7): triangular membership functions (60)-(61)",
        "# centre = c, lower = b- (left half-width), upper = b+ (right half-width), 5 sets each.",
        "",
    ]
    names = {"intensity": "input z1 = HSI intensity I on 0-255 (ZE, PS, PM, PB, PVB)",
             "spread": "input z2 = Ts = max RGB channel difference on 0-255 (ZE … PVB)",
             "output": "output y = smoke likelihood on 0-1 (Z, S, M, B, VB)"}
    for var, s in zip(VARIABLES, p.sets(), strict=True):
        lines.append(f"[{var}]  # {names[var]}")
        for k in ("centre", "lower", "upper"):
            lines.append(f"{k} = [{', '.join(_fmt(v) for v in getattr(s, k))}]")
        lines.append("")
    lines.append("[rules]  # rows: Ts ZE..PVB; columns: I ZE..PVB; entries: output set names")
    lines.append(f'name = "{model.rules.name}"')
    lines.append("table = [")
    for row in model.rules.names():
        lines.append("  [" + ", ".join(f'"{n}"' for n in row) + "],")
    lines.append("]")
    if model.meta:
        lines += ["", "[meta]"]
        for k, v in model.meta.items():
            if isinstance(v, bool):
                lines.append(f"{k} = {'true' if v else 'false'}")
            elif isinstance(v, int | float):
                lines.append(f"{k} = {v!r}")
            elif isinstance(v, list | tuple):
                lines.append(f"{k} = [" + ", ".join(f'"{x}"' for x in v) + "]")
            else:
                lines.append(f'{k} = "{v}"')
    return "\n".join(lines) + "\n"


def save_model(path: str | Path, model: SmokeModel) -> Path:
    """Write ``model`` to a TOML file (parents created); returns the path."""
    validate(model.params)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(model_to_toml(model), encoding="utf-8")
    return p


def _floats(data: dict[str, Any], var: str, key: str, where: str) -> np.ndarray:
    pre = f"{where}: " if where else ""
    if key not in data:
        raise InputError(f"{pre}{var}.{key}", "missing")
    v = data[key]
    if not isinstance(v, list) or not all(
        isinstance(x, int | float) and not isinstance(x, bool) for x in v
    ):
        raise InputError(f"{pre}{var}.{key}", f"expected a list of {N_SETS} numbers, got {v!r}")
    if len(v) != N_SETS:
        raise InputError(f"{pre}{var}.{key}", f"expected {N_SETS} values, got {len(v)}")
    if not all(math.isfinite(float(x)) for x in v):
        raise InputError(f"{pre}{var}.{key}", f"values must be finite, got {v!r}")
    return np.asarray(v, dtype=np.float64)


def model_from_dict(data: dict[str, Any], where: str = "") -> SmokeModel:
    """A validated :class:`SmokeModel` from parsed TOML (errors name the field)."""
    pre = f"{where}: " if where else ""
    known = set(VARIABLES) | {"rules", "meta"}
    for k in data:
        if k not in known:
            raise InputError(f"{pre}{k}", f"unknown section (known: {', '.join(sorted(known))})")
    sets = []
    for var in VARIABLES:
        sec = data.get(var)
        if not isinstance(sec, dict):
            raise InputError(f"{pre}{var}", "missing section (needs centre, lower, upper)")
        for k in sec:
            if k not in ("centre", "lower", "upper"):
                raise InputError(f"{pre}{var}.{k}", "unknown key (known: centre, lower, upper)")
        sets.append(SetParams(*(_floats(sec, var, k, where) for k in ("centre", "lower", "upper"))))
    params = validate(FuzzyParams(*sets), where)
    rules_sec = data.get("rules", {"name": "table-5.1"})
    if not isinstance(rules_sec, dict):
        raise InputError(f"{pre}rules", "expected a table with name and/or table")
    if "table" in rules_sec:
        rules = RuleBase.from_names(rules_sec["table"], str(rules_sec.get("name", "custom")),
                                    where=f"{pre}rules.table")
    else:
        name = rules_sec.get("name", "table-5.1")
        if name not in RULE_TABLES:
            raise InputError(f"{pre}rules.name",
                             f"unknown rule table {name!r} (known: {', '.join(RULE_TABLES)})")
        rules = RULE_TABLES[name]
    meta = data.get("meta", {})
    if not isinstance(meta, dict):
        raise InputError(f"{pre}meta", "expected a table")
    return SmokeModel(params, rules, dict(meta))


def load_model(path: str | Path) -> SmokeModel:
    """Read a model written by :func:`save_model` (or by hand); bad files raise
    :class:`InputError` naming the file and the field."""
    return model_from_dict(read_toml(path, "smoke parameters", InputError), str(path))
