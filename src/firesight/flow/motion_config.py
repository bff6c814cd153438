"""The ``[motion]`` configuration section: flows (spec §3) and the motion rule (spec §4).

It lives here, outside :mod:`firesight.detect`, so :mod:`firesight.config` can import it without
an import cycle. The thesis gives no values for α, f̄ or c; the defaults below are this project's
choices (see ``docs/motion.md``), every one a parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["MotionConfig"]

_DECISIONS = ("thesis", "gated", "compensated")
_CAMERA_MEANS = ("magnitude", "unit")


@dataclass(frozen=True)
class MotionConfig:
    """Motion layer settings.

    Horn–Schunck camera flow (5)–(7):
        ``hs_max_side`` — the flow runs on the first pyramid level whose longer side is at most
        this many pixels; ``hs_alpha`` (α, intensities in [0, 1]); ``hs_iter`` Jacobi sweeps per
        frame, warm-started from the previous frame's flow.
    OMT fire flow (13)–(19):
        ``omt_max_side`` — pyramid level as for HS; ``omt_alpha`` (α of (15)); ``omt_eps`` (ε
        added to Ī); ``omt_iter`` / ``omt_tol`` — CG iteration cap and relative residual;
        ``omt_dilate`` — the OMT unknowns are restricted to the colour mask dilated by this many
        full-resolution pixels (0 = the whole frame); ``omt_solver`` — ``"dual"``
        (:func:`~firesight.flow.omt.omt_flow_dual`, the same solution of (17) from an N-unknown
        system) or ``"primal"`` (:func:`~firesight.flow.omt.omt_flow`, PCG on (17) itself);
        ``mass_hc``, ``mass_a``, ``mass_b`` —
        H_c, a, b of (18)–(19).
    Motion rule (20), (24):
        ``f_bar`` — threshold f̄ on Δf in radians; ``c`` — essential-pixel fraction of (20);
        ``camera_mean`` — circular mean of the HS flow orientation weighted by ``"magnitude"``
        or of ``"unit"`` vectors; ``template_radius`` — half size of the source template (22).
    ``decision``:
        ``"thesis"`` — (24) exactly: fire-moving iff Δf > f̄ (and essential, (20)).
        ``"gated"`` — this project's variant (method ``visible-plus``): when the mean HS flow
        vector is shorter than ``min_speed`` px/frame (a still camera, f_α is noise) a pixel is
        fire-moving iff it is essential and its OMT flow is faster than ``min_speed``; otherwise
        the thesis rule. See ``docs/motion.md`` for the measured gain.
        ``"compensated"`` — an affine camera model fitted to the HS flow is removed from the
        previous frame's mass before the OMT flow; a pixel is then fire-moving iff it is
        essential and its residual OMT flow is faster than ``min_speed``.
    ``camera_estimate``, ``robust_max``, ``memory``, ``motion_dilate`` (``visible-plus``):
        the camera flow vector used by the gate is the ``"mean"`` or ``"median"`` HS vector;
        (20) uses the ``robust_max`` quantile of ‖u‖ instead of the max (1.0 = max); the motion
        mask is the OR of the last ``memory`` frames' masks (1 = this frame only) dilated by
        ``motion_dilate`` full-resolution px (0 = none). With ``motion_density`` > 0 instead:
        a pixel is fire-moving iff the fraction of fire-moving pixels within ``motion_dilate`` px,
        averaged over the last ``memory`` frames, is at least ``motion_density``.
    ``camera_model`` (``"compensated"`` only):
        ``"hs"`` — the affine camera model is fitted to the coarse HS flow
        (:func:`~firesight.detect.motion.fit_affine_flow`); ``"features"`` (``visible-plus``) —
        tracked corners and RANSAC (:func:`~firesight.detect.camera_motion.fit_affine_features`),
        falling back to ``"hs"`` on a frame with too few trackable corners; ``"homography"``
        (``visible-plus``) — the same corners, a RANSAC homography
        (:func:`~firesight.detect.camera_motion.fit_homography_features`: exact for a camera
        over flat ground that pitches and rolls), falling back to the affine fit of the corners
        and then to ``"hs"``.
    ``compensation`` (``"compensated"`` only):
        ``"mass"`` — the previous frame's generalised mass (18)–(19) on the OMT level is warped
        by the camera model; ``"frame"`` (``visible-plus``) — the previous *full-resolution*
        frame is warped, and its pyramid level and mass are computed as for the current frame.
        Resampling a coarse level shifts and blurs sharp colour edges by a fraction of a coarse
        pixel, and the mass is a non-linear function of colour, so a rigid fire-coloured object
        keeps a residual mass change along its outline, which the OMT flow spreads over its
        whole area (docs/motion.md, "Static fire-coloured objects under UAV motion").
    ``residual_gate`` (``"compensated"`` only; ``visible-plus``: 0.75):
        > 0 raises the residual speed a pixel needs to ``max(min_speed, residual_gate × r)``,
        with ``r`` the camera fit's registration error level — the median distance of its
        RANSAC inliers from the model, full-resolution px (``CameraFit.residual``; 0.01–0.1 px
        for a still or slowly panning camera, 0.3–0.6 px while a UAV swings 50–100 px/frame).
        A residual flow below the registration error cannot be told from misregistration.
    ``registration_slack`` (``"compensated"`` only; ``visible-plus``: 1):
        > 0 removes from the temporal mass change, before the OMT flow, the part a
        misregistration of ``registration_slack × r`` px (``r`` as above) explains:
        ``|∇I|·registration_slack·r``, a soft threshold
        (:func:`~firesight.detect.motion.registration_slack`). A rigid object's residual change
        lies on its outline, where ``|∇I|`` is large; a flame's flicker does not.
    ``region_fraction``:
        > 0 enables the region decision (``visible-plus``): a connected component of the colour
        mask is kept whole when at least this fraction of its pixels is fire-moving, dropped
        otherwise (0 = the thesis's per-pixel AND).
    """

    hs_max_side: int = 100
    hs_alpha: float = 0.01
    hs_iter: int = 20
    omt_max_side: int = 200
    omt_alpha: float = 1e-3
    omt_eps: float = 1e-3
    omt_iter: int = 30
    omt_tol: float = 1e-3
    omt_dilate: int = 8
    omt_solver: str = "dual"
    mass_hc: float = 0.083
    mass_a: float = 100.0
    mass_b: float = 0.11
    f_bar: float = math.pi / 4
    c: float = 0.1
    camera_mean: str = "magnitude"
    template_radius: int = 3
    decision: str = "thesis"
    min_speed: float = 0.05
    region_fraction: float = 0.0
    camera_estimate: str = "mean"
    robust_max: float = 1.0
    memory: int = 1
    motion_dilate: int = 0
    motion_density: float = 0.0
    camera_model: str = "hs"
    compensation: str = "mass"
    residual_gate: float = 0.0
    registration_slack: float = 0.0

    def __post_init__(self) -> None:
        if self.decision not in _DECISIONS:
            raise ValueError(f"motion.decision must be one of {_DECISIONS}, got {self.decision!r}")
        if self.camera_mean not in _CAMERA_MEANS:
            raise ValueError(
                f"motion.camera_mean must be one of {_CAMERA_MEANS}, got {self.camera_mean!r}"
            )
        if not 0.0 <= self.c < 1.0:
            raise ValueError(f"motion.c must be in [0, 1), got {self.c}")
        if not 0.0 <= self.f_bar <= math.pi:
            raise ValueError(f"motion.f_bar must be in [0, π], got {self.f_bar}")
        for name in ("hs_max_side", "omt_max_side"):
            if getattr(self, name) < 8:
                raise ValueError(f"motion.{name} must be ≥ 8, got {getattr(self, name)}")
        for name in ("hs_alpha", "omt_alpha", "omt_eps", "omt_tol"):
            if not getattr(self, name) > 0:
                raise ValueError(f"motion.{name} must be positive, got {getattr(self, name)}")
        for name in ("hs_iter", "omt_iter", "omt_dilate", "template_radius"):
            if getattr(self, name) < 0:
                raise ValueError(f"motion.{name} must be ≥ 0, got {getattr(self, name)}")
        if self.omt_solver not in ("dual", "primal"):
            raise ValueError(f"motion.omt_solver must be dual|primal, got {self.omt_solver!r}")
        if self.camera_estimate not in ("mean", "median"):
            raise ValueError(
                f"motion.camera_estimate must be mean|median, got {self.camera_estimate!r}"
            )
        if self.camera_model not in ("hs", "features", "homography"):
            raise ValueError(
                f"motion.camera_model must be hs|features|homography, got {self.camera_model!r}"
            )
        if not self.registration_slack >= 0.0:
            raise ValueError(
                f"motion.registration_slack must be ≥ 0, got {self.registration_slack}")
        if not self.residual_gate >= 0.0:
            raise ValueError(f"motion.residual_gate must be ≥ 0, got {self.residual_gate}")
        if self.compensation not in ("mass", "frame"):
            raise ValueError(
                f"motion.compensation must be mass|frame, got {self.compensation!r}"
            )
        if not 0.0 < self.robust_max <= 1.0:
            raise ValueError(f"motion.robust_max must be in (0, 1], got {self.robust_max}")
        if self.memory < 1 or self.motion_dilate < 0:
            raise ValueError("motion.memory must be ≥ 1 and motion.motion_dilate ≥ 0")
        if not 0.0 <= self.motion_density <= 1.0:
            raise ValueError(f"motion.motion_density must be in [0, 1], got {self.motion_density}")
        if not 0.0 <= self.region_fraction <= 1.0:
            raise ValueError(
                f"motion.region_fraction must be in [0, 1], got {self.region_fraction}"
            )
