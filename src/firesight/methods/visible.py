"""The two-layer visible detector (spec §2–§4): flame colour ∧ fire motion.

Per frame::

    P_FC  colour rule (config.colour.rule, default lab-thesis (11)–(12))         stage "colour"
    HS    Horn–Schunck (5)–(7) on a coarse pyramid level, warm-started → f_α      stage "flow_hs"
    I     generalised mass (18)–(19) on the OMT level                            stage "mass"
    OMT   (17) by warm-started PCG (dual form) on the crop around the dilated
          colour mask                                                            stage "flow_omt"
    P_FM  motion rule (24) (+ essential pixels (20)), upsampled                   stage "motion"
    P_FC ∧ P_FM → opening (25) → blobs → tracking → alarm (MaskTracker)

``FrameResult.stages`` holds ``"colour"``, ``"motion"``, ``"candidate"`` and ``"opening"``;
``timings`` the seconds of every stage above plus ``opening``, ``blobs``, ``tracking``. Each
detection carries ``f1``, ``f2`` (21)–(23) and ``delta_f`` (the mean Δf over the blob's essential
pixels, radians) in ``features``.

Defined behaviours:

- **First frame of a source** (no previous frame, or after :meth:`reset`): there is no motion
  evidence, so the motion mask is empty and the frame has no detections.
- **Frame size change** within a source: :class:`~firesight.errors.InputError` naming the frame
  (call :meth:`reset` between sources).
- **Constant images / zero mass**: the flows are exactly 0, there are no essential pixels, the
  motion mask is empty — never NaN.

Two methods share this class: ``visible`` (the thesis's colour rule (11)–(12) and motion rule
(24), ``decision = "thesis"``, per-pixel AND) and ``visible-plus`` (:data:`PLUS_COLOUR_RULE`
Chen et al.'s colour rule instead of the thesis's, and :data:`PLUS`: camera-motion compensation
before the OMT flow (a homography from tracked corners, the previous full-resolution frame warped
by it), a residual-speed rule gated by the fit's registration error, spatio-temporal support and
the region decision; see ``docs/notes/motion.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..color.rules import get_rule
from ..config import Config
from ..config.presets import apply_preset
from ..errors import InputError
from ..flow.camera_motion import CameraFit, affine_map, fit_affine_features, fit_homography_features
from ..flow.horn_schunck import horn_schunck_level
from ..flow.motion_rule import (
    MotionRuleResult,
    camera_flow,
    camera_orientation,
    compensate_frame,
    compensate_map,
    fit_affine_flow,
    map_view,
    motion_rule,
    motion_rule_gated,
    pyramid_level,
    registration_slack,
)
from ..flow.omt import flame_mass, omt_flow, omt_flow_dual
from ..flow.omt_features import source_matching, transport_energy
from ..pipeline.detector import Detector, MaskTracker, Stopwatch
from ..types import Blob, Frame, FrameResult

__all__ = ["VisibleDetector", "visible", "visible_plus", "visible_plus_lab", "plus_config"]


def plus_config(config: Config | None = None, preset: str = "visible-plus") -> Config:
    """``config`` with the ``visible-plus`` preset (``config/presets/visible-plus.toml``: Chen's
    colour rule and the camera-compensated motion layer) layered under the user's values —
    every key the user set, also to its default value, is kept
    (:func:`~firesight.config.presets.apply_preset`)."""
    return apply_preset(config or Config(), preset)


@dataclass
class _MotionState:
    """What the two-layer detector keeps between frames of one source."""

    shape: tuple[int, int] | None = None
    gray: np.ndarray | None = None  # previous HS-level grey image
    hs: tuple[np.ndarray, np.ndarray] | None = None  # previous HS flow (warm start)
    mass: np.ndarray | None = None  # previous OMT-level mass (18)–(19)
    omt: tuple[np.ndarray, np.ndarray] | None = None  # previous OMT flow (primal warm start)
    mu: np.ndarray | None = None  # previous OMT potential (dual warm start)
    memory: list[np.ndarray] = field(default_factory=list)  # motion support history
    gray_full: np.ndarray | None = None  # previous full-resolution grey (corner tracking)
    img: np.ndarray | None = None  # previous full-resolution frame (compensation "frame")


@dataclass(frozen=True, eq=False)
class _OMTLevel:
    """One frame's OMT-level arrays: flow (U, V), mean mass, motion rule outputs."""

    u: np.ndarray
    v: np.ndarray
    mbar: np.ndarray
    motion: np.ndarray
    delta: np.ndarray
    essential: np.ndarray
    iterations: int
    residual: float


class VisibleDetector(Detector):
    """Colour rule ∧ motion rule → opening → blobs → tracking → alarm (spec §4)."""

    name = "visible"
    needs_motion = True

    def __init__(self, config: Config | None = None, name: str = "visible"):
        self.config = config or Config()
        self.name = name
        self.rule = get_rule(self.config.colour.rule)
        self.tail = MaskTracker(self.config, "fire")
        self.reset()

    def reset(self) -> None:
        self.tail.reset()
        self._state = _MotionState()
        self._track_cache: dict = {}  # working-size grey of gray_full (fit_*_features)
        self.last_camera_fit: CameraFit | None = None
        #: Diagnostics of the last frame (camera flow, f_α, CG iterations and residual).
        self.last: dict[str, float] = {}

    # -- per-frame stages ------------------------------------------------------------------

    def _levels(self, shape: tuple[int, int]) -> tuple[int, int]:
        m = self.config.motion
        return pyramid_level(shape, m.hs.max_side), pyramid_level(shape, m.omt.max_side)

    def _pyramid(self, image: np.ndarray, top: int) -> list[np.ndarray]:
        levels = [image]
        for _ in range(top):
            levels.append(cv2.pyrDown(levels[-1]))
        return levels

    def _check_size(self, frame: Frame) -> None:
        prev = self._state.shape
        if prev is not None and frame.shape != prev:
            raise InputError(
                f"frame {frame.name!r}",
                f"size {frame.shape[1]}×{frame.shape[0]} differs from the previous frame's "
                f"{prev[1]}×{prev[0]} (reset() between sources)",
            )

    def process(self, frame: Frame) -> FrameResult:
        sw = Stopwatch()
        m = self.config.motion
        st = self._state
        img = frame.image
        shape = frame.shape
        self._check_size(frame)
        colour = self.rule(img)
        sw.lap("colour")

        l_hs, l_omt = self._levels(shape)
        pyr = self._pyramid(img, max(l_hs, l_omt))
        first = st.gray is None
        cam, f_alpha, cam_map = self._camera_stage(pyr[l_hs], l_hs, img, first)
        sw.lap("flow_hs")

        mass = flame_mass(pyr[l_omt], m.mass.hc, m.mass.a, m.mass.b)
        sw.lap("mass")

        s = 2 ** l_omt
        lev = self._omt_stage(colour, mass, cam, f_alpha, cam_map, l_omt, first, sw)
        if m.decision == "compensated" and m.camera.compensation == "frame":
            st.img = img
        self.last = {"camera_u": cam[0], "camera_v": cam[1], "f_alpha": f_alpha,
                     "omt_iterations": float(lev.iterations), "omt_residual": lev.residual,
                     "hs_level": float(l_hs), "omt_level": float(l_omt)}

        motion_l = self._postprocess_motion(lev.motion, s)
        motion = cv2.resize(motion_l.view(np.uint8), (shape[1], shape[0]),
                            interpolation=cv2.INTER_NEAREST).view(bool)
        candidate = colour & motion
        if m.support.region_fraction > 0:
            candidate = self._region_decision(colour, candidate, m.support.region_fraction)
        st.shape = shape
        sw.lap("motion")

        feats = _BlobFeatures(lev.u * s, lev.v * s, lev.mbar, lev.delta, lev.essential, s,
                              m.rule.c, m.rule.template_radius)
        stages = {"colour": colour, "motion": motion, "candidate": candidate}
        return self.tail(frame, candidate, sw, stages, blob_features=feats)

    def _camera_stage(self, level_img: np.ndarray, l_hs: int, img: np.ndarray, first: bool
                      ) -> tuple[tuple[float, float], float, np.ndarray | None]:
        """Horn–Schunck (5)–(7) on the HS level (warm-started) → the camera flow vector, its
        orientation f_α and, for ``decision = "compensated"``, the camera map."""
        m = self.config.motion
        st = self._state
        gray = cv2.cvtColor(level_img, cv2.COLOR_RGB2GRAY).astype(np.float32) * np.float32(
            1 / 255
        )
        if first:
            hs_u = hs_v = np.zeros_like(gray)
        else:
            warm = st.hs
            hs_u, hs_v = horn_schunck_level(
                st.gray, gray, m.hs.alpha, m.hs.iter,
                None if warm is None else warm[0], None if warm is None else warm[1],
            )
        s_hs = np.float32(2.0 ** l_hs)
        cam = camera_flow(hs_u * s_hs, hs_v * s_hs, m.camera.estimate)
        f_alpha = camera_orientation(hs_u, hs_v, m.rule.camera_mean)
        st.gray, st.hs = gray, (hs_u, hs_v)
        cam_map = None
        if m.decision == "compensated":
            cam_map = self._camera_map(hs_u * s_hs, hs_v * s_hs, float(s_hs), img, first)
        return cam, f_alpha, cam_map

    def _omt_stage(self, colour: np.ndarray, mass: np.ndarray, cam: tuple[float, float],
                   f_alpha: float, cam_map: np.ndarray | None, l_omt: int, first: bool,
                   sw: Stopwatch) -> _OMTLevel:
        """OMT flow (17) between the previous (camera-compensated) and the current mass on
        the crop around the dilated colour mask (stage ``flow_omt``), and the motion rule (20),
        (24) on it (charged to stage ``motion``)."""
        m = self.config.motion
        st = self._state
        hl, wl = mass.shape
        s = 2 ** l_omt
        U = np.zeros((hl, wl), np.float32)
        V = np.zeros((hl, wl), np.float32)
        motion_l = np.zeros((hl, wl), bool)
        delta_l = np.zeros((hl, wl), np.float32)
        ess_l = np.zeros((hl, wl), bool)
        mu_l = np.zeros((hl, wl), np.float32)
        mbar = mass
        region_l, colour_l = self._omt_region(colour, (hl, wl), s)
        iters, resid = 0, 0.0
        if not first and region_l.any():
            ys, xs = np.nonzero(region_l)
            y0, y1 = max(int(ys.min()) - 2, 0), min(int(ys.max()) + 3, hl)
            x0, x1 = max(int(xs.min()) - 2, 0), min(int(xs.max()) + 3, wl)
            if y1 - y0 >= 3 and x1 - x0 >= 3:
                crop = (slice(y0, y1), slice(x0, x1))
                prev_mass = st.mass
                view = None
                if cam_map is not None:
                    # Pixels whose scene point the previous frame saw (8 px from its edge).
                    view = map_view((hl, wl), cam_map, float(s), 8.0 / s)
                    prev_mass = compensate_map(prev_mass, cam_map, float(s))
                    if m.camera.compensation == "frame" and st.img is not None:
                        prev_mass[crop] = self._frame_mass(cam_map, l_omt, crop)
                        # Ground the previous frame did not see: no mass change.
                        prev_mass[~view] = mass[~view]
                m0, m1 = prev_mass[crop], mass[crop]
                fit = self.last_camera_fit
                if (m.camera.registration_slack > 0 and cam_map is not None and fit is not None
                        and np.isfinite(fit.residual)):
                    m0 = registration_slack(m0, m1, m.camera.registration_slack * fit.residual / s)
                reg = region_l[crop] if m.omt.dilate > 0 else None
                if m.omt.solver == "dual":
                    warm_mu = None if st.mu is None else st.mu[crop]
                    res = omt_flow_dual(m0, m1, m.omt.alpha, m.omt.eps, m.omt.iter, m.omt.tol,
                                        warm_mu, reg)
                    mu_l[crop] = res.potential
                else:
                    prev_u, prev_v = st.omt if st.omt is not None else (None, None)
                    warm_u = None if prev_u is None else prev_u[crop]
                    warm_v = None if prev_v is None else prev_v[crop]
                    res = omt_flow(m0, m1, m.omt.alpha, m.omt.eps, m.omt.iter, m.omt.tol,
                                   warm_u, warm_v, reg)
                iters, resid = res.iterations, res.residual
                U[crop], V[crop] = res.u, res.v
                mbar = 0.5 * (prev_mass + mass)
                sw.lap("flow_omt")
                rr = self._rule(res.u * s, res.v * s, cam, f_alpha, colour_l[crop])
                motion_l[crop], delta_l[crop], ess_l[crop] = rr.mask, rr.delta_f, rr.essential
                if view is not None:
                    # Ground that just came into view has no motion evidence.
                    motion_l &= view
        else:
            sw.lap("flow_omt")
        st.mass, st.omt, st.mu = mass, (U, V), mu_l
        return _OMTLevel(U, V, mbar, motion_l, delta_l, ess_l, iters, float(resid))

    def _camera_map(self, u: np.ndarray, v: np.ndarray, scale: float,
                    img: np.ndarray, first: bool) -> np.ndarray | None:
        """The camera model of ``decision = "compensated"`` (``camera_model``) as a 3×3 map
        current → previous full-resolution pixel; None on the first frame of a source."""
        model = self.config.motion.camera.model
        prev = self._state.gray_full
        if model != "hs":
            gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
            self._state.gray_full = gray
        self.last_camera_fit = None
        if first:
            return None
        if model != "hs" and prev is not None:
            fitter = fit_homography_features if model == "homography" else fit_affine_features
            fit = fitter(prev, gray, cache=self._track_cache)
            self.last_camera_fit = fit
            if fit.map is not None:
                return fit.map
        return affine_map(fit_affine_flow(u, v, scale))

    def _frame_mass(self, cam_map: np.ndarray, level: int,
                    crop: tuple[slice, slice]) -> np.ndarray:
        """``compensation = "frame"``: the mass (18)–(19), on the OMT level's ``crop``, of the
        previous full-resolution frame warped by the camera model and reduced by the same
        pyramid as the current frame (:func:`~firesight.flow.motion_rule.compensate_frame`)."""
        m = self.config.motion
        assert self._state.img is not None
        level_img = compensate_frame(self._state.img, cam_map, level, crop)
        return flame_mass(level_img, m.mass.hc, m.mass.a, m.mass.b)

    def _omt_region(
        self, colour: np.ndarray, shape_l: tuple[int, int], s: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(domain, Ω)`` at the OMT level: the colour mask dilated by ``omt_dilate``
        full-resolution px (the OMT unknowns) and the colour mask itself (Ω of (20))."""
        m = self.config.motion
        hl, wl = shape_l
        small = cv2.resize(colour.view(np.uint8), (wl, hl), interpolation=cv2.INTER_AREA) > 0
        if m.omt.dilate == 0:
            return np.ones(shape_l, bool), small
        return _dilate(small, m.omt.dilate, s), small

    def _postprocess_motion(self, motion_l: np.ndarray, s: int) -> np.ndarray:
        """``visible-plus``: spatio-temporal support of the motion evidence.

        With ``motion_density`` > 0: the fraction of fire-moving pixels in a window of radius
        ``motion_dilate`` px, averaged over the last ``memory`` frames, must reach
        ``motion_density``. Otherwise: OR over the last ``memory`` frames, then dilation by
        ``motion_dilate`` px.
        """
        m = self.config.motion
        if m.support.density > 0:
            r = max(1, int(np.ceil(max(m.support.dilate, 1) / s)))
            dens = cv2.boxFilter(motion_l.astype(np.float32), -1, (2 * r + 1, 2 * r + 1),
                                 borderType=cv2.BORDER_CONSTANT)
            self._state.memory.append(dens)
            del self._state.memory[:-m.support.memory]
            if any(x.shape != dens.shape for x in self._state.memory):
                self._state.memory = [dens]
            return (sum(self._state.memory) / len(self._state.memory)) >= m.support.density
        if m.support.memory > 1:
            self._state.memory.append(motion_l)
            del self._state.memory[:-m.support.memory]
            if all(x.shape == motion_l.shape for x in self._state.memory):
                motion_l = np.logical_or.reduce(self._state.memory)
        if m.support.dilate > 0:
            motion_l = _dilate(motion_l, m.support.dilate, s)
        return motion_l

    def _rule(self, u, v, cam, f_alpha, region) -> MotionRuleResult:
        m = self.config.motion
        if m.decision == "compensated":
            # The camera's motion is removed from the previous frame: only residual motion.
            speed = m.rule.min_speed
            fit = self.last_camera_fit
            if m.camera.residual_gate > 0 and fit is not None and np.isfinite(fit.residual):
                speed = max(speed, m.camera.residual_gate * fit.residual)
            return motion_rule_gated(u, v, (0.0, 0.0), m.rule.f_bar, m.rule.c, speed, region,
                                     f_alpha, m.rule.robust_max)
        if m.decision == "gated":
            return motion_rule_gated(u, v, cam, m.rule.f_bar, m.rule.c, m.rule.min_speed, region,
                                     f_alpha, m.rule.robust_max)
        return motion_rule(u, v, f_alpha, m.rule.f_bar, m.rule.c, region, m.rule.robust_max)

    def _region_decision(self, colour: np.ndarray, candidate: np.ndarray, fraction: float):
        """Keep each colour component whole iff ≥ ``fraction`` of it is fire-moving.

        The components (8-connected) are labelled without statistics (``cv2.
        connectedComponentsWithStats`` took ≈ 2 ms on a 752 × 582 frame, the labels alone
        ≈ 0.4 ms); the areas and the kept pixels come from the colour pixels only (the mask is
        sparse). The result depends only on which pixels form a component, not on how they
        are numbered: the same mask as the ``connectedComponentsWithStats`` form
        (``_region_decision_reference`` in tests/methods/test_visible.py)."""
        if not candidate.any():
            # no fire-moving pixel: no component is kept (the result of the labelling below,
            # without labelling the whole colour mask — most frames of a search)
            return np.zeros_like(colour)
        n, labels = cv2.connectedComponents(colour.view(np.uint8), connectivity=8,
                                            ltype=cv2.CV_32S)
        if n <= 1:
            return candidate
        idx = np.flatnonzero(colour)
        ids = labels.ravel()[idx]
        area = np.bincount(ids, minlength=n)
        moving = np.bincount(labels[candidate], minlength=n)
        keep = (moving >= fraction * area) & (moving > 0)
        keep[0] = False
        out = np.zeros_like(colour)
        out.ravel()[idx[keep[ids]]] = True
        return out


def _dilate(mask: np.ndarray, px: int, s: int) -> np.ndarray:
    """Dilate a level mask by ``px`` full-resolution pixels (≥ 1 level pixel)."""
    r = max(1, int(np.ceil(px / s)))
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return cv2.dilate(mask.view(np.uint8), k).view(bool)


class _BlobFeatures:
    """Per-blob f1 (21), f2 (23) and mean Δf, from the OMT-level arrays of one frame."""

    def __init__(self, u, v, mass, delta, essential, scale, c, radius):
        self.u, self.v, self.mass, self.delta, self.ess = u, v, mass, delta, essential
        self.scale, self.c, self.radius = scale, c, radius

    def __call__(self, blob: Blob, region: np.ndarray) -> dict[str, float]:
        x, y, _bw, _bh = blob.bbox
        ys, xs = np.nonzero(region)  # region: the blob's mask inside its bbox
        sc = self.scale
        h, w = self.u.shape
        ly = np.minimum((ys + y) // sc, h - 1)
        lx = np.minimum((xs + x) // sc, w - 1)
        # The blob's box at the OMT level, padded by the template radius for f2.
        r = max(1, self.radius)
        y0, x0 = max(int(ly.min()) - r, 0), max(int(lx.min()) - r, 0)
        y1, x1 = min(int(ly.max()) + r + 1, h), min(int(lx.max()) + r + 1, w)
        box = (slice(y0, y1), slice(x0, x1))
        rl = np.zeros((y1 - y0, x1 - x0), bool)
        rl[ly - y0, lx - x0] = True
        u, v = self.u[box], self.v[box]
        ess = rl & self.ess[box]
        return {
            "f1": transport_energy(u, v, self.mass[box], rl, self.c),
            "f2": source_matching(u, v, rl, r),
            "delta_f": float(self.delta[box][ess].mean()) if ess.any() else 0.0,
        }


def visible(config: Config | None = None) -> VisibleDetector:
    """Factory of method ``visible`` — the thesis's two-layer detector."""
    return VisibleDetector(config, "visible")


def visible_plus(config: Config | None = None) -> VisibleDetector:
    """Factory of method ``visible-plus`` — Chen's colour rule and the camera-compensated motion
    rule (preset ``visible-plus``)."""
    return VisibleDetector(plus_config(config), "visible-plus")


def visible_plus_lab(config: Config | None = None) -> VisibleDetector:
    """Factory of method ``visible-plus-lab`` — the configured colour rule (default: the
    thesis's Lab rule) with the camera-compensated motion rule (preset ``visible-plus-lab``)."""
    return VisibleDetector(plus_config(config, "visible-plus-lab"), "visible-plus-lab")
