"""Method ``ir-learned``: spot candidates → learned verifier → growth → blobs → tracking → alarm.

Not in the thesis (a new named method; the thesis's ``ir`` is unchanged). Per frame:

1. thermal intensity A (:func:`~firesight.methods.ir.thermal_of_frame`, as ``ir``); the model
   refuses an image kind or size it was not built for (:meth:`VerifierModel.check_input`);
2. static overlay pixels (burned-in text, reticle, palette bar; :mod:`firesight.ir.overlay`,
   ``ir.overlay = "on"``; off by default) are excluded from the candidates;
3. candidates (:func:`firesight.ir.features.find_candidates`): spots whose ring score
   ``max_r S_r`` (the ``ir-plus`` spot score) reaches the model's low candidate prominence, with
   their hysteresis extent — many more than ``ir-plus`` keeps, for recall;
4. features of each candidate (:func:`firesight.ir.features.candidate_features`): shape, level,
   contrast against each ring, local background, frame context, flicker / frame difference /
   persistence over the last ``ir.spots.history`` frames, and the Lucas–Kanade statistics
   (51)–(53) per candidate on the flow (8)–(9) of A from the previous frame;
5. the verifier (:mod:`firesight.ir.verifier`, gradient-boosted trees trained by
   ``firesight train ir`` leaving whole sites out; ``docs/notes/infrared.md``) gives P(fire); the
   candidates with ``P ≥`` the model's threshold (chosen on validation; ``ir.learned_threshold``
   overrides) are kept;
6. radiometric evidence (°C input only, ``ir.context_test``;
   :func:`firesight.ir.context.contextual_test`): a candidate hotter than its valid background
   window by k·σ and ΔT kelvin is kept even when the verifier declines it (``or``, default;
   ``gate``: it must pass both; ``off``);
7. the kept spots grow into their hot region (:func:`firesight.ir.spots.grow_spots`, the
   ``ir-plus`` settings ``ir.spot_grow_*``), the optional °C floor applies, then the ``ir-plus``
   tail (:class:`~firesight.pipeline.detector.MaskTracker`, no opening, ``ir.spots.min_area``).

Stages: ``overlay`` (when on), ``candidates``, ``verified``, ``candidate`` (final mask before
blobs). Per-detection features: ``verifier_p`` (highest P of the candidates in the blob),
``spot_peak`` and, for °C input, ``temp_max_c``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..flow.lucas_kanade import lucas_kanade_dense
from ..ir.features import Candidates, candidate_features, find_candidates, ring_scores
from ..ir.overlay import StaticOverlay, overlay_enabled
from ..ir.spots import grow_spots, local_background
from ..ir.thermal import ThermalImage
from ..ir.verifier import VerifierModel, load_verifier
from ..pipeline.detector import Detector, MaskTracker, Stopwatch
from ..types import Blob, Frame, FrameResult
from .ir import blob_max, thermal_frame, thermal_of_frame
from .ir_plus import plus_tail_config

__all__ = ["IRLearnedDetector", "CandidateTable"]

BLOCK = 8
"""Block size (px) of the local background (:func:`~firesight.ir.spots.local_background`)."""


@dataclass(frozen=True, eq=False)
class CandidateTable:
    """One frame's candidates and their feature rows (what the verifier sees; training data)."""

    thermal: ThermalImage
    candidates: Candidates
    features: np.ndarray
    overlay: np.ndarray | None
    #: ``local_background(A, spots.grow_scale, BLOCK)``: the features' background, reused by
    #: the growth step.
    background: tuple[np.ndarray, np.ndarray] | None = None


class IRLearnedDetector(Detector):
    """Method ``ir-learned`` (module docstring)."""

    name = "ir-learned"
    modality = "thermal"

    def __init__(self, config: Config | None = None, model: VerifierModel | None = None):
        self.config = config or Config()
        cfg = self.config.ir
        self.model = model if model is not None else load_verifier(cfg.learned_model)
        thr = cfg.learned_threshold
        self.threshold = self.model.threshold if thr < 0 else float(thr)
        self.tail = MaskTracker(plus_tail_config(self.config), "fire", apply_opening=False)
        self._frames: deque[np.ndarray] = deque(maxlen=cfg.spots.history - 1)
        self._masks: deque[np.ndarray] = deque(maxlen=cfg.spots.history - 1)
        self.overlay = (StaticOverlay() if overlay_enabled(cfg.overlay, self.name) else None)

    def reset(self) -> None:
        self._frames.clear()
        self._masks.clear()
        self.tail.reset()
        if self.overlay is not None:
            self.overlay.reset()

    def candidate_table(self, frame: Frame, sw: Stopwatch | None = None) -> CandidateTable:
        """Steps 1–4 of the module docstring (stateful: history, previous frame, overlay)."""
        sw = sw or Stopwatch()
        cfg = self.config.ir
        th = thermal_of_frame(frame, cfg)
        a = th.intensity
        self.model.check_input(a.shape, th.kind)
        sw.lap("thermal")
        if self._frames and self._frames[-1].shape != a.shape:
            self._frames.clear()
            self._masks.clear()
        over = self.overlay.update(a) if self.overlay is not None else None
        rings = ring_scores(a)
        score = rings.max(axis=0)
        if over is not None and over.any():
            score[over] = 0
        c = self.model.candidate
        cands = find_candidates(score, float(c["prominence"]), float(c["extent"]),
                                int(c.get("min_area", 1)))
        sw.lap("candidates")
        flow = None
        prev = self._frames[-1] if self._frames else None
        if prev is not None and cands.n:
            flow = lucas_kanade_dense(prev, a, cfg.lk_window, cfg.lk_weighting,  # type: ignore[arg-type]
                                      cfg.lk_min_eigenvalue, cfg.lk_levels, cfg.lk_iterations,
                                      mask=cands.mask)
        sw.lap("flow")
        bg, dev = local_background(a, cfg.spots.grow_scale, BLOCK)
        feats = candidate_features(a, cands, rings, (bg, dev, BLOCK), list(self._frames),
                                   list(self._masks), flow)
        sw.lap("features")
        self._frames.append(a)
        self._masks.append(cands.mask)
        return CandidateTable(th, cands, feats, over, (bg, dev))

    def process(self, frame: Frame) -> FrameResult:
        sw = Stopwatch()
        cfg = self.config.ir
        tab = self.candidate_table(frame, sw)
        th, cands = tab.thermal, tab.candidates
        a = th.intensity
        p = self.model.predict_proba(tab.features)
        keep = np.concatenate([[False], p >= self.threshold])
        prob = np.concatenate([[0.0], p]).astype(np.float32)
        if th.temperature_c is not None and cfg.context_test != "off" and cands.n:
            from ..ir.context import contextual_test

            ok = contextual_test(th.temperature_c, cands.labels, cands.n, cfg.context_k,
                                 cfg.context_min_delta_k, cfg.context_min_valid)
            if cfg.context_test == "gate":
                keep[1:] &= ok
            else:
                keep[1:] |= ok
        idx, _, _, ids = cands.pixel_list()
        verified = np.zeros(a.shape, bool)
        verified.ravel()[idx[keep[ids]]] = True
        sw.lap("verify")
        mask = verified
        if cfg.spots.grow == "relative" and verified.any():
            mask = grow_spots(a, verified, cfg.spots.grow_fraction, cfg.spots.grow_spread,
                              cfg.spots.grow_scale, cfg.spots.grow_max, block=BLOCK,
                              summit=cfg.spots.grow_summit, background=tab.background)
        if th.temperature_c is not None and cfg.min_temperature_c > -np.inf:
            mask = mask & (th.temperature_c >= cfg.min_temperature_c)
        if tab.overlay is not None:
            mask = mask & ~tab.overlay
        sw.lap("grow")
        labels = cands.labels
        stages = {"candidates": cands.mask, "verified": verified, "candidate": mask}
        if tab.overlay is not None:
            stages["overlay"] = tab.overlay
        temp = th.temperature_c

        def features(blob: Blob, region: np.ndarray) -> dict[str, float]:
            x, y, w, h = blob.bbox  # P of the candidates under the blob (not a full-frame map)
            out = {"verifier_p": float(prob[labels[y:y + h, x:x + w][region]].max()),
                   "spot_peak": blob_max(a, blob, region)}
            if temp is not None:
                out["temp_max_c"] = blob_max(temp, blob, region)
            return out

        return self.tail(thermal_frame(frame, a), mask, sw, stages, blob_features=features)
