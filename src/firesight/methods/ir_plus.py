"""Method ``ir-plus``: hot spots → (optional temporal gates) → blobs → tracking → alarm.

Not in the thesis: a new named IR method, measured against ``ir`` and ``ir-otsu`` in
``docs/notes/infrared.md``. The thesis method ``ir`` (:mod:`firesight.methods.ir`) is unchanged.

Per frame:

1. thermal intensity A (:func:`~firesight.methods.ir.thermal_of_frame`, same normalisation as
   ``ir``; the optional °C floor ``ir.min_temperature_c`` applies to the spots too);
2. hot spots (:func:`firesight.ir.spots.hot_spots`): a spot's core is ≥ ``ir.spots.prominence``
   grey levels hotter than every pixel on a ring around it (radii ``ir.spots.radii``), its extent
   the connected region scoring ≥ ``ir.spots.extent`` of that; each spot is kept or dropped
   whole; then each spot grows into the region around it that is itself clearly hot
   (``ir.spots.grow = "relative"``, default; :func:`firesight.ir.spots.grow_spots`): the
   connected region hotter than the local background by ``ir.spots.grow_fraction`` of the spot's
   own contrast and by ``ir.spots.grow_spread`` times the background's spread, taken when it
   covers at most ``ir.spots.grow_max`` of the frame and the spot is its summit
   (``ir.spots.grow_summit``) — a large fire front is a hot ridge, not a spot, and only its
   hottest cores pass the ring test. ``"off"``: the spot's own hysteresis extent (the default
   before); ``"hot"``: the whole Otsu hot object α (44)–(50) the spot lies in, when that object
   covers at most ``ir.spots.grow_max`` of the frame;
3. optional temporal gates, both off by default (measured, ``docs/notes/infrared.md``): flicker —
   a spot's mean temporal standard deviation of A over the last ``ir.spots.history`` frames must
   be ≥ ``ir.spots.min_flicker`` grey levels; motion — ``ir.spots.motion = "incoherent"`` also
   requires the LK blob decision of ``ir`` (:func:`~firesight.ir.motion_rule.incoherent_blobs`,
   flow (8)–(9) of A on the spot pixels). A gate that has no evidence yet (a single still
   image, the first frame of a source, or after a size change) is skipped: the decision is then
   the hot-spot test alone;
4. :class:`~firesight.pipeline.detector.MaskTracker` without the opening (25) and with
   ``ir.spots.min_area`` as the smallest blob (a distant fire on a 160×120 sensor is 2–5 px:
   the 3 px opening and the 10 px ``[blobs] min_area`` would erase it). The persistence alarm
   (``[alarm] n`` of ``m`` frames) is the temporal evidence for alarms; its ``min_area`` is
   lowered to ``ir.spots.min_area`` for the same reason.

Stages: ``spot_core``, ``spots`` (after hysteresis and growth), ``candidate`` (after the gates);
``overlay`` when ``ir.overlay = "on"`` (static on-screen overlay pixels, removed from the
candidate; :mod:`firesight.ir.overlay`).
Per-detection features: ``spot_prominence`` (max S over the blob, grey levels), ``spot_peak``
(max A), ``ir_flicker`` (mean temporal std of A over the blob, grey levels; ≥ 2 frames of
history) and, for °C input, ``temp_max_c``.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

from ..config import Config
from ..flow.lucas_kanade import lucas_kanade_dense
from ..ir.hot import hot_objects
from ..ir.motion_rule import incoherent_blobs
from ..ir.overlay import StaticOverlay, overlay_enabled
from ..ir.spots import HotSpots, grow_spots, hot_spots
from ..ir.thermal import ThermalImage
from ..pipeline.detector import Detector, MaskTracker, Stopwatch
from ..types import Blob, Frame, FrameResult
from .ir import blob_max, thermal_frame, thermal_of_frame

__all__ = ["IRPlusDetector", "SpotStages", "plus_tail_config"]


@dataclass(frozen=True)
class SpotStages:
    """One frame's spots (:func:`~firesight.ir.spots.hot_spots`), their extent after growth
    (``mask``), the ``candidate`` after the temporal gates, and the temporal std of A
    (``flicker``; None with fewer than 2 frames of history)."""

    spots: HotSpots
    mask: np.ndarray
    candidate: np.ndarray
    flicker: np.ndarray | None


def plus_tail_config(config: Config) -> Config:
    """``config`` with ``[blobs] min_area = ir.spots.min_area`` and the alarm's ``min_area``
    at most that (module docstring, step 4)."""
    m = config.ir.spots.min_area
    return dataclasses.replace(
        config,
        blobs=dataclasses.replace(config.blobs, min_area=m),
        alarm=dataclasses.replace(config.alarm, min_area=min(config.alarm.min_area, m)),
    )


class IRPlusDetector(Detector):
    """Method ``ir-plus`` (module docstring)."""

    name = "ir-plus"
    modality = "thermal"

    def __init__(self, config: Config | None = None):
        self.config = config or Config()
        self.tail = MaskTracker(plus_tail_config(self.config), "fire", apply_opening=False)
        self._history: deque[np.ndarray] = deque(maxlen=self.config.ir.spots.history)
        self.overlay = (StaticOverlay() if overlay_enabled(self.config.ir.overlay, self.name)
                        else None)

    def reset(self) -> None:
        self._history.clear()
        self.tail.reset()
        if self.overlay is not None:
            self.overlay.reset()

    def process(self, frame: Frame) -> FrameResult:
        sw = Stopwatch()
        th = thermal_of_frame(frame, self.config.ir)
        sw.lap("thermal")
        st = self.spot_stages(th, sw)
        a, flicker = th.intensity, st.flicker
        stages = {"spot_core": st.spots.core, "spots": st.mask, "candidate": st.candidate}
        cand = st.candidate
        if self.overlay is not None:  # static on-screen overlay (ir.overlay, docs/notes/)
            stages["overlay"] = over = self.overlay.update(a)
            cand = cand & ~over
        score, temp = st.spots.score, th.temperature_c

        def features(blob: Blob, region: np.ndarray) -> dict[str, float]:
            out = {"spot_prominence": blob_max(score, blob, region),
                   "spot_peak": blob_max(a, blob, region)}
            if flicker is not None:
                x, y, w, h = blob.bbox
                out["ir_flicker"] = float(flicker[y:y + h, x:x + w][region].mean())
            if temp is not None:
                out["temp_max_c"] = blob_max(temp, blob, region)
            return out

        return self.tail(thermal_frame(frame, a), cand, sw, stages, blob_features=features)

    def spot_stages(self, th: ThermalImage, sw: Stopwatch) -> SpotStages:
        """Steps 2–3 of the module docstring on one normalised thermal image (stateful: the
        history for the temporal gates); :meth:`process` adds the tail, method ``fusion``
        (``ir_mask = "spots"``) takes the candidate."""
        cfg = self.config.ir
        a = th.intensity
        if self._history and self._history[-1].shape != a.shape:
            self._history.clear()
        prev = self._history[-1] if self._history else None
        self._history.append(a)
        spots = hot_spots(a, cfg.spots.prominence, cfg.spots.extent, cfg.spots.radii)
        mask = spots.mask
        if cfg.spots.grow == "hot" and spots.core.any():
            mask = mask | self._grown(th, spots.core)
        elif cfg.spots.grow == "relative" and spots.core.any():
            mask = grow_spots(a, mask, cfg.spots.grow_fraction, cfg.spots.grow_spread,
                              cfg.spots.grow_scale, cfg.spots.grow_max,
                              summit=cfg.spots.grow_summit)
        if th.temperature_c is not None and cfg.min_temperature_c > -np.inf:
            mask = mask & (th.temperature_c >= cfg.min_temperature_c)
        sw.lap("spots")
        flicker = self._flicker(mask)
        cand = mask
        if flicker is not None and cfg.spots.min_flicker > 0 and cand.any():
            n, labels = cv2.connectedComponents(cand.view(np.uint8), connectivity=8,
                                                ltype=cv2.CV_32S)
            lab = labels[cand]
            mean = np.bincount(lab, flicker[cand], n) / np.maximum(np.bincount(lab, None, n), 1)
            keep = mean >= cfg.spots.min_flicker
            keep[0] = False
            cand = keep[labels]
        if cfg.spots.motion == "incoherent" and prev is not None and cand.any():
            flow = lucas_kanade_dense(prev, a, cfg.lk_window, cfg.lk_weighting,  # type: ignore[arg-type]
                                      cfg.lk_min_eigenvalue, cfg.lk_levels, cfg.lk_iterations,
                                      mask=cand)
            cand, _ = incoherent_blobs(cand, flow, cfg.blob_min_dir_var, cfg.blob_min_speed,
                                       cfg.blob_min_pixels, self.config.blobs.connectivity)
        sw.lap("temporal")
        return SpotStages(spots, mask, cand, flicker)

    def _grown(self, th: ThermalImage, core: np.ndarray) -> np.ndarray:
        """The Otsu hot objects that contain a spot core and cover ≤ ``spot_grow_max`` of the
        frame."""
        cfg = self.config.ir
        alpha = hot_objects(th.intensity, cfg.otsu_levels, passes=cfg.otsu_passes).alpha
        n, labels, stats, _ = cv2.connectedComponentsWithStats(
            alpha.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
        keep = np.zeros(n, bool)
        keep[labels[core]] = True
        keep &= stats[:, cv2.CC_STAT_AREA] <= cfg.spots.grow_max * alpha.size
        keep[0] = False
        return keep[labels]

    def _flicker(self, mask: np.ndarray) -> np.ndarray | None:
        """Temporal std of A over the history at the ``mask`` pixels (0 elsewhere); None with
        fewer than 2 frames of history."""
        if len(self._history) < 2:
            return None
        out = np.zeros(mask.shape, np.float32)
        if mask.any():
            stack = np.stack([h[mask] for h in self._history]).astype(np.float32)
            out[mask] = stack.std(axis=0)
        return out
