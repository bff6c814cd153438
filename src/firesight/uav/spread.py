"""Elliptical fire spread for the simulator's fires (the thesis's future work, issue 16 item 5).

A spreading fire grows as the Canadian Fire Behaviour Prediction (FBP) System's elliptical
fire: an ellipse whose head advances at the head rate of spread ``R_H`` along the spread
direction ``ŵ``, whose back advances at ``R_B`` the other way, and whose length-to-breadth ratio
is ``LB``. Sources — FBP: Forestry Canada Fire Danger Group (1992), *Development and Structure
of the Canadian Forest Fire Behavior Prediction System*, Inf. Rep. ST-X-3; equation numbers as
in Wotton, Alexander & Taylor (2009), *Updates and revisions to the 1992 Canadian Forest Fire
Behavior Prediction System*, Inf. Rep. GLC-X-10. Ellipse: Van Wagner (1969), *A simple fire
growth model*, For. Chron. 45, 103–104.

- **Rates of spread.** With a fuel type (``fuel = "C2"`` …) and the optional extra
  ``firesight[spread]`` (the MIT-licensed ``cffdrs-fire`` package, ``from cffdrs.cffbps import
  FBP``): ``R_H`` = FBP ``hros``, ``R_B`` = ``bros`` (m/min → m/s), the spread direction from
  ``raz`` and the net effective wind speed ``WSV`` from ``wsv`` (wind and slope combined), for
  the scenario's wind (10-m open wind, km/h = 3.6 × m/s), the fire's FFMC, BUI, slope and
  aspect. Without a fuel type (pure NumPy, no extra): ``ros`` = ``R_H`` [m/s] given by the user,
  ``back_ros`` = ``R_B`` (default 0.2 ``R_H``, *chosen*: FBP's C-2 at 10 km/h, FFMC 85 gives
  0.23), the direction of the wind, ``WSV`` = the wind speed.
- **Length-to-breadth ratio** from ``WSV`` [km/h] (unless ``lb`` is given):
  ``LB = 1 + 8.729·(1 − exp(−0.030·WSV))^2.155`` (eq. 79, all fuels but grass);
  grass (O-1a/O-1b): ``LB = 1.1·WSV^0.464`` for ``WSV ≥ 1`` km/h, else 1 (eqs. 80–81).
- **Flank rate of spread** ``R_F = (R_H + R_B) / (2·LB)`` (eq. 89).
- **Shape** (steady state, no acceleration): after spreading for ``s`` seconds the burned area
  is the ellipse with head distance ``R_H·s`` and back distance ``R_B·s`` from the ignition
  point, length ``L = (R_H + R_B)·s``, breadth ``L / LB``, centre ``ignition + ŵ·(R_H − R_B)·s/2``.
  Every distance is proportional to ``s``, so the ellipses are homothetic about the ignition
  point and a ground point ``p`` is reached at the ``s`` solving (``(u, v)`` = ``p − ignition``
  along ``ŵ`` and across it; ``c = (R_H − R_B)/2``, ``a = (R_H + R_B)/2``, ``b = a/LB``)::

      (u − c·s)²/a² + v²/b² = s²   ⇒   s = 2C / (B + √(B² + 4AC)),
      A = 1 − c²/a²,  B = 2uc/a²,  C = u²/a² + v²/b²                              (S1)

  (:func:`arrival_scale`; the stable root form, valid also for ``R_B = 0`` where ``A = 0``).
- **Flaming zone**: the points reached in the last ``residence`` seconds (``s − τ_r < S(p) ≤
  s``); earlier ones are burned out (char). ``τ_r`` = 60 s (*chosen*, the order of surface-fire
  flame residence times).
- **Initial size**: at the fire's ``start`` the ellipse already has the area of a disc of
  diameter ``size``: ``s₀ = size·√LB / (R_H + R_B)``.

Truth the mission's estimates are scored against (:meth:`Spread.truth`): the head rate ``R_H``
(the speed of the support of the front along ``ŵ``) and the growth rate of the
equal-area radius ``√(A/π) = a·s/√LB``, i.e. ``(R_H + R_B)/(2·√LB)`` m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["Spread", "length_to_breadth", "arrival_scale", "fbp_spread", "FBP_FUELS",
           "fbp_available", "DEFAULT_BACK_RATIO", "DEFAULT_RESIDENCE"]

FBP_FUELS = ("C1", "C2", "C3", "C4", "C5", "C6", "C7", "D1", "D2", "M1", "M2", "M3", "M4",
             "S1", "S2", "S3", "O1a", "O1b")
"""FBP fuel type codes accepted as ``fuel`` (Forestry Canada 1992, Table 1)."""

DEFAULT_BACK_RATIO = 0.2
"""``R_B / R_H`` when only ``ros`` is given (*chosen*; see the module docstring)."""

DEFAULT_RESIDENCE = 60.0
"""Flaming residence time [s] (*chosen*)."""


def length_to_breadth(wsv_kmh: float, grass: bool = False) -> float:
    """FBP length-to-breadth ratio from the net effective wind speed [km/h]: eq. 79, or for
    grass fuels eqs. 80–81."""
    w = max(0.0, float(wsv_kmh))
    if grass:
        return 1.1 * w ** 0.464 if w >= 1.0 else 1.0
    return 1.0 + 8.729 * (1.0 - math.exp(-0.030 * w)) ** 2.155


def arrival_scale(u: np.ndarray, v: np.ndarray, head: float, back: float,
                  lb: float) -> np.ndarray:
    """(S1): the spread time ``s`` [s] at which the front reaches the points ``(u, v)`` [m]
    (along / across the spread direction, from the ignition point)."""
    a = 0.5 * (head + back)
    c = 0.5 * (head - back)
    b = a / lb
    ia2 = 1.0 / (a * a)
    qa = 1.0 - c * c * ia2
    qb = (2.0 * c * ia2) * u
    qc = u * u * ia2 + v * v * (1.0 / (b * b))
    den = qb + np.sqrt(qb * qb + (4.0 * qa) * qc)
    with np.errstate(divide="ignore", invalid="ignore"):
        # den ≤ 0 only behind a fire with no back spread (R_B = 0): never reached
        s = np.where(den > 0, 2.0 * qc / den, np.where(qc > 0, np.inf, 0.0))
    return s


@dataclass(frozen=True)
class Spread:
    """A fire's resolved spread: ``head``/``back`` rates [m/s], ``lb``, the spread
    ``direction`` [deg, CCW from east], the flaming ``residence`` [s], the initial scale ``s0``
    [s] and where the rates came from (``"given"`` or ``"fbp:<fuel>"``)."""

    head: float
    back: float
    lb: float
    direction: float
    residence: float = DEFAULT_RESIDENCE
    s0: float = 0.0
    source: str = "given"

    @property
    def flank(self) -> float:
        """Eq. 89: ``(R_H + R_B) / (2·LB)`` [m/s]."""
        return (self.head + self.back) / (2.0 * self.lb)

    @property
    def axis(self) -> tuple[float, float]:
        a = math.radians(self.direction)
        return (math.cos(a), math.sin(a))

    def scale(self, elapsed: float) -> float:
        """``s`` [s] after ``elapsed`` seconds of spread (``s₀`` at the start)."""
        return self.s0 + max(0.0, elapsed)

    def ellipse(self, elapsed: float) -> tuple[float, float, float]:
        """``(centre offset along ŵ, semi-major a, semi-minor b)`` [m] after ``elapsed`` s."""
        s = self.scale(elapsed)
        a = 0.5 * (self.head + self.back) * s
        return 0.5 * (self.head - self.back) * s, a, a / self.lb

    def area(self, elapsed: float) -> float:
        """Burned + burning area [m²] (π·a·b)."""
        _, a, b = self.ellipse(elapsed)
        return math.pi * a * b

    def truth(self) -> dict[str, float]:
        """What an estimate of the spread is scored against."""
        return {"ros_m_s": self.head, "back_ros_m_s": self.back, "flank_ros_m_s": self.flank,
                "lb": self.lb, "direction_deg": self.direction % 360.0,
                "radius_rate_m_s": 0.5 * (self.head + self.back) / math.sqrt(self.lb)}


def fbp_available() -> bool:
    """Whether the optional FBP library (``cffdrs-fire``, extra ``firesight[spread]``) imports."""
    try:
        import cffdrs.cffbps  # noqa: F401
    except ImportError:
        return False
    return True


def fbp_spread(fuel: str, wind_speed: float, wind_direction: float, ffmc: float, bui: float,
               slope: float = 0.0, aspect: float = 0.0, key: str = "fuel") -> dict[str, float]:
    """Head/back rates [m/s], the spread direction [deg CCW from east] and WSV [km/h] from the
    FBP System (``cffdrs-fire``) for a wind of ``wind_speed`` m/s blowing *towards*
    ``wind_direction`` (deg CCW from east), FFMC, BUI, slope [%] and aspect [deg]."""
    if fuel not in FBP_FUELS:
        raise ConfigError(key, f"must be one of {', '.join(FBP_FUELS)}, got {fuel!r}")
    try:
        from cffdrs.cffbps import FBP
    except ImportError:
        raise ConfigError(key, f"fuel {fuel!r} needs the FBP System: pip install "
                          "'firesight[spread]' (cffdrs-fire, MIT), or give ros [m/s] "
                          "instead") from None
    towards_compass = (90.0 - wind_direction) % 360.0
    wd_from = (towards_compass + 180.0) % 360.0
    fbp = FBP()
    # latitude, longitude, elevation and date only set the foliar moisture (crown fire
    # initiation): a mid-latitude boreal site in July (chosen)
    fbp.initialize(fuel_type=fuel, wx_date=20240716, lat=50.0, long=-100.0, elevation=300.0,
                   slope=float(slope), aspect=float(aspect), ws=3.6 * float(wind_speed),
                   wd=wd_from, ffmc=float(ffmc), bui=float(bui),
                   out_request=["hros", "bros", "raz", "wsv"])
    hros, bros, raz, wsv = (float(np.asarray(v).ravel()[0]) for v in fbp.runFBP())
    if not all(math.isfinite(v) for v in (hros, bros, raz, wsv)):
        raise ConfigError(key, f"FBP gave no rate of spread for {fuel} (ffmc {ffmc}, bui "
                          f"{bui})")
    return {"head": hros / 60.0, "back": bros / 60.0, "direction": (90.0 - raz) % 360.0,
            "wsv": wsv}
