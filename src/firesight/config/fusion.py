"""The ``[fusion]`` configuration section (spec §6)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FusionConfig"]


@dataclass(frozen=True)
class FusionConfig:
    """Visible/IR fusion (method ``fusion``, spec §6).

    ``calibration``: path of the TOML calibration file holding H (visible → IR) and both image
    sizes (``firesight calibrate`` writes it; ``detect --calib`` sets this). ``visible_method``:
    the ``--method`` whose final mask is the visible candidate. ``ir_mask``: which IR mask the
    warped visible mask is intersected with — ``fire`` (Otsu ∧ LK motion rule, the ``ir``
    candidate, thesis), ``hot`` (Otsu α only; for single still frames, where no flow exists) or
    ``spots`` (the ``ir-plus`` candidate: hot spots and their grown extent; works on stills).
    ``combine``: ``pixel`` — fused = warped visible ∧ IR pixel by pixel (thesis (55)–(56));
    ``blob`` — each connected IR blob is kept whole when a warped visible candidate pixel lies
    within ``blob_tolerance`` px of it (object-level fusion: tolerant of residual registration
    error and of a visible detector that sees the flames but not the whole hot area; not in
    the thesis).
    """

    calibration: str = ""
    visible_method: str = "colour"
    ir_mask: str = "fire"
    combine: str = "pixel"
    blob_tolerance: int = 10

    def __post_init__(self) -> None:
        if self.combine not in ("pixel", "blob"):
            raise ValueError(f"fusion.combine must be 'pixel' or 'blob', got {self.combine!r}")
        if self.blob_tolerance < 0:
            raise ValueError(f"fusion.blob_tolerance must be ≥ 0, got {self.blob_tolerance}")
        if self.ir_mask not in ("fire", "hot", "spots"):
            raise ValueError(
                f"fusion.ir_mask must be 'fire', 'hot' or 'spots', got {self.ir_mask!r}"
            )
        if self.visible_method in ("fusion", "ir"):
            raise ValueError(f"fusion.visible_method cannot be {self.visible_method!r}")
