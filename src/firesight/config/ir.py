"""The ``[ir]`` configuration section (spec §5): thermal normalisation, hot objects, the LK
motion rule, and the hot spots of ``ir-plus``."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["IRConfig"]

_RULES = ("literal", "circular")
_SCOPES = ("frame", "blob")
_FLOW_INPUTS = ("hot", "image")
_GROW = ("off", "hot", "relative")


@dataclass(frozen=True)
class IRConfig:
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

    Method ``ir-plus`` (hot spots, :mod:`firesight.ir.spots` and
    :mod:`firesight.methods.ir_plus`; not in the thesis; ``ir`` ignores these):
    ``spot_prominence`` — a spot's core is at least this many grey levels of A hotter than every
    pixel on a ring around it (30); ``spot_extent`` — its
    extent is the connected region scoring ≥ this fraction of the prominence (0.5);
    ``spot_radii`` — ring radii r (px; ring = r…2r) (1, 2, 4, 8, 16); ``spot_min_area`` — fewest
    pixels of a spot (2; replaces ``[blobs] min_area`` and the opening for this method);
    ``spot_history`` — frames over which a spot's flicker is measured (5); ``spot_min_flicker``
    — optional flicker gate in grey levels (0 = off); ``spot_motion`` — ``off`` or
    ``incoherent`` (also require the LK blob decision on the spots; measured, off by default);
    ``spot_grow`` — how far a spot extends: ``relative`` (default) grows it into the connected
    region hotter than the local background (median over ≈ 2·``spot_grow_scale`` px, 64) by
    ``spot_grow_fraction`` of the spot's own contrast (0.14) and by ``spot_grow_spread`` times
    the background's spread (median absolute deviation; 2.0), when that region covers at most
    ``spot_grow_max`` of the frame (0.05) and the spot is its summit (``spot_grow_summit``:
    ``spots`` — no hotter spot in it, default; ``image`` — no hotter pixel; ``off``); ``off`` —
    the spot's own hysteresis extent (the default before); ``hot`` — the whole Otsu hot object
    α (44)–(50) it lies in when that object covers at most ``spot_grow_max`` of the frame.
    For large fire fronts (UAV stills), which are ridges, not spots (``docs/notes/infrared.md``).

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

    celsius_range: tuple[float, float] = (0.0, 500.0)
    counts_range: tuple[float, ...] = ()
    palette: str = "auto"
    otsu_levels: int = 256
    min_temperature_c: float = float("-inf")
    rule: str = "literal"
    scope: str = "frame"
    flow_input: str = "hot"
    decision: str = "pixel"
    blob_min_dir_var: float = 1.0
    blob_min_speed: float = 0.2
    blob_min_pixels: int = 5
    otsu_passes: int = 1
    lk_window: int = 7
    lk_weighting: str = "gaussian"
    lk_levels: int = 1
    lk_iterations: int = 1
    lk_min_eigenvalue: float = 1e-4
    spot_prominence: float = 30.0
    spot_extent: float = 0.5
    spot_radii: tuple[int, ...] = (1, 2, 4, 8, 16)
    spot_min_area: int = 2
    spot_history: int = 5
    spot_min_flicker: float = 0.0
    spot_motion: str = "off"
    spot_grow: str = "relative"
    spot_grow_max: float = 0.05
    spot_grow_fraction: float = 0.14
    spot_grow_spread: float = 2.0
    spot_grow_scale: int = 64
    spot_grow_summit: str = "spots"
    # ir-learned, overlay, radiometric evidence (docs/notes/infrared.md; not in the thesis)
    learned_model: str = ""
    learned_threshold: float = -1.0
    overlay: str = "auto"
    counts_to_kelvin: tuple[float, ...] = ()
    context_test: str = "or"
    context_k: float = 3.0
    context_min_delta_k: float = 10.0
    context_min_valid: float = 0.25

    def __post_init__(self) -> None:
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
        if not self.spot_prominence > 0:
            raise ValueError(f"ir.spot_prominence must be positive, got {self.spot_prominence}")
        if not 0 < self.spot_extent <= 1:
            raise ValueError(f"ir.spot_extent must be in (0, 1], got {self.spot_extent}")
        if not self.spot_radii or any(int(r) != r or r < 1 for r in self.spot_radii):
            raise ValueError(f"ir.spot_radii must be a non-empty list of integers ≥ 1, "
                             f"got {list(self.spot_radii)}")
        if self.spot_min_area < 1:
            raise ValueError(f"ir.spot_min_area must be ≥ 1, got {self.spot_min_area}")
        if self.spot_history < 2:
            raise ValueError(f"ir.spot_history must be ≥ 2 frames, got {self.spot_history}")
        if self.spot_min_flicker < 0:
            raise ValueError(f"ir.spot_min_flicker must be ≥ 0, got {self.spot_min_flicker}")
        if self.spot_grow not in _GROW:
            raise ValueError(f"ir.spot_grow must be one of {_GROW}, got {self.spot_grow!r}")
        if not 0 < self.spot_grow_fraction < 1:
            raise ValueError(f"ir.spot_grow_fraction must be in (0, 1), "
                             f"got {self.spot_grow_fraction}")
        if self.spot_grow_spread < 0:
            raise ValueError(f"ir.spot_grow_spread must be ≥ 0, got {self.spot_grow_spread}")
        if self.spot_grow_summit not in ("image", "spots", "off"):
            raise ValueError(f"ir.spot_grow_summit must be image, spots or off, "
                             f"got {self.spot_grow_summit!r}")
        if self.spot_grow_scale < 8:
            raise ValueError(f"ir.spot_grow_scale must be ≥ 8 px, got {self.spot_grow_scale}")
        if not 0 < self.spot_grow_max <= 1:
            raise ValueError(f"ir.spot_grow_max must be in (0, 1], got {self.spot_grow_max}")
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
        if self.spot_motion not in ("off", "incoherent"):
            raise ValueError(f"ir.spot_motion must be 'off' or 'incoherent', "
                             f"got {self.spot_motion!r}")
