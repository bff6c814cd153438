"""The ``[ir]`` configuration section (spec §5): thermal normalisation, hot objects, the LK
motion rule, and the hot spots of ``ir-plus``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from .section import Section

__all__ = ["IRConfig", "SpotsConfig", "SPOT_KEYS"]

_RULES = ("literal", "circular")
_SCOPES = ("frame", "blob")
_FLOW_INPUTS = ("hot", "image")


@dataclass(frozen=True)
class SpotsConfig(Section):
    """``[ir.spots]``: the hot spots of ``ir-plus`` and the candidates of ``ir-learned``
    (:mod:`firesight.ir.spots`; not in the thesis; ``ir`` ignores these).

    ``prominence`` — a spot's core is at least this many grey levels of A hotter than every pixel
    on a ring around it; ``extent`` — its extent is the connected region scoring ≥ this fraction
    of the prominence; ``radii`` — ring radii r (px; ring = r…2r); ``min_area`` — fewest pixels
    of a spot (replaces ``[blobs] min_area`` and the opening for these methods); ``history`` —
    frames over which a spot's flicker is measured; ``min_flicker`` — optional flicker gate in
    grey levels (0 = off); ``motion`` — ``off`` or ``incoherent`` (also require the LK blob
    decision); ``grow`` — how far a spot extends: ``relative`` grows it into the connected region
    hotter than the local background (median over ≈ 2·``grow_scale`` px) by ``grow_fraction`` of
    the spot's own contrast and by ``grow_spread`` times the background's spread (median absolute
    deviation), when that region covers at most ``grow_max`` of the frame and the spot is its
    summit (``grow_summit``: ``spots`` — no hotter spot in it; ``image`` — no hotter pixel;
    ``off``); ``off`` — the spot's own hysteresis extent; ``hot`` — the whole Otsu hot object
    (44)–(50) it lies in when that object covers at most ``grow_max`` of the frame.

    The flat keys of earlier releases (``[ir] spot_prominence`` …) are still read (with a
    deprecation warning naming the new key).
    """

    SECTION = "ir.spots"
    prominence: float = 30.0
    extent: float = 0.5
    radii: tuple[int, ...] = (1, 2, 4, 8, 16)
    min_area: int = 2
    history: int = 5
    min_flicker: float = 0.0
    motion: Literal["off", "incoherent"] = "off"
    grow: Literal["relative", "hot", "off"] = "relative"
    grow_max: float = 0.05
    grow_fraction: float = 0.14
    grow_spread: float = 2.0
    grow_scale: int = 64
    grow_summit: Literal["spots", "image", "off"] = "spots"

    def check(self) -> None:
        self._require(self.prominence > 0, "prominence", f"must be positive, got {self.prominence}")
        self._require(0 < self.extent <= 1, "extent", f"must be in (0, 1], got {self.extent}")
        self._require(bool(self.radii) and all(int(r) == r and r >= 1 for r in self.radii),
                      "radii", f"must be a non-empty list of integers ≥ 1, got {list(self.radii)}")
        self._require(self.min_area >= 1, "min_area", f"must be ≥ 1, got {self.min_area}")
        self._require(self.history >= 2, "history", f"must be ≥ 2 frames, got {self.history}")
        self._require(self.min_flicker >= 0, "min_flicker", f"must be ≥ 0, got {self.min_flicker}")
        self._require(0 < self.grow_fraction < 1, "grow_fraction",
                      f"must be in (0, 1), got {self.grow_fraction}")
        self._require(self.grow_spread >= 0, "grow_spread", f"must be ≥ 0, got {self.grow_spread}")
        self._require(self.grow_scale >= 8, "grow_scale", f"must be ≥ 8 px, got {self.grow_scale}")
        self._require(0 < self.grow_max <= 1, "grow_max", f"must be in (0, 1], got {self.grow_max}")


@dataclass(frozen=True)
class IRConfig(Section):
    """IR detector settings (method ``ir``, and the IR half of ``fusion``).

    Thermal normalisation to the 8-bit intensity A that Otsu and LK see
    (:func:`firesight.ir.thermal.to_intensity`):

    - ``celsius_range``: float °C frames map ``[lo, hi]`` linearly to 0–255 (clipped).
    - ``counts_range``: radiometric integer counts (uint16) map ``[lo, hi]`` to 0–255; empty
      (default) = each frame's own min–max.
    - ``palette``: how colour-mapped thermal images are inverted (``auto`` or a palette name in
      :data:`firesight.ir.thermal.PALETTES`).

    Hot objects (44)–(50): ``otsu_levels`` grey levels; ``min_temperature_c`` an absolute floor
    applied to α when the frame is radiometric °C (``-inf`` = off).

    Motion rule (51)–(54): ``rule`` = ``literal`` (the thesis's formulas) or ``circular`` (angle
    deviations wrapped to (−π, π], spec §5 Choice); ``scope`` = statistics over all hot pixels of
    the frame (``frame``, thesis) or per hot blob (``blob``); ``flow_input`` = LK on the hot image
    β (``hot``, thesis) or on A (``image``).

    ``decision``: ``pixel`` — the fire mask is the pixels passing (54) (thesis); ``blob`` — a hot
    blob is kept whole when its own flow is incoherent and moving (circular direction variance
    ≥ ``blob_min_dir_var`` rad², mean speed ≥ ``blob_min_speed`` px/frame, ≥ ``blob_min_pixels``
    valid-flow pixels; :func:`firesight.ir.motion_rule.incoherent_blobs`; not in the thesis).
    ``otsu_passes``: 1 = Otsu once (thesis); n > 1 re-applies Otsu to the hot class n − 1 more
    times (for small hot targets on a scene whose first split is terrain vs sky; not in the
    thesis).

    Lucas–Kanade (8)–(9): ``lk_window`` (odd px), ``lk_weighting`` (box|gaussian), ``lk_levels``,
    ``lk_iterations``, ``lk_min_eigenvalue`` (ill-conditioned pixels get no flow).

    Methods ``ir-plus`` and ``ir-learned``: the hot spots, ``[ir.spots]`` (:class:`SpotsConfig`).

    Method ``ir-learned`` (:mod:`firesight.methods.ir_learned`): ``learned_model`` — model file
    (empty: the shipped ``firesight/ir/models/ir_learned.json``); ``learned_threshold`` — P(fire)
    threshold (negative, default: the model's, chosen on validation). ``overlay`` — ignore
    static on-screen overlay pixels (:mod:`firesight.ir.overlay`), for every thermal method:
    ``on``; ``off``; ``auto`` (default) = off for every method today (the overlay's motion gate
    cannot yet tell a slowly panning drone from a jittering fixed camera;
    ``docs/notes/infrared.md``).
    ``counts_to_kelvin`` — ``[gain, offset]``: uint16 frames are linear radiometric counts,
    ``T[K] = gain · counts + offset`` (:func:`firesight.ir.context.counts_to_celsius`), turned
    into °C before normalisation; empty = counts are not radiometric. ``context_test`` — the
    contextual test of the satellite active-fire algorithms on °C input
    (:func:`firesight.ir.context.contextual_test`; ``ir-learned`` only): hotter than the valid
    background window by ``context_k`` σ and ``context_min_delta_k`` K, the window grown until
    ``context_min_valid`` of it is valid background; ``or`` (default) — a candidate is kept when
    the verifier *or* the contextual test accepts it (radiometric evidence where it exists);
    ``gate`` — only when both do; ``off``.
    """

    SECTION = "ir"
    celsius_range: tuple[float, float] = (0.0, 500.0)
    counts_range: tuple[float, ...] = ()
    palette: str = "auto"
    otsu_levels: int = 256
    min_temperature_c: float = float("-inf")
    rule: Literal["literal", "circular"] = "literal"
    scope: Literal["frame", "blob"] = "frame"
    flow_input: Literal["hot", "image"] = "hot"
    decision: Literal["pixel", "blob"] = "pixel"
    blob_min_dir_var: float = 1.0
    blob_min_speed: float = 0.2
    blob_min_pixels: int = 5
    otsu_passes: int = 1
    lk_window: int = 7
    lk_weighting: Literal["box", "gaussian"] = "gaussian"
    lk_levels: int = 1
    lk_iterations: int = 1
    lk_min_eigenvalue: float = 1e-4
    spots: SpotsConfig = field(default_factory=SpotsConfig)
    # ir-learned, overlay, radiometric evidence (docs/notes/infrared.md; not in the thesis)
    learned_model: str = ""
    learned_threshold: float = -1.0
    overlay: Literal["auto", "on", "off"] = "auto"
    counts_to_kelvin: tuple[float, ...] = ()
    context_test: Literal["or", "gate", "off"] = "or"
    context_k: float = 3.0
    context_min_delta_k: float = 10.0
    context_min_valid: float = 0.25

    def check(self) -> None:
        if len(self.celsius_range) != 2 or not self.celsius_range[0] < self.celsius_range[1]:
            raise ValueError(f"ir.celsius_range must be [lo, hi] with lo < hi, "
                             f"got {list(self.celsius_range)}")
        if self.counts_range and (len(self.counts_range) != 2
                                  or not self.counts_range[0] < self.counts_range[1]):
            raise ValueError(f"ir.counts_range must be [] or [lo, hi] with lo < hi, "
                             f"got {list(self.counts_range)}")
        if not 2 <= self.otsu_levels <= 256:
            raise ValueError(f"ir.otsu_levels must be in [2, 256], got {self.otsu_levels}")
        if self.rule not in _RULES:
            raise ValueError(f"ir.rule must be one of {_RULES}, got {self.rule!r}")
        if self.scope not in _SCOPES:
            raise ValueError(f"ir.scope must be one of {_SCOPES}, got {self.scope!r}")
        if self.flow_input not in _FLOW_INPUTS:
            raise ValueError(f"ir.flow_input must be one of {_FLOW_INPUTS}, "
                             f"got {self.flow_input!r}")
        if self.decision not in ("pixel", "blob"):
            raise ValueError(f"ir.decision must be 'pixel' or 'blob', got {self.decision!r}")
        if self.otsu_passes < 1:
            raise ValueError(f"ir.otsu_passes must be ≥ 1, got {self.otsu_passes}")
        if self.lk_weighting not in ("box", "gaussian"):
            raise ValueError(f"ir.lk_weighting must be box or gaussian, got {self.lk_weighting!r}")
        if self.lk_window < 3 or self.lk_window % 2 == 0:
            raise ValueError(f"ir.lk_window must be odd and ≥ 3, got {self.lk_window}")
        if self.lk_levels < 1 or self.lk_iterations < 1:
            raise ValueError("ir.lk_levels and ir.lk_iterations must be ≥ 1")
        if not self.lk_min_eigenvalue > 0:
            raise ValueError(f"ir.lk_min_eigenvalue must be positive, "
                             f"got {self.lk_min_eigenvalue}")
        if self.context_test not in ("off", "gate", "or"):
            raise ValueError(f"ir.context_test must be off, gate or or, "
                             f"got {self.context_test!r}")
        if self.overlay not in ("auto", "on", "off"):
            raise ValueError(f"ir.overlay must be auto, on or off, got {self.overlay!r}")
        if self.counts_to_kelvin and (len(self.counts_to_kelvin) != 2
                                      or not self.counts_to_kelvin[0] > 0):
            raise ValueError(f"ir.counts_to_kelvin must be [] or [gain > 0, offset], "
                             f"got {list(self.counts_to_kelvin)}")
        if not 0 < self.context_min_valid <= 1 or self.context_k < 0 \
                or self.context_min_delta_k < 0:
            raise ValueError("ir.context_k and ir.context_min_delta_k must be ≥ 0 and "
                             "ir.context_min_valid in (0, 1]")


SPOT_KEYS: dict[str, str] = {f"spot_{f}": f"spots.{f}" for f in (
    "prominence", "extent", "radii", "min_area", "history", "min_flicker", "motion", "grow",
    "grow_max", "grow_fraction", "grow_spread", "grow_scale", "grow_summit")}
"""Flat ``[ir] spot_*`` keys of earlier releases → their key under ``[ir]`` now."""

IRConfig.ALIASES = SPOT_KEYS
