"""The ``[learned]`` section: run-time settings of the learned visible methods (issue 13)."""

from __future__ import annotations

from dataclasses import dataclass

from .section import Section

__all__ = ["LearnedConfig"]


@dataclass(frozen=True)
class LearnedConfig(Section):
    """Methods ``learned``, ``learned-smoke``, ``learned-fire-smoke``, ``learned-plume``,
    ``learned-fire-plume`` and ``learned-motion``.

    ``model``: the ONNX model file (``firesight train detector`` writes one); empty = the model
    shipped inside the package. ``threads``: ONNX Runtime intra-op threads (1 = the one-core
    budget the speed targets are set for). ``fire_threshold`` / ``smoke_threshold``: the
    calibrated probability a pixel needs; a negative value = the threshold stored in the model
    file (chosen on validation data, see its model card). ``upscale_below``: frames whose long
    side is shorter than this many pixels run through the network at twice their size (the
    probability map is brought back to the frame size), so a fire of a few pixels in a small
    frame still spans several output cells of the 1/2-resolution head; 0 = never.
    ``network_max_side``: frames whose long side is above this many pixels run through the
    fire / smoke network shrunk to it (area averaging; the maps are brought back to the frame
    size) — the network learned flames at the scale of its training images, stored with the
    long side ≤ 384 px — and with a quarter of the work at half the size; 0 = every frame at
    its own size. Not applied to the plume network (``plume_input_scale``).
    ``network_second_side``: frames whose long side is above this many pixels also run through
    that network shrunk to it, and each class's map is the per-pixel ``network_second_combine``
    of the two runs: ``"min"`` (a pixel is fire only where both scales call it fire: look-alikes
    that fire at one scale drop out) or ``"mean"``; 0 = one run.
    ``still_second_side``: the same second run, for the fire map only (the smoke boxes of
    stills lose from it), and only on a frame with no frame before it —
    a still (the harness and ``firesight detect --stills`` reset the detector before each) or
    a video's first frame — so a video keeps one run a frame (its time cues take the second
    run's place) and a photo gets the look-alike check; 0 = off. ``network_second_side``, when
    set, applies to every frame and takes precedence. Combined by ``network_second_combine``.
    ``smoke_merge_gap_fraction`` / ``smoke_min_area_fraction``: the smoke tail's blob grouping
    relative to the frame (:class:`~firesight.pipeline.detector.MaskTracker`): smoke pieces
    at most this fraction of the frame's long side apart are one detection, and a smoke
    detection needs at least this fraction of the frame's pixels; the smoke mask is unchanged
    (0 = only ``[blobs]``; the ``learned`` preset sets both, docs/learned.md "Smoke boxes").
    ``fire_detected_mask``: the fire mask holds only the pixels of fire detections (specks
    below ``[blobs] min_area`` leave the mask too, so a frame is flagged exactly when it has a
    detection); false = the mask after opening, as in the thesis tail.
    ``plume_model``: the distant-plume smoke model of ``learned-plume`` /
    ``learned-fire-plume`` (``firesight train plume`` writes one); empty = the shipped
    ``plume.onnx``. ``plume_input_scale``: that model runs on the frame scaled by this factor
    (< 1: less work; the maps are brought back to the frame size). ``plume_every``: that model
    runs on every N-th frame of a source and its last map is reused in between (fixed or slowly
    turning cameras, where a plume changes slowly; 1 = every frame).
    ``fire_verifier``: the fire candidate verifier (:mod:`firesight.learned.verifier`,
    ``firesight train fire-verifier``): ``"off"``; ``"shipped"`` (the one trained on the shipped
    network); ``"auto"`` (the ``learned`` preset: the shipped verifier when the configured
    network is the shipped one, else none, with a warning); or a verifier file. A verifier
    must have been trained on the configured network (an error names both files otherwise).
    ``fire_verifier_threshold``: its (uncalibrated) P(fire) threshold; negative = the one
    stored in the file (chosen on validation data, see its card); it applies to
    ``still_fire_verifier`` too.
    ``still_fire_verifier``: on a frame with no frame before it (a still, a video's first
    frame) this verifier replaces ``fire_verifier``: ``"off"``; ``"shipped"`` (the ``learned``
    preset: trees trained on still photos only, reading the photo's scene from an ImageNet
    encoder, docs/learned.md "A scene encoder for stills"); or a verifier file. Used only
    with a fire verifier on; it must be trained on the configured network, and a still's
    candidates are cut at its own candidate threshold.
    ``fire_verifier_hold``: on video, a candidate piece touching the previous frame's verified
    fire (dilated by ``fire_verifier_hold_radius`` px) is kept at this lower (uncalibrated)
    P(fire) — hysteresis in time: a flame once verified stays while it flickers below the
    threshold; 0 = off. A still (the detector reset before it) has no previous frame, so
    image-level results do not change. ``fire_verifier_hold_candidate``: inside that grown
    region, pixels of ``p_fire`` ≥ this value are candidates too (below the verifier's
    candidate threshold, so a held flame that dims stays a candidate); 0 = no.
    ``fire_verifier_hold_frames``: the grown region is held for this many frames after the
    last frame with verified fire (1 = the next frame only), so a flame lost for a frame or
    two is picked up again at the lower P(fire).
    ``fire_verifier_hold_follow``: the held region moves with the camera — each frame it is
    shifted by the camera's motion between that frame and the one before (tracked corners:
    :func:`~firesight.flow.camera_motion.fit_shift_features`), so on a panning camera it stays
    on the flame.
    ``fire_verifier_hold_zoom``: inside that held region, each piece of ``p_fire`` ≥ this
    value of at most ``fire_verifier_hold_zoom_max_area`` px also runs through the network in
    a window enlarged twice, and the window keeps the maximum of the two maps
    (:mod:`firesight.learned.zoom`): a small distant flame once verified stays found; 0 = off.
    ``fire_core_threshold``: with a verifier whose candidates are cut below the network's
    threshold, a kept piece holding ≥ ``[blobs] min_area`` pixels of ``p_fire`` ≥ this value
    is cut to them (the pixel mask; which pieces are fire does not change); negative = the
    network file's fire threshold.
    """

    SECTION = "learned"

    model: str = ""
    threads: int = 1
    fire_threshold: float = -1.0
    smoke_threshold: float = -1.0
    upscale_below: int = 0
    network_max_side: int = 0
    network_second_side: int = 0
    network_second_combine: str = "min"
    still_second_side: int = 0
    smoke_merge_gap_fraction: float = 0.0
    smoke_min_area_fraction: float = 0.0
    fire_detected_mask: bool = False
    plume_model: str = ""
    plume_input_scale: float = 1.0
    plume_every: int = 1
    fire_verifier: str = "off"
    fire_verifier_threshold: float = -1.0
    still_fire_verifier: str = "off"
    fire_verifier_hold: float = 0.0
    fire_verifier_hold_radius: int = 4
    fire_verifier_hold_frames: int = 1
    fire_verifier_hold_candidate: float = 0.0
    fire_verifier_hold_follow: bool = False
    fire_verifier_hold_zoom: float = 0.0
    fire_verifier_hold_zoom_max_area: int = 400
    fire_core_threshold: float = -1.0

    def check(self) -> None:
        self._require(self.threads >= 1, "threads", f"must be ≥ 1, got {self.threads}")
        for key in ("fire_threshold", "smoke_threshold"):
            v = getattr(self, key)
            self._require(v < 0 or 0.0 < v < 1.0, key,
                          f"must be in (0, 1), or negative for the model's own, got {v}")
        self._require(self.upscale_below >= 0, "upscale_below",
                      f"must be ≥ 0, got {self.upscale_below}")
        self._require(0.0 <= self.smoke_merge_gap_fraction <= 1.0, "smoke_merge_gap_fraction",
                      f"must be in [0, 1], got {self.smoke_merge_gap_fraction}")
        self._require(self.network_max_side == 0 or self.network_max_side >= 16,
                      "network_max_side", f"must be 0 (off) or ≥ 16, got {self.network_max_side}")
        self._require(self.network_second_side == 0 or self.network_second_side >= 16,
                      "network_second_side",
                      f"must be 0 (off) or ≥ 16, got {self.network_second_side}")
        self._require(self.still_second_side == 0 or self.still_second_side >= 16,
                      "still_second_side",
                      f"must be 0 (off) or ≥ 16, got {self.still_second_side}")
        self._require(self.network_second_combine in ("min", "mean"), "network_second_combine",
                      f'must be "min" or "mean", got {self.network_second_combine!r}')
        self._require(self.plume_every >= 1, "plume_every",
                      f"must be ≥ 1, got {self.plume_every}")
        self._require(0.0 < self.plume_input_scale <= 2.0, "plume_input_scale",
                      f"must be in (0, 2], got {self.plume_input_scale}")
        self._require(self.fire_verifier_threshold < 0 or 0.0 < self.fire_verifier_threshold < 1,
                      "fire_verifier_threshold", "must be in (0, 1), or negative for the "
                      f"file's own, got {self.fire_verifier_threshold}")
        self._require(0.0 <= self.fire_verifier_hold < 1.0, "fire_verifier_hold",
                      f"must be in [0, 1) (0 = off), got {self.fire_verifier_hold}")
        self._require(0.0 <= self.fire_verifier_hold_candidate < 1.0,
                      "fire_verifier_hold_candidate",
                      f"must be in [0, 1) (0 = no), got {self.fire_verifier_hold_candidate}")
        self._require(0.0 <= self.fire_verifier_hold_zoom < 1.0, "fire_verifier_hold_zoom",
                      f"must be in [0, 1) (0 = off), got {self.fire_verifier_hold_zoom}")
        self._require(self.fire_verifier_hold_zoom_max_area >= 1,
                      "fire_verifier_hold_zoom_max_area",
                      f"must be ≥ 1, got {self.fire_verifier_hold_zoom_max_area}")
        self._require(self.fire_core_threshold < 0 or 0.0 < self.fire_core_threshold < 1,
                      "fire_core_threshold", "must be in (0, 1), or negative for the network "
                      f"file's fire threshold, got {self.fire_core_threshold}")
        self._require(self.fire_verifier_hold_radius >= 0, "fire_verifier_hold_radius",
                      f"must be ≥ 0, got {self.fire_verifier_hold_radius}")
        self._require(self.fire_verifier_hold_frames >= 1, "fire_verifier_hold_frames",
                      f"must be ≥ 1, got {self.fire_verifier_hold_frames}")
        self._require(bool(self.fire_verifier), "fire_verifier",
                      'must be "off", "auto", "shipped" or a verifier file')
        self._require(0.0 <= self.smoke_min_area_fraction < 1.0, "smoke_min_area_fraction",
                      f"must be in [0, 1), got {self.smoke_min_area_fraction}")
