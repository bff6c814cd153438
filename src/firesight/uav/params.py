"""Vehicle, controller and camera parameters, with the source of every number (spec §8).

The thesis flew a Quanser Qball-X4 but lists no model values; the defaults below are the
commonly published Qball-X4 model values the spec names. Numbers the spec does not give are
marked *assumed* with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["VehicleParams", "ControlParams", "CameraParams", "BatteryParams", "G",
           "VEHICLE_PRESETS", "CONTROL_PRESETS"]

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
    motor_delay:
        Pure delay [s] between the controller's command and the motors (ESC/bus latency);
        0 in the thesis model.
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
    motor_delay: float = 0.0

    def __post_init__(self) -> None:
        from ..errors import ConfigError

        if not (isinstance(self.motor_delay, int | float) and 0 <= self.motor_delay <= 0.2):
            raise ConfigError("vehicle.motor_delay", f"must be in [0, 0.2] s, got "
                              f"{self.motor_delay!r}")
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

    The thesis gives no gains; these are *chosen*. The LQR design poles of the position loop
    (double integrator, Q = diag(4, 1, 4, 1), R = I) are −2.05 and −9.59 rad/s (for
    each axis; :func:`firesight.uav.stability.design_poles`); with the inner loop and the
    15 rad/s motor lag the closed loop is stable but its attitude mode is lightly damped —
    ``firesight simulate --check`` prints every pole with and without an actuator delay.

    ``q_pos``, ``q_vel``, ``r_att`` are the diagonal weights of Q and R in (41) for the
    double-integrator state (x, ẋ, y, ẏ) and input (θ_r, φ_r). ``max_tilt`` clips the attitude
    references [rad]. ``lam_*`` are the surface slopes λ of ``s = ė + λ·e``, ``k_*`` the
    switching gains of (34), ``eps_*`` the boundary-layer widths of ``sat(s/ε)``; ``switching``
    is ``"sat"`` (default, no chattering) or ``"sgn"`` (the thesis's (35)).

    ``q_int`` > 0 adds integral action to the position loop (not in the thesis; off by default):
    the LQR of (41) is designed on the double integrator augmented with the integral of the
    position error (LQI), weight ``q_int`` on it, so a steady wind load leaves no offset.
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
    q_int: float = 0.0

    def __post_init__(self) -> None:
        from ..errors import ConfigError

        if isinstance(self.q_int, bool) or not (isinstance(self.q_int, int | float)
                                                and math.isfinite(self.q_int)
                                                and self.q_int >= 0):
            raise ConfigError("control.q_int", f"must be ≥ 0, got {self.q_int!r}")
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
    ``gimbal``: a roll/pitch-stabilised mount (the camera follows the vehicle's yaw only); the
    thesis camera is hard-mounted (False).
    """

    width: int = 752
    height: int = 582
    focal_mm: float = 3.6
    sensor_w_mm: float = 4.8
    sensor_h_mm: float = 3.6
    fps: float = 12.5
    mount_offset: float = 0.0
    tilt_deg: float = 0.0
    gimbal: bool = False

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


@dataclass(frozen=True)
class BatteryParams:
    """Battery and return-to-home (``capacity_wh`` = 0: no battery model, the thesis's lab).

    Power ``P = hover_power · mean_i (u_i / u_hover)^1.5`` (momentum theory: induced power grows
    with thrust^1.5) + ``avionics_power``. Return-to-home starts when the energy left falls
    under the energy to fly home at ``transit_speed`` (hover power, × ``rth_factor``) plus
    ``reserve`` of the capacity.
    """

    capacity_wh: float = 0.0
    hover_power_w: float = 0.0
    avionics_power_w: float = 0.0
    reserve: float = 0.2
    rth_factor: float = 1.3

    def __post_init__(self) -> None:
        from ..errors import ConfigError

        for name in ("capacity_wh", "hover_power_w", "avionics_power_w"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v)
                                           and v >= 0):
                raise ConfigError(f"battery.{name}", f"must be ≥ 0, got {v!r}")
        if self.capacity_wh > 0 and not self.hover_power_w > 0:
            raise ConfigError("battery.hover_power_w", "must be > 0 with a battery")
        if not 0 <= self.reserve < 1:
            raise ConfigError("battery.reserve", f"must be in [0, 1), got {self.reserve!r}")
        if not 1 <= self.rth_factor <= 5:
            raise ConfigError("battery.rth_factor", f"must be in [1, 5], got {self.rth_factor!r}")

    @property
    def enabled(self) -> bool:
        return self.capacity_wh > 0


SURVEY_VEHICLE = VehicleParams(
    mass=3.77, arm=0.334, Km=20.3, omega_m=12.0, Ix=0.08, Iy=0.10, Iz=0.15, Cm=0.015,
    K1=1.13, K2=1.13, K3=1.5, K4=0.05, K5=0.05, K6=0.05, motor_delay=0.015)
"""``survey-4kg``: a mid-size survey quadrotor of the DJI Matrice 30 class.

Published (DJI Matrice 30 specifications): take-off mass 3.77 kg with batteries (max 4.0 kg),
diagonal wheelbase 668 mm → arm 0.334 m, max horizontal speed 23 m/s, max flight time 41 min,
two TB30 batteries of 131.6 Wh. *Assumed*: thrust-to-weight 2.2 (typical of survey quadrotors;
not published) → K_m = 2.2·m·g/4 = 20.3 N; motor bandwidth 12 rad/s (≈ 80 ms for 17-inch
propellers); inertias from a 2.8 kg body box of 365 × 215 × 195 mm plus four 0.25 kg motor/prop
masses at the arm (0.08, 0.10, 0.15 kg·m²); horizontal drag of (26) fitted linear so that 23 m/s
needs a 35° tilt (K1 = K2 = m·g·tan 35° / 23 = 1.13 N·s/m; real drag is closer to quadratic,
so this overstates the load below ≈ 10 m/s and understates it above); K3 = 1.5, K4..K6 = 0.05;
a 15 ms ESC/bus delay.
"""

SURVEY_CONTROL = ControlParams(q_pos=1.0, q_vel=1.0, r_att=50.0, max_tilt=0.5, lam_z=2.0,
                               k_z=4.0, eps_z=2.0, lam_psi=3.0, k_psi=3.0, eps_psi=1.0,
                               lam_att=6.0, k_att=12.0, eps_att=1.0, q_int=0.2)
"""Gains for ``survey-4kg`` (*chosen* with ``firesight simulate --check``): the slower outer
loop (R = 50: design poles −1.08 rad/s) and attitude loop (λ = 6, k = 12) keep the closed loop
damped (least ζ ≈ 0.3) with the 12 rad/s motors and up to a 30 ms delay; LQI weight 0.2
removes the steady wind offset; tilt limit 0.5 rad (a 15 m/s wind needs ≈ 0.42 rad)."""

SURVEY_BATTERY = BatteryParams(capacity_wh=263.2, hover_power_w=385.0, avionics_power_w=0.0)
"""Two TB30 (2 × 131.6 Wh); hover power from the published 41-min flight time
(263.2 Wh / 41 min ≈ 385 W, the avionics included)."""

VEHICLE_PRESETS = {"qball-x4": VehicleParams(), "survey-4kg": SURVEY_VEHICLE}
CONTROL_PRESETS = {"qball-x4": ControlParams(), "survey-4kg": SURVEY_CONTROL}
BATTERY_PRESETS = {"none": BatteryParams(), "survey-4kg": SURVEY_BATTERY}
