"""Method ``fusion`` (spec §6): visible candidate ∧ IR fire mask in the IR image plane.

Per frame (``Frame.image`` = visible RGB, ``Frame.ir`` = the paired thermal frame):

1. the visible candidate mask = the final mask of ``config.fusion.visible_method`` (default
   ``colour``: flame-colour rule + opening) on ``Frame.image``;
2. warped into the IR plane with H of the calibration file (``cv2.warpPerspective``, nearest
   neighbour; ``s·q_IR = H·q_vis`` (55));
3. the IR mask = ``config.fusion.ir_mask``: ``fire`` (Otsu α ∧ LK motion rule (51)–(54), the
   ``ir`` candidate), ``hot`` (α only) or ``spots`` (the ``ir-plus`` candidate, this project's);
4. fused = warped visible ∧ IR (``fusion.combine = "pixel"``, thesis) — or, with ``"blob"``,
   every IR blob with a warped visible pixel within ``fusion.blob_tolerance`` px, kept whole
   (:func:`blobs_near`; not in the thesis) — then opening (25), blob counter, tracking, alarm.

Results are in the IR image plane: the result's frame shows the thermal intensity as grey RGB
(same index, time, name). Stages, all in the IR plane: ``visible`` (warped visible candidate),
``hot`` (α), ``ir`` (the IR mask used), ``fused`` (before opening), ``opening``.
The calibration's image sizes must match the frames (checked on every frame; a mismatch is an
:class:`~firesight.errors.InputError`).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..config import Config
from ..errors import ConfigError, InputError
from ..pipeline.detector import Detector, MaskTracker, Stopwatch
from ..register.calibration import Calibration, load_calibration
from ..types import Frame, FrameResult
from .ir import IRCore, thermal_frame
from .ir_plus import IRPlusDetector

__all__ = ["FusionDetector", "warp_mask", "fuse_masks", "blobs_near"]


def warp_mask(mask: np.ndarray, h: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A bool mask warped by H into an image of ``shape = (height, width)`` (nearest)."""
    out = cv2.warpPerspective(mask.view(np.uint8), np.asarray(h, np.float64),
                              (int(shape[1]), int(shape[0])), flags=cv2.INTER_NEAREST,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return out.astype(bool)


def fuse_masks(visible: np.ndarray, ir: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(warped visible, warped visible ∧ ir)`` with the result in ``ir``'s plane."""
    if visible.dtype != np.bool_ or ir.dtype != np.bool_:
        raise InputError("fusion masks", "expected bool masks")
    warped = warp_mask(visible, h, ir.shape)
    return warped, warped & ir


def blobs_near(ir: np.ndarray, visible: np.ndarray, tolerance: int) -> np.ndarray:
    """The connected blobs of ``ir`` (8-connected) that have a ``visible`` pixel within
    ``tolerance`` px (square neighbourhood), kept whole (``fusion.combine = "blob"``)."""
    near = visible
    if tolerance > 0 and visible.any():
        k = np.ones((2 * tolerance + 1, 2 * tolerance + 1), np.uint8)
        near = cv2.dilate(visible.view(np.uint8), k).astype(bool)
    n, lab = cv2.connectedComponents(ir.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    keep = np.zeros(n, bool)
    keep[lab[near & ir]] = True
    keep[0] = False
    return keep[lab]


class FusionDetector(Detector):
    """Method ``fusion`` (module docstring). ``calibration`` overrides
    ``config.fusion.calibration`` (a :class:`Calibration` object, e.g. in tests)."""

    name = "fusion"
    modality = "fusion"

    def __init__(self, config: Config | None = None, calibration: Calibration | None = None):
        from .registry import make_detector

        self.config = config or Config()
        fc = self.config.fusion
        if calibration is None:
            if not fc.calibration:
                raise ConfigError("fusion.calibration", "method fusion needs a calibration file "
                                  "(firesight detect --calib FILE; make one with "
                                  "`firesight calibrate`)")
            calibration = load_calibration(fc.calibration)
        self.calibration = calibration
        self.visible = make_detector(fc.visible_method, self.config)
        self.core = IRCore(self.config.ir, motion=fc.ir_mask == "fire")
        self.needs_motion = fc.ir_mask == "fire"
        self.spots = IRPlusDetector(self.config) if fc.ir_mask == "spots" else None
        self.tail = MaskTracker(self.config, "fire")

    def reset(self) -> None:
        self.visible.reset()
        self.core.reset()
        if self.spots is not None:
            self.spots.reset()
        self.tail.reset()

    def process(self, frame: Frame) -> FrameResult:
        if frame.ir is None:
            raise InputError(f"frame {frame.name!r}", "method fusion needs a paired thermal "
                             "frame (Frame.ir; firesight detect VISIBLE --ir THERMAL)")
        sw = Stopwatch()
        st = self.core(frame, sw)
        self.calibration.check_sizes(frame.shape, st.thermal.intensity.shape)
        vis = self.visible.process(frame).mask
        sw.lap("visible")
        if self.spots is not None:  # the ir-plus candidate, on the thermal image IRCore read
            ir_mask = self.spots.spot_stages(st.thermal, sw).candidate
        else:
            ir_mask = st.fire if self.config.fusion.ir_mask == "fire" else st.hot.alpha
        warped, fused = fuse_masks(vis, ir_mask, self.calibration.H)
        if self.config.fusion.combine == "blob":  # object-level fusion (FusionConfig.combine)
            fused = blobs_near(ir_mask, warped, self.config.fusion.blob_tolerance)
        sw.lap("fusion")
        out_frame = thermal_frame(frame, st.thermal.intensity, always=True)
        stages = {"visible": warped, "hot": st.hot.alpha, "ir": ir_mask, "fused": fused}
        return self.tail(out_frame, fused, sw, stages)
