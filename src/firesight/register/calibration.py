"""The calibration file: H (visible → IR) with both image sizes, as TOML.

::

    # firesight calibration (spec §6): s·q_IR = H·q_vis
    [homography]
    H = [[h11, h12, h13], [h21, h22, h23], [h31, h32, h33]]
    visible_size = [1920, 1080]   # width, height in pixels
    thermal_size = [160, 120]
    method = "dlt"
    points = 54
    rms_px = 0.52                 # in the thermal plane

A file made for other image sizes is refused (:meth:`Calibration.check_sizes`): a homography is
only valid for the pixel grids it was fitted on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError, InputError
from ..tomlfile import read_toml

__all__ = ["Calibration", "save_calibration", "load_calibration"]


@dataclass(frozen=True, eq=False)
class Calibration:
    """H (3×3, visible → IR) and the image sizes ``(width, height)`` it is valid for."""

    H: np.ndarray
    visible_size: tuple[int, int]
    thermal_size: tuple[int, int]
    method: str = ""
    points: int = 0
    rms_px: float = float("nan")

    def __post_init__(self) -> None:
        h = np.asarray(self.H, np.float64)
        if h.shape != (3, 3) or not np.isfinite(h).all():
            raise InputError("calibration H", f"expected a finite 3×3 matrix, got {h.shape}")
        if abs(np.linalg.det(h)) < 1e-15:
            raise InputError("calibration H", "matrix is singular")
        for name, size in (("visible_size", self.visible_size),
                           ("thermal_size", self.thermal_size)):
            if len(size) != 2 or min(size) <= 0:
                raise InputError(f"calibration {name}", f"expected [width, height], got {size}")

    def check_sizes(self, visible_shape: tuple[int, int], thermal_shape: tuple[int, int]) -> None:
        """Raise InputError unless the frames (``(height, width)`` shapes) match the file."""
        vs = (visible_shape[1], visible_shape[0])
        ts = (thermal_shape[1], thermal_shape[0])
        if tuple(vs) != tuple(self.visible_size):
            raise InputError("calibration", f"made for {self.visible_size[0]}x"
                             f"{self.visible_size[1]} visible frames, got {vs[0]}x{vs[1]}")
        if tuple(ts) != tuple(self.thermal_size):
            raise InputError("calibration", f"made for {self.thermal_size[0]}x"
                             f"{self.thermal_size[1]} thermal frames, got {ts[0]}x{ts[1]}")


def _fmt(x: float) -> str:
    return repr(float(x)) if math.isfinite(x) else "nan"


def save_calibration(path: str | Path, cal: Calibration) -> None:
    """Write ``cal`` as the TOML of the module docstring."""
    rows = ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]"
                     for row in np.asarray(cal.H, np.float64))
    text = (
        "# firesight calibration (spec §6): s·q_IR = H·q_vis\n"
        "[homography]\n"
        f"H = [{rows}]\n"
        f"visible_size = [{int(cal.visible_size[0])}, {int(cal.visible_size[1])}]\n"
        f"thermal_size = [{int(cal.thermal_size[0])}, {int(cal.thermal_size[1])}]\n"
        f'method = "{cal.method}"\n'
        f"points = {int(cal.points)}\n"
        f"rms_px = {_fmt(cal.rms_px)}\n"
    )
    Path(path).write_text(text, encoding="utf-8")


SHIPPED = ("flame3",)
"""Calibrations shipped as package data (``firesight/register/calibrations/<name>.toml``),
loadable by name: ``flame3`` = the FLAME 3 drone camera head (RGB 640×512 → thermal 640×512,
fitted from image content by ``firesight calibrate --content``; ``docs/notes/infrared.md``)."""


def load_calibration(path: str | Path) -> Calibration:
    """Read a calibration file (or a :data:`SHIPPED` name); ConfigError naming the key on a
    missing or malformed entry."""
    p = Path(path)
    if str(path) in SHIPPED and not p.exists():
        p = Path(__file__).with_name("calibrations") / f"{path}.toml"
    data = read_toml(p, "calibration")
    sec = data.get("homography")
    if not isinstance(sec, dict):
        raise ConfigError(f"{p}: homography", "missing [homography] table")
    for key in ("H", "visible_size", "thermal_size"):
        if key not in sec:
            raise ConfigError(f"{p}: homography.{key}", "missing")
    try:
        h = np.asarray(sec["H"], np.float64)
        vs = tuple(int(v) for v in sec["visible_size"])
        ts = tuple(int(v) for v in sec["thermal_size"])
        return Calibration(h, vs, ts, str(sec.get("method", "")), int(sec.get("points", 0)),
                           float(sec.get("rms_px", float("nan"))))
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{p}: homography", str(exc)) from None
