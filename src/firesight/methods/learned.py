"""Method ``learned`` (and ``learned-smoke``, ``learned-fire-smoke``): the learned segmentation
network through ONNX Runtime, then the shared tail.

Per frame: :class:`~firesight.learned.runtime.SegmentationModel` gives calibrated per-class
probabilities at the frame size (``network`` + ``probability`` stages; a frame whose long side
is below ``[learned] upscale_below`` goes through the network at ×2); the candidate mask of a
class is ``p ≥ threshold`` (the threshold chosen on validation data, stored in the model
file, unless ``[learned] fire_threshold`` / ``smoke_threshold`` set one); each class goes
through its own :class:`~firesight.pipeline.detector.MaskTracker` (opening → blobs →
tracking → alarm), so fire and smoke are tracked and alarmed separately; a detection's score
is the mean calibrated probability over its blob. ``stages["score"]`` is the probability map
of the method's kind (the harness's pixel PR curve). With ``[learned] fire_verifier`` (the
``learned`` preset: the shipped one) the fire candidate mask is opened and each of its pieces
scored by the candidate verifier (:mod:`firesight.learned.verifier`); pieces below its
threshold leave the mask before the tail (stage ``verifier``; ``stages["fire/verified"]``), and
a fire detection's score is then the mean over its blob of its pieces' calibrated P(fire) from
the verifier (``stages["score"]`` stays the network's map).

- ``learned``: fire (mask = fire).
- ``learned-smoke``: smoke (mask = smoke).
- ``learned-fire-smoke``: both kinds from one network pass; the mask is the union, the alarm
  is raised by either tail; ``kind`` (what the harness scores) is fire.
- ``learned-plume``: smoke from the distant-plume network (``plume.onnx``, ``firesight train
  plume``; ``[learned] plume_model``), run on the frame scaled by ``plume_input_scale``.
- ``learned-fire-plume``: fire from the shared network, smoke from the plume network — one
  :class:`NetworkPass` per model file, then the two tails as in ``learned-fire-smoke``.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..config import Config
from ..config.presets import apply_preset
from ..flow.camera_motion import FrameShift
from ..learned.model_file import PLUME_MODEL
from ..learned.runtime import Probabilities, SegmentationModel, as_rgb
from ..learned.verifier import (
    DEFAULT_VERIFIER,
    SECOND_ABOVE,
    STILLS_VERIFIER,
    FireVerifier,
    file_sha256,
    load_fire_verifier,
)
from ..learned.zoom import zoom_held
from ..pipeline.detector import Detector, MaskTracker, Stopwatch
from ..pipeline.morphology import opening
from ..types import Frame, FrameResult

__all__ = ["LearnedDetector", "NetworkPass", "FireHold", "learned", "learned_smoke",
           "learned_fire_smoke", "learned_plume", "learned_fire_plume"]

log = logging.getLogger(__name__)

_MODELS: dict[tuple[str, int], SegmentationModel] = {}


def _model(path: Path | None, threads: int) -> SegmentationModel:
    """One session per (file, threads) per process: sessions are reentrant and costly to make."""
    key = (str(path or ""), threads)
    if key not in _MODELS:
        _MODELS[key] = SegmentationModel(path, threads)
    return _MODELS[key]


def configured_model(config: Config, kinds: tuple[str, ...],
                     model_path: str | Path | None = None, threads: int | None = None
                     ) -> tuple[SegmentationModel, dict[str, float]]:
    """The model of ``[learned]`` (or ``model_path``) and the threshold of each of ``kinds``
    (``[learned] fire_threshold`` / ``smoke_threshold`` when set, else the model file's)."""
    lc = config.learned
    path = model_path or lc.model or None
    model = _model(Path(path) if path else None, threads or lc.threads)
    missing = [k for k in kinds if k not in model.classes]
    if missing:
        from ..errors import MethodError

        raise MethodError(f"model {model.info.path} has no output for {missing}")
    own = {"fire": lc.fire_threshold, "smoke": lc.smoke_threshold}
    return model, {k: (own[k] if own.get(k, -1.0) > 0 else model.info.thresholds[k])
                   for k in kinds}


def fire_verifier(config: Config, model: SegmentationModel, name: str) -> FireVerifier | None:
    """The ``[learned] fire_verifier`` for the network ``model`` (``None`` when off, or when
    ``"auto"`` and ``model`` is not the network the shipped verifier was trained on — warned);
    a verifier file of another network is refused (:meth:`FireVerifier.check_network`)."""
    return _verifier_for(model, name, "fire_verifier", config.learned.fire_verifier, "auto",
                         DEFAULT_VERIFIER, "running without a verifier")


def still_fire_verifier(config: Config, model: SegmentationModel,
                        verifier: FireVerifier | None, name: str = "learned"
                        ) -> FireVerifier | None:
    """The ``[learned] still_fire_verifier`` (``None`` when off, without a fire verifier, or
    when ``"shipped"`` and ``model`` is not the shipped network — warned): a file must be
    trained on the network ``model``. A still's candidates are cut at its own candidate
    threshold (:func:`candidate_thresholds`)."""
    if verifier is None:
        return None
    return _verifier_for(model, name, "still_fire_verifier", config.learned.still_fire_verifier,
                         "shipped", STILLS_VERIFIER, "stills use the fire verifier")


def _verifier_for(model: SegmentationModel, name: str, key: str, setting: str, lenient: str,
                  shipped: str, instead: str) -> FireVerifier | None:
    """The verifier ``[learned] key = setting`` names (``"off"``: none; ``"shipped"`` /
    ``lenient``: the package's file ``shipped``; else a path), for the network ``model``. With
    ``setting == lenient`` a shipped file trained on another network is skipped with a warning
    (``instead`` says what runs); otherwise such a file is refused."""
    if setting == "off":
        return None
    net = model.info.path
    v = load_fire_verifier("" if setting in ("shipped", lenient) else setting, shipped,
                           f"[learned] {key}")
    if setting == lenient and file_sha256(net) != v.network_sha256:
        log.warning("%s: the shipped %s was trained on the shipped network, not on %s; %s "
                    "([learned] %s)", name, shipped, net, instead, key)
        return None
    v.check_network(net)
    return v


def candidate_thresholds(config: Config, verifier: FireVerifier | None, own: float
                         ) -> tuple[float, float | None]:
    """``(candidate, core)``: the fire candidate threshold, and the threshold of the pixels a
    kept piece is cut to (``None``: no cut).

    ``[learned] fire_threshold`` when set, or no verifier, or a verifier file that records no
    candidate threshold: ``(own, None)`` — ``own`` the network file's. Else the threshold the
    verifier's trees were trained at (below the network's own: the verifier, not the network's
    threshold, decides which pieces are fire — docs/learned.md, "Candidates below the
    network's threshold"), with ``own`` — or ``[learned] fire_core_threshold`` when set — as
    the core threshold when it is higher
    (:meth:`~firesight.learned.verifier.FireVerifier.keep`)."""
    if config.learned.fire_threshold > 0 or verifier is None or (
            verifier.candidate_threshold is None):
        return own, None
    cand = verifier.candidate_threshold
    core = config.learned.fire_core_threshold if config.learned.fire_core_threshold > 0 else own
    return cand, (core if core > cand else None)


def open_candidates(config: Config, cand):
    """The candidate mask opened as the shared tail opens it (``[opening]``, (25))."""
    return opening(cand, config.opening.size, config.opening.shape)  # type: ignore[arg-type]


def second_scale(model: SegmentationModel, image, p, side: int):
    """The fire probability map of ``model`` on ``image`` shrunk to a ``side``-px long side (a
    two-scale verifier's second scale, :data:`~firesight.learned.verifier.SECOND`); a frame
    whose long side is at most :data:`~firesight.learned.verifier.SECOND_ABOVE` × ``side``:
    its own map ``p`` (shrinking it by less than that changes little and costs a second full
    run: a 400×256 frame at 384)."""
    if max(image.shape[:2]) <= SECOND_ABOVE * side:
        return p
    return model.probabilities(image, ("fire",), max_side=side).maps["fire"]


def verify(verifier: FireVerifier, config: Config, image, p, opened,
           core_threshold: float | None = None, hold=None, second=None):
    """``(mask, score)``: the opened fire candidate mask (:func:`open_candidates`) without the
    pieces ``verifier`` declines (at ``[learned] fire_verifier_threshold`` when set), and the
    map of the kept pieces' calibrated P(fire) (the detections' score). With
    ``core_threshold``, a kept piece holding at least ``[blobs] min_area`` pixels of the opened
    ``p ≥ core_threshold`` mask (what the network alone gives) is cut to them. Opening a union
    of whole pieces of an opened mask changes nothing, so the tail need not open it again.
    ``hold``: the previous frame's verified fire, grown (:class:`FireHold`); pieces touching it
    need only ``[learned] fire_verifier_hold``. ``second``: a two-scale verifier's second map
    (a function, called only when there is a piece; :func:`second_scale`)."""
    t = config.learned.fire_verifier_threshold
    core = None if core_threshold is None else open_candidates(config, p >= core_threshold)
    return verifier.keep(as_rgb(image), p, opened, t if t > 0 else None, core,
                         config.blobs.min_area, hold, config.learned.fire_verifier_hold,
                         second)


class FireHold:
    """The last verified fire mask, dilated by ``[learned] fire_verifier_hold_radius`` px (a
    square), for the verifier's hysteresis in time (``[learned] fire_verifier_hold``). It is
    kept for ``[learned] fire_verifier_hold_frames`` frames after the frame it came from (1 =
    the next frame only), replaced by every frame with verified fire; nothing when off, after
    a reset or a change of frame size. With ``[learned] fire_verifier_hold_follow`` it moves
    with the camera (:meth:`follow`)."""

    def __init__(self, config: Config):
        self.on = config.learned.fire_verifier_hold > 0
        r = config.learned.fire_verifier_hold_radius
        self.kernel = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
        self.frames = config.learned.fire_verifier_hold_frames
        self.moves = self.on and config.learned.fire_verifier_hold_follow
        self.mask: np.ndarray | None = None
        self.age = 0  # frames since self.mask was verified

    def follow(self, motion: FrameShift) -> None:
        """Carry the held region into the current frame's coordinates by the camera's motion
        since the previous frame: ``motion`` (advanced to this frame) gives the median
        displacement of tracked corners (a flickering flame's corners are a minority;
        :func:`~firesight.flow.camera_motion.fit_shift_features`, on the frames at
        :data:`~firesight.flow.camera_motion.SHIFT_SIDE` px), the part moved in from outside
        the frame not held; no fit (a textureless view) or a motion under
        :data:`~firesight.flow.camera_motion.SHIFT_MIN_PX`: unchanged. Call once per
        frame, before :meth:`get`; nothing unless ``fire_verifier_hold_follow``. The fit runs
        only while a region is held (or when another user of ``motion`` asks for it)."""
        m = self.mask
        if not self.moves or m is None or m.shape != motion.shape or not m.any():
            return
        shift = motion.get()
        if shift is None:
            return  # no fit (a textureless view), or a still camera's noise
        h, w = m.shape
        move = np.float32([[1, 0, shift[0]], [0, 1, shift[1]]])
        self.mask = cv2.warpAffine(m.view(np.uint8), move, (w, h), flags=cv2.INTER_NEAREST,
                                   borderValue=0).view(bool)

    def get(self, shape: tuple[int, ...]) -> np.ndarray | None:
        m = self.mask
        return m if m is not None and m.shape == tuple(shape[:2]) else None

    def update(self, verified: np.ndarray) -> None:
        if not self.on:
            return
        if verified.any():
            self.mask = cv2.dilate(verified.astype(np.uint8), self.kernel).astype(bool)
            self.age = 0
            return
        self.age += 1
        if self.age >= self.frames:
            self.mask = None

    def reset(self) -> None:
        self.mask = None
        self.age = 0


@dataclass(frozen=True)
class NetworkPass:
    """One network run per frame: ``model`` on the frame scaled by ``input_scale`` gives the
    probability maps of ``kinds``."""

    model: SegmentationModel
    kinds: tuple[str, ...]
    input_scale: float = 1.0
    every: int = 1
    """Run on every ``every``-th frame of a source; in between its last maps are reused."""
    max_side: int = 0
    """A frame whose long side (after ``input_scale``) is above this runs shrunk to it; 0 = no."""
    second_side: int = 0
    """A frame whose long side is above this also runs shrunk to it, and the two maps are
    combined by ``second_combine`` (:func:`combine_scales`); 0 = one run."""
    second_combine: str = "min"
    still_second_side: int = 0
    """As ``second_side``, on a source's first frame only (a still, or a video's first frame),
    and for the fire map only (the smoke boxes of stills lose from it)."""

    def run(self, image, first: bool, upscale_below: int = 0) -> Probabilities:
        """The maps of ``image``: one network run, and the second scale's where it applies
        (``first``: the frame has no frame before it)."""
        probs = self.model.probabilities(image, self.kinds, scale=self.input_scale,
                                         upscale_below=upscale_below, max_side=self.max_side)
        side, kinds = self.second_side, self.kinds
        if not side and first and "fire" in self.kinds:
            side, kinds = self.still_second_side, ("fire",)
        if side and max(image.shape[:2]) * self.input_scale > side:
            probs = combine_scales(probs, self.model.probabilities(
                image, kinds, scale=self.input_scale, max_side=side), self.second_combine)
        return probs


def combine_scales(a: Probabilities, b: Probabilities, how: str) -> Probabilities:
    """The maps of two runs of one network on the same frame at two scales, per pixel: their
    minimum (``"min"``: fire only where both scales see it) or mean (``"mean"``); a class the
    second run does not give keeps the first run's map; the stage times add up."""
    f = np.minimum if how == "min" else (lambda x, y: 0.5 * (x + y))
    return Probabilities({k: (f(a.maps[k], b.maps[k]).astype(np.float32, copy=False)
                              if k in b.maps else a.maps[k]) for k in a.maps},
                         {k: a.timings[k] + b.timings.get(k, 0.0) for k in a.timings})


class LearnedDetector(Detector):
    """The learned network for ``kinds`` (``("fire",)``, ``("smoke",)`` or both).

    With ``plume_model`` the smoke maps come from that (dedicated) model, run on the frame
    scaled by ``[learned] plume_input_scale``; the other kinds from ``model_path`` / ``[learned]
    model``. Each model runs once per frame for the kinds it gives (:class:`NetworkPass`).
    """

    modality = "visible"
    needs_motion = False

    def __init__(self, config: Config | None = None, kinds: tuple[str, ...] = ("fire",),
                 name: str = "learned", model_path: str | Path | None = None,
                 threads: int | None = None, plume_model: str | Path | None = None):
        self.config = config or Config()
        self.name = name
        self.kinds = kinds
        self.kind = kinds[0]
        own = tuple(k for k in kinds if not (plume_model and k == "smoke"))
        self.passes: list[NetworkPass] = []
        self.thresholds: dict[str, float] = {}
        if own:
            model, th = configured_model(self.config, own, model_path, threads)
            self.passes.append(NetworkPass(model, own,
                                           max_side=self.config.learned.network_max_side,
                                           second_side=self.config.learned.network_second_side,
                                           second_combine=(
                                               self.config.learned.network_second_combine),
                                           still_second_side=(
                                               self.config.learned.still_second_side)))
            self.thresholds.update(th)
        if plume_model and "smoke" in kinds:
            model, th = configured_model(self.config, ("smoke",), plume_model, threads)
            self.passes.append(NetworkPass(model, ("smoke",),
                                           self.config.learned.plume_input_scale,
                                           self.config.learned.plume_every))
            self.thresholds.update(th)
        self.model = self.passes[0].model
        self.verifier = (fire_verifier(self.config, self.passes[0].model, name)
                         if "fire" in kinds else None)
        self.still_verifier = still_fire_verifier(self.config, self.passes[0].model,
                                                  self.verifier, name)
        self.core_threshold: float | None = None
        self.still_thresholds: tuple[float, float | None] | None = None
        if "fire" in self.thresholds:
            own = self.thresholds["fire"]
            self.thresholds["fire"], self.core_threshold = candidate_thresholds(
                self.config, self.verifier, own)
            if self.still_verifier is not None:
                self.still_thresholds = candidate_thresholds(self.config, self.still_verifier,
                                                             own)
        self.hold = FireHold(self.config)
        # one camera-motion estimate a frame, for the hold and the tracker
        follows = self.hold.moves and self.verifier is not None
        self.motion = FrameShift() if follows or self.config.tracker.follow_camera else None
        self.follows = follows
        # the zoom reruns pieces inside the held region: only with a verifier and its hold
        self.zooms = (self.verifier is not None and self.hold.on
                      and self.config.learned.fire_verifier_hold_zoom > 0)
        self.upscale_below = self.config.learned.upscale_below
        self.tails = {k: self._tail(k) for k in kinds}
        self.tail = self.tails[self.kind]
        self._frames = 0  # frames of the current source (for NetworkPass.every)
        self._last: dict[int, dict] = {}  # pass index → its last maps

    def _fire_judge(self, first: bool) -> tuple[FireVerifier | None, float, float | None]:
        """``(verifier, candidate threshold, core threshold)`` of a frame's fire map: a frame
        with no frame before it (``first``: a still, a video's first frame) has the still
        verifier's, when there is one."""
        if first and self.still_thresholds is not None:
            return self.still_verifier, *self.still_thresholds
        # (a detector without fire has no fire threshold, and none is read)
        return self.verifier, self.thresholds.get("fire", 1.0), self.core_threshold

    def _verify(self, image, p, cand, stages: dict, sw: Stopwatch, ver: FireVerifier,
                core: float | None):
        """The tail's opening (done here, so the fire tail skips it), then the verifier ``ver``
        (cutting kept pieces to ``core``); with a hold (:class:`FireHold`), the held region's
        pixels of ``p ≥ [learned] fire_verifier_hold_candidate`` are candidates too."""
        held = self.hold.get(p.shape)
        low = self.config.learned.fire_verifier_hold_candidate
        if held is not None and low > 0:
            cand = cand | (held & (p >= low))
        opened = open_candidates(self.config, cand)
        stages["opening"] = opened
        sw.lap("opening")
        spent: list[float] = []

        def second():
            t0 = time.perf_counter()
            q = second_scale(self.model, image, p, ver.second_side)
            spent.append(time.perf_counter() - t0)
            return q

        out = verify(ver, self.config, image, p, opened, core, held,
                     second if ver.second_side else None)
        self.hold.update(out[0])
        sw.lap("verifier")
        if spent:  # the second run (frames with a piece) is a stage of its own
            sw.timings["verifier"] -= spent[0]
            sw.timings["network/scale2"] = spent[0]
        return out

    def _zoom(self, image, p, sw: Stopwatch):
        """``[learned] fire_verifier_hold_zoom``: the fire map with the held region's small
        weak pieces rerun enlarged (:func:`~firesight.learned.zoom.zoom_held`; stage
        ``network/zoom``, only when a region is held); ``p`` itself otherwise."""
        lc = self.config.learned
        held = self.hold.get(p.shape)
        if held is None:
            return p
        out = zoom_held(self.model, image, p, held, lc.fire_verifier_hold_zoom,
                        lc.fire_verifier_hold_zoom_max_area)
        sw.lap("network/zoom")
        return out

    def _tail(self, kind: str) -> MaskTracker:
        """The shared tail of ``kind``: fire's mask can be limited to its detections
        (``[learned] fire_detected_mask``), and with the verifier it arrives opened; smoke's
        groups its blobs relative to the frame (``smoke_merge_gap_fraction``,
        ``smoke_min_area_fraction``)."""
        lc = self.config.learned
        if kind != "smoke":
            return MaskTracker(self.config, kind,  # type: ignore[arg-type]
                               apply_opening=self.verifier is None,
                               detected_mask=lc.fire_detected_mask, motion=self.motion)
        return MaskTracker(self.config, "smoke", merge_gap_fraction=lc.smoke_merge_gap_fraction,
                           min_area_fraction=lc.smoke_min_area_fraction, motion=self.motion)

    def reset(self) -> None:
        for t in self.tails.values():
            t.reset()
        self._frames = 0
        self._last.clear()
        self.hold.reset()
        if self.motion is not None:
            self.motion.reset()

    def _maps(self, n: int, ps: NetworkPass, image, first: bool
              ) -> tuple[dict, dict[str, float]]:
        """The maps of pass ``n`` for this frame (``first``: no frame before it): computed, or
        — between its every-th frames, when the frame size is unchanged — its last ones again
        (no network time)."""
        last = self._last.get(n)
        if (ps.every > 1 and last is not None and self._frames % ps.every
                and next(iter(last.values())).shape == image.shape[:2]):
            return last, {"network": 0.0, "probability": 0.0}
        probs = ps.run(image, first, self.upscale_below)
        self._last[n] = probs.maps
        return probs.maps, probs.timings

    def process(self, frame: Frame) -> FrameResult:
        sw = Stopwatch()
        first = self._frames == 0  # a still, or a video's first frame
        if self.motion is not None:
            self.motion.advance(frame.image)
            if self.follows:
                self.hold.follow(self.motion)
            sw.lap("hold")
        maps: dict = {}
        for n, ps in enumerate(self.passes):
            pmaps, times = self._maps(n, ps, frame.image, first)
            maps.update(pmaps)
            suffix = "" if n == 0 else f"/{ps.kinds[0]}"
            sw.lap("network" + suffix)
            sw.timings.pop("network" + suffix)  # split into the runtime's own stages
            sw.timings["network" + suffix] = times["network"]
            sw.timings["probability" + suffix] = times["probability"]
        self._frames += 1
        if self.zooms:
            maps["fire"] = self._zoom(frame.image, maps["fire"], sw)
        ver, fire_th, core = self._fire_judge(first)
        results = []
        for k in self.kinds:
            p = maps[k]
            cand = p >= (fire_th if k == "fire" else self.thresholds[k])
            sw.lap("threshold")
            stages = {f"{k}": cand, "score": p} if k == self.kind else {f"{k}": cand}
            score = p
            if k == "fire" and ver is not None:
                cand, score = self._verify(frame.image, p, cand, stages, sw, ver, core)
                stages["fire/verified"] = cand
            results.append(self.tails[k](frame, cand, sw, stages, score=score))
        if len(results) == 1:
            return results[0]
        # one id space: track n of kind j becomes n * len(kinds) + j (ids never collide)
        mask = results[0].mask.copy()
        dets = []
        stages: dict = {}
        for j, (k, r) in enumerate(zip(self.kinds, results, strict=True)):
            mask |= r.mask
            dets.extend(dataclasses.replace(d, track_id=d.track_id * len(self.kinds) + j)
                        for d in r.detections)
            stages.update({(s if s == "score" else f"{k}/{s}"): m for s, m in r.stages.items()})
        return FrameResult(frame, mask, tuple(dets), any(r.alarm for r in results), stages,
                           sw.timings)


def _preset(config: Config | None) -> Config:
    """The ``learned`` preset (``config/presets/learned.toml``) under the user's values."""
    return apply_preset(config or Config(), "learned")


def learned(config: Config) -> LearnedDetector:
    return LearnedDetector(_preset(config), ("fire",), "learned")


def learned_smoke(config: Config) -> LearnedDetector:
    return LearnedDetector(_preset(config), ("smoke",), "learned-smoke")


def learned_fire_smoke(config: Config) -> LearnedDetector:
    return LearnedDetector(_preset(config), ("fire", "smoke"), "learned-fire-smoke")


def _plume_model(config: Config) -> Path:
    return Path(config.learned.plume_model) if config.learned.plume_model else PLUME_MODEL


def learned_plume(config: Config) -> LearnedDetector:
    cfg = _preset(config)
    return LearnedDetector(cfg, ("smoke",), "learned-plume", plume_model=_plume_model(cfg))


def learned_fire_plume(config: Config) -> LearnedDetector:
    cfg = _preset(config)
    return LearnedDetector(cfg, ("fire", "smoke"), "learned-fire-plume",
                           plume_model=_plume_model(cfg))
