"""Vehicle, controller and camera parameters, with the source of every number (spec §8).

The thesis flew a Quanser Qball-X4 but lists no model values; the defaults below are the
commonly published Qball-X4 model values the spec names. Numbers the spec does not give are
marked *assumed* with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["VehicleParams", "ControlParams", "CameraParams", "G"]

G = 9.81
"""Gravity [m/s²] (spec §8)."""


@dataclass(frozen=True)
class VehicleParams:
    """Quadrotor model (26)–(28).

    Attributes (all SI)
    -------------------
    mass:
        m = 1.4 kg (spec §8, Qball-X4).
    arm:
        L = 0.2 m, centre to rotor (spec §8).
    Km:
        K_m = 120 N, motor thrust gain of (28) (spec §8).
    omega_m:
        ω_m = 15 rad/s, motor bandwidth of (28) (spec §8).
    Ix, Iy, Iz:
        0.03, 0.03, 0.04 kg·m² (spec §8).
    Cm:
        Yaw torque per newton of thrust in the mixer (27), metres. *Assumed* 0.01 m (a typical
        rotor drag-to-thrust ratio); the spec gives no value.
    K1 … K6:
        Drag coefficients of (26), ≈ 0.01 (spec §8).
    g:
        9.81 m/s² (spec §8).
    """

    mass: float = 1.4
    arm: float = 0.2
    Km: float = 120.0
    omega_m: float = 15.0
    Ix: float = 0.03
    Iy: float = 0.03
    Iz: float = 0.04
    Cm: float = 0.01
    K1: float = 0.01
    K2: float = 0.01
    K3: float = 0.01
    K4: float = 0.01
    K5: float = 0.01
    K6: float = 0.01
    g: float = G

    def __post_init__(self) -> None:
        from ..errors import ConfigError

        for name in ("mass", "arm", "Km", "omega_m", "Ix", "Iy", "Iz", "Cm", "g"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"vehicle.{name}", f"must be a positive number, got {v!r}")
        for name in ("K1", "K2", "K3", "K4", "K5", "K6"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"vehicle.{name}", f"must be ≥ 0, got {v!r}")

    @property
    def hover_command(self) -> float:
        """Per-motor PWM command in [0, 1] that holds hover: m·g / (4·K_m)."""
        return self.mass * self.g / (4.0 * self.Km)


@dataclass(frozen=True)
class ControlParams:
    """LQR position loop (39)–(41) and sliding-mode inner loops (32)–(35), (42)–(43).

    The thesis gives no gains; these are *chosen* so the attitude loop (poles near −10 and
    −20 rad/s inside the boundary layer) is well separated from the position loop (LQR
    closed-loop poles near −1.5 rad/s) and stays stable with the 15 rad/s motor lag.

    ``q_pos``, ``q_vel``, ``r_att`` are the diagonal weights of Q and R in (41) for the
    double-integrator state (x, ẋ, y, ẏ) and input (θ_r, φ_r). ``max_tilt`` clips the attitude
    references [rad]. ``lam_*`` are the surface slopes λ of ``s = ė + λ·e``, ``k_*`` the
    switching gains of (34), ``eps_*`` the boundary-layer widths of ``sat(s/ε)``; ``switching``
    is ``"sat"`` (default, no chattering) or ``"sgn"`` (the thesis's (35)).
    """

    q_pos: float = 4.0
    q_vel: float = 1.0
    r_att: float = 1.0
    max_tilt: float = 0.25
    lam_z: float = 2.0
    k_z: float = 4.0
    eps_z: float = 2.0
    lam_psi: float = 3.0
    k_psi: float = 3.0
    eps_psi: float = 1.0
    lam_att: float = 10.0
    k_att: float = 20.0
    eps_att: float = 1.0
    switching: str = "sat"

    def __post_init__(self) -> None:
        from ..errors import ConfigError

        for name in ("q_pos", "q_vel", "r_att", "max_tilt", "lam_z", "k_z", "eps_z", "lam_psi",
                     "k_psi", "eps_psi", "lam_att", "k_att", "eps_att"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"control.{name}", f"must be a positive number, got {v!r}")
        if self.switching not in ("sat", "sgn"):
            raise ConfigError("control.switching", f"must be 'sat' or 'sgn', got "
                              f"{self.switching!r}")


@dataclass(frozen=True)
class CameraParams:
    """The onboard camera of the lab experiment (Table 3.2), looking straight down.

    ``width`` × ``height`` = 752 × 582 (Table 3.2); ``focal_mm`` = 3.6 (the short end of the
    3.6–6 mm lens, Table 3.2); a 1/3-inch CCD (Table 3.2) has a 4.8 mm × 3.6 mm active area.
    ``fps`` is *assumed* (Table 3.2 gives none; 12.5 Hz = every second frame of the PAL CCD,
    what the detector sustains on one core). ``mount_offset`` is the lens position below the
    vehicle centre [m]; ``tilt_deg`` tilts the optical axis forward from straight down.
    """

    width: int = 752
    height: int = 582
    focal_mm: float = 3.6
    sensor_w_mm: float = 4.8
    sensor_h_mm: float = 3.6
    fps: float = 12.5
    mount_offset: float = 0.0
    tilt_deg: float = 0.0

    def __post_init__(self) -> None:
        from ..errors import ConfigError

        for name in ("width", "height"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 16 <= v <= 8192):
                raise ConfigError(f"camera.{name}", f"must be an integer in [16, 8192], got {v!r}")
        for name in ("focal_mm", "sensor_w_mm", "sensor_h_mm", "fps"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"camera.{name}", f"must be a positive number, got {v!r}")
        if not (-80.0 <= self.tilt_deg <= 80.0):
            raise ConfigError("camera.tilt_deg", f"must be in [-80, 80], got {self.tilt_deg!r}")

    @property
    def fx(self) -> float:
        """Focal length in pixels along x: f / (sensor width / width)."""
        return self.focal_mm * self.width / self.sensor_w_mm

    @property
    def fy(self) -> float:
        """Focal length in pixels along y: f / (sensor height / height)."""
        return self.focal_mm * self.height / self.sensor_h_mm
