"""Method ``ir`` (spec §5): Otsu hot objects → LK motion rule → opening → blobs → tracking → alarm.

Per frame:

1. thermal intensity A (:func:`thermal_of_frame`): from ``Frame.ir`` when present (8-bit, counts,
   °C — normalised per ``config.ir``), else from ``Frame.image`` (grey RGB → one channel;
   colour-mapped RGB → palette inversion);
2. hot objects: Otsu T, α, β (44)–(50), with the optional °C floor;
3. dense Lucas–Kanade flow (8)–(9) between the previous and the current β (``flow_input="hot"``)
   or A (``"image"``);
4. the motion rule (51)–(54) on the hot pixels (``literal``/``circular``, per ``frame``/``blob``;
   or the blob decision ``decision="blob"``, see :mod:`firesight.ir.motion_rule`);
5. :class:`~firesight.detect.pipeline.MaskTracker`: opening (25), blobs, tracking, alarm.

The first frame of a source (and the first after a size change) has no previous frame, so no
flow: its motion mask is empty (the rule needs flow — nothing is invented). ``motion=False`` gives
the Otsu-only baseline (α → opening → blobs), used by :mod:`firesight.ir.evaluate`.

Stages: ``hot`` (α), ``flow_valid`` (hot pixels with a valid flow), ``motion`` (pixels passing
(54)), ``opening``. Results are in the thermal image plane: when the thermal frame's size differs
from ``Frame.image`` (a paired visible+IR source), the result's frame is the thermal frame shown
as a grey RGB image, with the same index, time and name. Per-detection features: ``ir_speed``
(mean LK speed, px/frame), ``ir_flow_valid`` (fraction of the blob with a valid flow),
``ir_dir_var`` and ``ir_speed_var`` (the statistics (51), (53) over the detection's valid-flow
pixels, circular variant) and, for °C input, ``temp_max_c``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..detect.pipeline import Detector, MaskTracker, Stopwatch
from ..flow.lucas_kanade import Flow, lucas_kanade_dense
from ..ir.config import IRConfig
from ..types import Blob, Frame, FrameResult
from .hot import HotObjects, hot_objects
from .motion_rule import MotionResult, incoherent_blobs, motion_rule
from .thermal import ThermalImage, gray_to_rgb, to_intensity

__all__ = ["IRDetector", "IRStages", "IRCore", "thermal_of_frame", "thermal_frame"]


def thermal_of_frame(frame: Frame, cfg: IRConfig) -> ThermalImage:
    """The normalised thermal image of a frame (see the module docstring, step 1)."""
    if frame.ir is not None:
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

    def __init__(self, config: Config | None = None, motion: bool = True):
        self.config = config or Config()
        self.core = IRCore(self.config.ir, motion)
        self.tail = MaskTracker(self.config, "fire")
        if not motion:
            self.name = "ir-otsu"

    def reset(self) -> None:
        self.core.reset()
        self.tail.reset()

    def process(self, frame: Frame) -> FrameResult:
        sw = Stopwatch()
        st = self.core(frame, sw)
        out_frame = thermal_frame(frame, st.thermal.intensity)
        stages = {"hot": st.hot.alpha, "motion": st.fire}
        if st.flow is not None:
            stages["flow_valid"] = st.hot.alpha & st.flow.valid
        return self.tail(out_frame, st.fire, sw, stages, blob_features=_features(st))


def _features(st: IRStages):
    def features(_blob: Blob, region: np.ndarray) -> dict[str, float]:
        out: dict[str, float] = {}
        if st.flow is not None:
            valid = st.flow.valid[region]
            out["ir_flow_valid"] = float(valid.mean())
            fu = st.flow.u[region][valid].astype(np.float64)
            fv = st.flow.v[region][valid].astype(np.float64)
            sp = np.hypot(fu, fv)
            out["ir_speed"] = float(sp.mean()) if sp.size else 0.0
            if sp.size >= 2:  # (51), (53) over the detection, circular variant
                d = np.arctan2(fv, fu)
                a = np.arctan2(np.sin(d).sum(), np.cos(d).sum())
                dev = np.pi - np.mod(np.pi - (d - a), 2 * np.pi)
                out["ir_dir_var"] = float((dev * dev).sum() / (sp.size - 1))
                out["ir_speed_var"] = float(sp.var(ddof=1))
        if st.thermal.temperature_c is not None:
            out["temp_max_c"] = float(st.thermal.temperature_c[region].max())
        return out

    return features
