"""``registration-board``: the chessboard found automatically on real visible + thermal pairs,
scored against the hand-clicked corners (``docs/notes/infrared.md``, "Registration").

Data: ``registration/<pair>/`` with ``visible.png``, ``thermal.png`` and
``correspondences.json`` (the 54 clicked corners of the 9×6 board in both images). Per pair:
whether each detector finds the board in each band — ``opencv``
(:func:`~firesight.register.homography.find_pattern`, the ``--pattern-detector opencv`` mode)
and ``lattice`` (:func:`~firesight.register.lattice.find_board_lattice`) — and, where the
lattice detector finds both, the H it gives (:func:`~firesight.register.lattice.
fit_homography_board`) scored on the *clicked* corners: the mean/max transfer error back into
the visible plane through H⁻¹ (the measure of ``registration-cv``'s ``all_mean_vis_px``, whose
own all-corner DLT on the clicks is printed beside it as ``clicked_dlt_vis_px``), and the mean
distance of the detected corners to the clicked ones in each image. ``self_dlt_ir_px`` /
``clicked_dlt_ir_px``: how well one homography fits each corner set itself (mean thermal-plane
residual of the DLT on the detected / on the clicked corners; lens distortion and picking noise
both raise it).

The clicked thermal corners were picked on the 160×120 image shown enlarged ×8
(``cv2.resize``, bilinear) and stored as ``click·8``; in pixel-centre coordinates the point under
display pixel x is ``(x + 0.5)/8 − 0.5`` = stored/64 − 7/16 (``STEREO_FILES/
stero_anual_annotation.py`` of the source repository). ``--thermal-click-offset`` (default
0.4375) applies that shift to the clicked thermal corners for the ``_centre`` columns; the plain
columns use the file as it is.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from ...errors import FiresightError, SourceError
from ...register.homography import find_pattern, fit_homography_dlt, transfer_errors
from ...register.lattice import fit_homography_board
from . import Protocol
from .registration import read_correspondences

__all__ = ["evaluate_board_pair", "PROTOCOL"]


def _read(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise SourceError(str(path), "not a readable image")
    return img


def _found(image: np.ndarray) -> bool:
    try:
        find_pattern(image, (9, 6))
    except FiresightError:
        return False
    return True


def evaluate_board_pair(pair: Path, thermal_click_offset: float = 0.4375,
                        opencv: bool = True) -> dict[str, object]:
    """One pair's row of the protocol (module docstring)."""
    vis_img, th_img = _read(pair / "visible.png"), _read(pair / "thermal.png")
    vis, th = read_correspondences(pair)
    row: dict[str, object] = {"pair": pair.name}
    if opencv:
        row["opencv_visible"] = _found(vis_img)
        row["opencv_thermal"] = _found(th_img)
    h_click = fit_homography_dlt(vis, th)
    row["clicked_dlt_vis_px"] = float(transfer_errors(np.linalg.inv(h_click), th, vis).mean())
    row["clicked_dlt_ir_px"] = float(transfer_errors(h_click, vis, th).mean())
    try:
        fit, bv, bt = fit_homography_board(vis_img, th_img, (9, 6),
                                           names=(str(pair / "visible.png"),
                                                  str(pair / "thermal.png")))
    except FiresightError as exc:
        row.update(lattice_visible=None, lattice_thermal=None, error=str(exc))
        return row
    th_c = th - thermal_click_offset
    hinv = np.linalg.inv(fit.H)
    e_raw = transfer_errors(hinv, th, vis)
    e_c = transfer_errors(hinv, th_c, vis)

    def corner_dist(det: np.ndarray, clicks: np.ndarray) -> float:
        # the clicks run along the board from either end: the nearer labelling
        return float(min(np.linalg.norm(d - clicks, axis=1).mean() for d in (det, det[::-1])))

    row.update(
        lattice_visible=bv.found, lattice_thermal=bt.found,
        vis_mean_px=float(e_raw.mean()), vis_max_px=float(e_raw.max()),
        vis_mean_px_centre=float(e_c.mean()), vis_max_px_centre=float(e_c.max()),
        ir_mean_px_centre=float(transfer_errors(fit.H, vis, th_c).mean()),
        corners_vis_px=corner_dist(bv.corners, vis),
        corners_ir_px_centre=corner_dist(fit.dst, th_c),
        self_dlt_ir_px=float(fit.errors.mean()),
        warm_squares="light" if not np.array_equal(fit.dst, bt.corners) else "dark",
    )
    return row


def run(args: argparse.Namespace) -> int:
    rows = []
    for pair in args.pairs:
        r = evaluate_board_pair(Path(pair), args.thermal_click_offset, not args.no_opencv)
        rows.append(r)
        print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()}))
    ok = [r for r in rows if r.get("lattice_visible") is not None]
    summary: dict[str, object] = {"pairs": len(rows), "lattice_both": len(ok)}
    if not args.no_opencv:
        summary["opencv_visible"] = sum(bool(r["opencv_visible"]) for r in rows)
        summary["opencv_thermal"] = sum(bool(r["opencv_thermal"]) for r in rows)
        summary["opencv_both"] = sum(bool(r["opencv_visible"] and r["opencv_thermal"])
                                     for r in rows)
    for key in ("vis_mean_px", "vis_mean_px_centre", "clicked_dlt_vis_px"):
        vals = [float(r[key]) for r in ok]  # type: ignore[arg-type]
        summary[f"mean_{key}"] = round(float(np.mean(vals)), 3) if vals else None
    print(json.dumps(summary))
    return 0


def _add(p: argparse.ArgumentParser) -> None:
    p.add_argument("pairs", nargs="+", help="registration/<pair> folders")
    p.add_argument("--thermal-click-offset", type=float, default=0.4375, metavar="PX",
                   help="shift of the clicked thermal corners to pixel-centre coordinates for "
                   "the _centre columns (default 0.4375 = 7/16: clicks on a ×8 display)")
    p.add_argument("--no-opencv", action="store_true",
                   help="skip the OpenCV chessboard detectors (faster)")


PROTOCOL = Protocol("registration-board",
                    "registration pairs: chessboard found automatically (opencv vs lattice) "
                    "and its H scored on the clicked corners", _add, run, __doc__ or "")
