"""Method ``ir`` (spec §5): Otsu hot objects → LK motion rule → opening → blobs → tracking → alarm.

Per frame:

1. thermal intensity A (:func:`thermal_of_frame`): from ``Frame.ir`` when present (8-bit, counts,
   °C — normalised per ``config.ir``), else from ``Frame.image`` (grey RGB → one channel;
   colour-mapped RGB → palette inversion; uint16 counts → °C first when ``ir.counts_to_kelvin``
   is set, :func:`firesight.ir.context.counts_to_celsius`);
2. hot objects: Otsu T, α, β (44)–(50), with the optional °C floor;
3. dense Lucas–Kanade flow (8)–(9) between the previous and the current β (``flow_input="hot"``)
   or A (``"image"``);
4. the motion rule (51)–(54) on the hot pixels (``literal``/``circular``, per ``frame``/``blob``;
   or the blob decision ``decision="blob"``, see :mod:`firesight.ir.motion_rule`);
5. :class:`~firesight.pipeline.detector.MaskTracker`: opening (25), blobs, tracking, alarm.

The first frame of a source (and the first after a size change) has no previous frame, so no
flow: its motion mask is empty (the rule needs flow — nothing is invented). ``motion=False`` gives
the Otsu-only baseline (α → opening → blobs), used by :mod:`firesight.ir.evaluate`.

Stages: ``hot`` (α), ``flow_valid`` (hot pixels with a valid flow), ``motion`` (pixels passing
(54)), ``opening``; ``overlay`` when ``ir.overlay = "on"`` (static on-screen overlay pixels,
:mod:`firesight.ir.overlay`, removed from the mask before the opening; off by default, so the
thesis method is unchanged). Results are in the thermal image plane: when the thermal frame's
size differs from ``Frame.image`` (a paired visible+IR source), the result's frame is the
thermal frame shown as a grey RGB image, with the same index, time and name. Per-detection
features: ``ir_speed`` (mean LK speed, px/frame), ``ir_flow_valid`` (fraction of the blob with a
valid flow), ``ir_dir_var`` and ``ir_speed_var`` (the statistics (51), (53) over the detection's
valid-flow pixels, circular variant) and, for °C input, ``temp_max_c``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..config.ir import IRConfig
from ..flow.lucas_kanade import Flow, lucas_kanade_dense
from ..ir.hot import HotObjects, hot_objects
from ..ir.motion_rule import MotionResult, incoherent_blobs, motion_rule
from ..ir.overlay import StaticOverlay, overlay_enabled
from ..ir.thermal import ThermalImage, gray_to_rgb, to_intensity
from ..pipeline.blobs import blob_labels
from ..pipeline.detector import Detector, MaskTracker, Stopwatch
from ..types import Blob, Frame, FrameResult

__all__ = ["IRDetector", "IROtsuDetector", "blob_max",
           "IRStages", "IRCore", "thermal_of_frame", "thermal_frame",
           "with_features"]


def thermal_of_frame(frame: Frame, cfg: IRConfig) -> ThermalImage:
    """The normalised thermal image of a frame (see the module docstring, step 1)."""
    if frame.ir is not None:
        if cfg.counts_to_kelvin and np.issubdtype(frame.ir.dtype, np.integer) \
                and frame.ir.dtype != np.uint8:  # linear radiometric counts → °C
            from ..ir.context import counts_to_celsius

            ir = counts_to_celsius(frame.ir, *cfg.counts_to_kelvin)
            return to_intensity(ir, cfg.celsius_range, palette=cfg.palette,
                                name=f"frame {frame.name!r} ir")
        return to_intensity(frame.ir, cfg.celsius_range, cfg.counts_range, cfg.palette,
                            name=f"frame {frame.name!r} ir")
    return to_intensity(frame.image, palette=cfg.palette, name=f"frame {frame.name!r}")


def thermal_frame(frame: Frame, intensity: np.ndarray, always: bool = False) -> Frame:
    """``frame`` itself when its image is in the thermal plane (same size; unless ``always``),
    else an IR-plane copy showing ``intensity`` as grey RGB."""
    if frame.shape == intensity.shape and not always:
        return frame
    return Frame(gray_to_rgb(intensity), frame.index, frame.t, frame.name, frame.source,
                 ir=frame.ir, pose=frame.pose)


@dataclass(frozen=True, eq=False)
class IRStages:
    """Everything the IR half computes for one frame (the fusion detector reuses it)."""

    thermal: ThermalImage
    hot: HotObjects
    flow: Flow | None
    motion: MotionResult | None
    fire: np.ndarray


class IRCore:
    """Steps 1–4 of the module docstring, stateful (keeps the previous frame for LK)."""

    def __init__(self, cfg: IRConfig, motion: bool = True):
        self.cfg = cfg
        self.motion = motion
        self._prev: np.ndarray | None = None

    def reset(self) -> None:
        self._prev = None

    def __call__(self, frame: Frame, sw: Stopwatch) -> IRStages:
        cfg = self.cfg
        th = thermal_of_frame(frame, cfg)
        sw.lap("thermal")
        hot = hot_objects(th.intensity, cfg.otsu_levels, th.temperature_c, cfg.min_temperature_c,
                          cfg.otsu_passes)
        sw.lap("otsu")
        if not self.motion:
            return IRStages(th, hot, None, None, hot.alpha)
        cur = hot.beta if cfg.flow_input == "hot" else th.intensity
        prev, self._prev = self._prev, cur
        if prev is None or prev.shape != cur.shape:
            return IRStages(th, hot, None, None, np.zeros_like(hot.alpha))
        flow = lucas_kanade_dense(prev, cur, cfg.lk_window, cfg.lk_weighting,  # type: ignore[arg-type]
                                  cfg.lk_min_eigenvalue, cfg.lk_levels, cfg.lk_iterations,
                                  mask=hot.alpha)
        sw.lap("flow")
        if cfg.decision == "blob":
            fire, res = incoherent_blobs(hot.alpha, flow, cfg.blob_min_dir_var,
                                         cfg.blob_min_speed, cfg.blob_min_pixels)
        else:
            res = motion_rule(hot.alpha, flow, cfg.rule, cfg.scope)
            fire = res.fire
        sw.lap("motion")
        return IRStages(th, hot, flow, res, fire)


class IRDetector(Detector):
    """Method ``ir`` (module docstring); ``motion=False`` = Otsu-only baseline."""

    name = "ir"
    modality = "thermal"

    def __init__(self, config: Config | None = None, motion: bool = True):
        self.config = config or Config()
        self.core = IRCore(self.config.ir, motion)
        self.tail = MaskTracker(self.config, "fire")
        self.needs_motion = motion
        if not motion:
            self.name = "ir-otsu"
        # static on-screen overlay (ir.overlay; off by default for the thesis methods)
        self.overlay = (StaticOverlay() if overlay_enabled(self.config.ir.overlay, self.name)
                        else None)

    def reset(self) -> None:
        self.core.reset()
        self.tail.reset()
        if self.overlay is not None:
            self.overlay.reset()

    def process(self, frame: Frame) -> FrameResult:
        sw = Stopwatch()
        st = self.core(frame, sw)
        out_frame = thermal_frame(frame, st.thermal.intensity)
        stages = {"hot": st.hot.alpha, "motion": st.fire}
        if st.flow is not None:
            stages["flow_valid"] = st.hot.alpha & st.flow.valid
        fire = st.fire
        if self.overlay is not None:
            over = self.overlay.update(st.thermal.intensity)
            stages["overlay"] = over
            fire = fire & ~over
        res = self.tail(out_frame, fire, sw, stages)
        if res.detections:
            res = with_features(res, st, self.config.blobs.connectivity)
        return res


def IROtsuDetector(config: Config | None = None) -> IRDetector:  # noqa: N802 - a factory
    """Method ``ir-otsu``: hot objects (44)–(50) → opening → blobs → tracking, no motion rule.

    The thesis's first IR stage on its own; the baseline the LK rule (51)–(54) is measured
    against, and the IR method that works on single still images.
    """
    return IRDetector(config, motion=False)


def blob_max(values: np.ndarray, blob: Blob, region: np.ndarray) -> float:
    """The largest of ``values`` over a blob's pixels (``region``: its mask within its bbox)."""
    x, y, w, h = blob.bbox
    return float(values[y:y + h, x:x + w][region].max())


def with_features(res: FrameResult, st: IRStages, connectivity: int = 8) -> FrameResult:
    """``res`` with per-detection IR features (module docstring), computed for all detections at
    once with ``np.bincount`` over the final mask's component labels."""
    n, labels, stats, _ = blob_labels(res.mask, connectivity)
    key = {(int(x), int(y), int(w), int(h), int(a)): k
           for k, (x, y, w, h, a) in enumerate(stats) if k > 0}
    feats: dict[str, np.ndarray] = {}
    if st.flow is not None:
        inside = labels > 0
        lab = labels[inside]
        area = np.bincount(lab, minlength=n).astype(np.float64)
        ok = st.flow.valid[inside]
        g = lab[ok]
        fu = st.flow.u[inside][ok].astype(np.float64)
        fv = st.flow.v[inside][ok].astype(np.float64)
        sp = np.hypot(fu, fv)
        k = np.bincount(g, minlength=n).astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            feats["ir_flow_valid"] = k / area
            c = np.bincount(g, sp, n) / k
            feats["ir_speed"] = np.where(k > 0, c, 0.0)
            d = np.arctan2(fv, fu)
            a = np.arctan2(np.bincount(g, np.sin(d), n), np.bincount(g, np.cos(d), n))
            dev = np.pi - np.mod(np.pi - (d - a[g]), 2 * np.pi)
            feats["ir_dir_var"] = np.bincount(g, dev * dev, n) / (k - 1)  # (51), circular
            feats["ir_speed_var"] = np.bincount(g, (sp - c[g]) ** 2, n) / (k - 1)  # (53)
        for name in ("ir_dir_var", "ir_speed_var"):
            feats[name] = np.where(k >= 2, feats[name], np.nan)
    if st.thermal.temperature_c is not None:
        from scipy import ndimage

        tmax = np.full(n, np.nan)
        tmax[1:] = ndimage.maximum(st.thermal.temperature_c, labels, np.arange(1, n))
        feats["temp_max_c"] = tmax
    dets = []
    for det in res.detections:
        k = key.get((*det.bbox, det.area))
        if k is None:
            dets.append(det)
            continue
        extra = {name: float(v[k]) for name, v in feats.items() if np.isfinite(v[k])}
        dets.append(dataclasses.replace(det, features={**det.features, **extra}))
    return dataclasses.replace(res, detections=tuple(dets))
