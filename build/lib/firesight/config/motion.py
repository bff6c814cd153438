"""The ``[motion]`` section and its sub-sections: flows (spec §3) and the motion rule (spec §4).

The thesis gives no values for α, f̄ or c; the defaults below are this project's choices (see
``docs/methods/visible.md``), every one a parameter. The table ``[motion]`` holds ``decision``;
each stage has its own sub-table::

    [motion]
    decision = "thesis"          # thesis | gated | compensated
    [motion.hs]                  # Horn–Schunck camera flow (5)–(7)
    [motion.omt]                 # OMT fire flow (13)–(17)
    [motion.mass]                # generalised mass (18)–(19)
    [motion.rule]                # essential pixels (20) and the rule (24)
    [motion.camera]              # camera-motion compensation (``compensated`` only)
    [motion.support]             # spatio-temporal support and the region decision

The flat keys of earlier releases (``hs_alpha``, ``camera_model``, …) are still read: see
:data:`FLAT_KEYS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from .section import Section

__all__ = ["MotionConfig", "HSConfig", "OMTConfig", "MassConfig", "RuleConfig",
           "CameraConfig", "SupportConfig", "FLAT_KEYS", "Decision"]

Decision = Literal["thesis", "gated", "compensated"]


@dataclass(frozen=True)
class HSConfig(Section):
    """Horn–Schunck camera flow (5)–(7): the flow runs on the first pyramid level whose longer
    side is at most ``max_side`` px; ``alpha`` = α (intensities in [0, 1]); ``iter`` Jacobi
    sweeps per frame, warm-started from the previous frame's flow."""

    SECTION = "motion.hs"
    max_side: int = 100
    alpha: float = 0.01
    iter: int = 20

    def check(self) -> None:
        self._require(self.max_side >= 8, "max_side", f"must be ≥ 8, got {self.max_side}")
        self._require(self.alpha > 0, "alpha", f"must be positive, got {self.alpha}")
        self._require(self.iter >= 0, "iter", f"must be ≥ 0, got {self.iter}")


@dataclass(frozen=True)
class OMTConfig(Section):
    """OMT fire flow (13)–(17): pyramid level as for HS (``max_side``); ``alpha`` = α of (15);
    ``eps`` = ε added to Ī; ``iter`` / ``tol`` — CG iteration cap and relative residual;
    ``dilate`` — the unknowns are restricted to the colour mask dilated by this many
    full-resolution px (0 = the whole frame); ``solver`` — ``dual``
    (:func:`~firesight.flow.omt.omt_flow_dual`, the same solution of (17) from an N-unknown
    system) or ``primal`` (:func:`~firesight.flow.omt.omt_flow`, PCG on (17) itself)."""

    SECTION = "motion.omt"
    max_side: int = 200
    alpha: float = 1e-3
    eps: float = 1e-3
    iter: int = 30
    tol: float = 1e-3
    dilate: int = 8
    solver: Literal["dual", "primal"] = "dual"

    def check(self) -> None:
        self._require(self.max_side >= 8, "max_side", f"must be ≥ 8, got {self.max_side}")
        for k in ("alpha", "eps", "tol"):
            self._require(getattr(self, k) > 0, k, f"must be positive, got {getattr(self, k)}")
        for k in ("iter", "dilate"):
            self._require(getattr(self, k) >= 0, k, f"must be ≥ 0, got {getattr(self, k)}")


@dataclass(frozen=True)
class MassConfig(Section):
    """Generalised mass (18)–(19): ``hc`` = H_c, ``a``, ``b``."""

    SECTION = "motion.mass"
    hc: float = 0.083
    a: float = 100.0
    b: float = 0.11


@dataclass(frozen=True)
class RuleConfig(Section):
    """Motion rule (20), (24).

    ``f_bar`` — threshold f̄ on Δf (radians); ``c`` — essential-pixel fraction of (20);
    ``camera_mean`` — circular mean of the HS flow orientation weighted by ``magnitude`` or of
    ``unit`` vectors; ``template_radius`` — half size of the source template (22);
    ``min_speed`` — px/frame below which the camera counts as still (``gated``) and the least
    residual speed of a fire-moving pixel (``gated``, ``compensated``); ``robust_max`` — (20)
    uses this quantile of ‖u‖ instead of the max (1.0 = max).
    """

    SECTION = "motion.rule"
    f_bar: float = math.pi / 4
    c: float = 0.1
    camera_mean: Literal["magnitude", "unit"] = "magnitude"
    template_radius: int = 3
    min_speed: float = 0.05
    robust_max: float = 1.0

    def check(self) -> None:
        self._require(0.0 <= self.c < 1.0, "c", f"must be in [0, 1), got {self.c}")
        self._require(0.0 <= self.f_bar <= math.pi, "f_bar", f"must be in [0, π], got {self.f_bar}")
        self._require(self.template_radius >= 0, "template_radius",
                      f"must be ≥ 0, got {self.template_radius}")
        self._require(0.0 < self.robust_max <= 1.0, "robust_max",
                      f"must be in (0, 1], got {self.robust_max}")


@dataclass(frozen=True)
class CameraConfig(Section):
    """Camera-motion estimate and compensation (``visible-plus``; not in the thesis).

    ``estimate`` — the camera flow vector the ``gated`` rule uses: the ``mean`` or ``median``
    HS vector. For ``decision = "compensated"``: ``model`` — ``hs`` (an affine model fitted to
    the coarse HS flow, :func:`~firesight.flow.motion_rule.fit_affine_flow`), ``features``
    (tracked corners + RANSAC affine, :func:`~firesight.flow.camera_motion.fit_affine_features`,
    falling back to ``hs``) or ``homography`` (the same corners, a RANSAC homography,
    :func:`~firesight.flow.camera_motion.fit_homography_features`, falling back to the affine fit
    of the corners and then to ``hs``); ``compensation`` — ``mass`` (the previous frame's mass
    on the OMT level is warped) or ``frame`` (the previous full-resolution frame is warped and
    reduced like the current one: a rigid object's colour edges then match exactly);
    ``residual_gate`` — > 0 raises the residual speed a pixel needs to
    ``max(min_speed, residual_gate × r)``, ``r`` the fit's RANSAC residual (full-resolution px);
    ``registration_slack`` — > 0 removes from the temporal mass change the part a
    misregistration of ``registration_slack × r`` px explains
    (:func:`~firesight.flow.motion_rule.registration_slack`).
    """

    SECTION = "motion.camera"
    estimate: Literal["mean", "median"] = "mean"
    model: Literal["hs", "features", "homography"] = "hs"
    compensation: Literal["mass", "frame"] = "mass"
    residual_gate: float = 0.0
    registration_slack: float = 0.0

    def check(self) -> None:
        for k in ("residual_gate", "registration_slack"):
            self._require(getattr(self, k) >= 0.0, k, f"must be ≥ 0, got {getattr(self, k)}")


@dataclass(frozen=True)
class SupportConfig(Section):
    """Spatio-temporal support of the motion evidence and the region decision
    (``visible-plus``; not in the thesis).

    The motion mask is the OR of the last ``memory`` frames' masks dilated by ``dilate``
    full-resolution px (``memory`` = 1, ``dilate`` = 0: this frame only, as in the thesis). With
    ``density`` > 0 instead: a pixel is fire-moving iff the fraction of fire-moving pixels within
    ``dilate`` px, averaged over the last ``memory`` frames, is at least ``density``.
    ``region_fraction`` > 0: a connected component of the colour mask is kept whole when at least
    this fraction of its pixels is fire-moving, dropped otherwise (0 = the thesis's per-pixel
    AND).
    """

    SECTION = "motion.support"
    memory: int = 1
    dilate: int = 0
    density: float = 0.0
    region_fraction: float = 0.0

    def check(self) -> None:
        self._require(self.memory >= 1, "memory", f"must be ≥ 1, got {self.memory}")
        self._require(self.dilate >= 0, "dilate", f"must be ≥ 0, got {self.dilate}")
        self._require(0.0 <= self.density <= 1.0, "density",
                      f"must be in [0, 1], got {self.density}")
        self._require(0.0 <= self.region_fraction <= 1.0, "region_fraction",
                      f"must be in [0, 1], got {self.region_fraction}")


@dataclass(frozen=True)
class MotionConfig(Section):
    """Motion layer settings (method ``visible`` and its variants).

    ``decision``:
        ``thesis`` — (24) exactly: fire-moving iff Δf > f̄ (and essential, (20)).
        ``gated`` — when the camera flow vector is shorter than ``rule.min_speed`` px/frame
        (a still camera: f_α is noise) a pixel is fire-moving iff it is essential and its OMT
        flow is faster than ``min_speed``; otherwise the thesis rule.
        ``compensated`` (``visible-plus``) — the camera's motion (``[motion.camera]``) is
        removed from the previous frame before the OMT flow; a pixel is fire-moving iff it is
        essential and its residual OMT flow is faster than ``min_speed`` (or the residual gate).
    """

    SECTION = "motion"
    decision: Decision = "thesis"
    hs: HSConfig = field(default_factory=HSConfig)
    omt: OMTConfig = field(default_factory=OMTConfig)
    mass: MassConfig = field(default_factory=MassConfig)
    rule: RuleConfig = field(default_factory=RuleConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    support: SupportConfig = field(default_factory=SupportConfig)


FLAT_KEYS: dict[str, str] = {
    "hs_max_side": "hs.max_side", "hs_alpha": "hs.alpha", "hs_iter": "hs.iter",
    "omt_max_side": "omt.max_side", "omt_alpha": "omt.alpha", "omt_eps": "omt.eps",
    "omt_iter": "omt.iter", "omt_tol": "omt.tol", "omt_dilate": "omt.dilate",
    "omt_solver": "omt.solver",
    "mass_hc": "mass.hc", "mass_a": "mass.a", "mass_b": "mass.b",
    "f_bar": "rule.f_bar", "c": "rule.c", "camera_mean": "rule.camera_mean",
    "template_radius": "rule.template_radius", "min_speed": "rule.min_speed",
    "robust_max": "rule.robust_max",
    "camera_estimate": "camera.estimate", "camera_model": "camera.model",
    "compensation": "camera.compensation", "residual_gate": "camera.residual_gate",
    "registration_slack": "camera.registration_slack",
    "memory": "support.memory", "motion_dilate": "support.dilate",
    "motion_density": "support.density", "region_fraction": "support.region_fraction",
}
"""Flat ``[motion]`` keys of earlier releases → their key under ``[motion]`` now. They are
still read (with a deprecation warning naming the new key)."""

MotionConfig.ALIASES = FLAT_KEYS
