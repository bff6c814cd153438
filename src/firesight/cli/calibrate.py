"""``firesight calibrate``: fit the visible → IR homography H (spec §6) and write the TOML file.

From a correspondences file (JSON ``{"visible_px": [[x, y], …], "thermal_px": [[x, y], …]}``,
same order; e.g. ``../shared/data/registration/*/correspondences.json``), from a chessboard
seen in a visible and a thermal image (``--pattern-visible IMG --pattern-thermal IMG``; with
``--pattern-detector lattice`` the board is found from the lattice of one square colour — the
warm squares of a heated board in the thermal image, the dark squares in the visible one,
:mod:`firesight.register.lattice` — instead of OpenCV's chessboard detectors; the board's two
180°-apart labellings are told apart by the camera mount, upright unless ``--mount-rotation
DEG``, not by the error: :func:`firesight.register.homography.fit_board_labelling`), or from
the content of ordinary scene pairs of a fixed camera head (``--content FOLDER…``: triplet
folders with ``rgb.*`` and ``temperature_c.tiff`` or ``thermal.*``, or folders of such;
edge-image ECC, :mod:`firesight.register.content`). Image
sizes come from ``--visible``/``--thermal`` images, from ``visible.png``/``thermal.png`` beside
the correspondences file, or from ``--visible-size``/``--thermal-size WxH``. Prints the
reprojection error (mean/max, in the thermal and the visible plane).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError, SourceError
from ..register.calibration import Calibration, save_calibration
from ..register.homography import (
    fit_homography_dlt,
    fit_homography_pattern,
    fit_homography_ransac,
    transfer_errors,
)
from ..register.lattice import fit_homography_board

__all__ = ["register", "calibrate", "read_correspondences"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate",
        help="fit the visible→IR homography from point pairs or a chessboard; write TOML",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("points", nargs="?", type=Path,
                   help="correspondences JSON (visible_px, thermal_px)")
    p.add_argument("--out", required=True, type=Path, help="calibration TOML to write")
    p.add_argument("--pattern-visible", type=Path, help="visible image of the chessboard")
    p.add_argument("--pattern-thermal", type=Path, help="thermal image of the chessboard")
    p.add_argument("--pattern", default="9x6", help="inner corners COLSxROWS (default 9x6)")
    p.add_argument("--pattern-detector", choices=["opencv", "lattice"], default="opencv",
                   help="how the board is found: opencv = cv2.findChessboardCorners/…SB "
                   "(default); lattice = the lattice of warm (thermal) / dark (visible) squares, "
                   "for heated boards that show as blobs in the thermal image")
    p.add_argument("--mount-rotation", type=float, default=0.0, metavar="DEG",
                   help="roll of the thermal camera relative to the visible one as mounted "
                   "(default 0: upright to each other; 180: one mounted upside down); picks "
                   "which of the board's two 180°-apart labellings is right")
    p.add_argument("--content", type=Path, nargs="+", metavar="FOLDER",
                   help="fit H from the image content of these visible+thermal pair folders "
                   "(rgb.* + temperature_c.tiff or thermal.*; a folder of such folders works)")
    p.add_argument("--visible", type=Path, help="a visible image (for its size)")
    p.add_argument("--thermal", type=Path, help="a thermal image (for its size)")
    p.add_argument("--visible-size", help="visible image size WxH")
    p.add_argument("--thermal-size", help="thermal image size WxH")
    p.add_argument("--ransac", type=float, metavar="PX",
                   help="fit with RANSAC, inlier threshold PX in the thermal plane "
                   "(default: plain DLT on all points)")
    p.set_defaults(func=calibrate)


def read_correspondences(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(visible N×2, thermal N×2)`` from a correspondences JSON file."""
    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise SourceError(str(path), f"cannot read: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(str(path), f"not valid JSON: {exc}") from None
    if not isinstance(data, dict) or "visible_px" not in data or "thermal_px" not in data:
        raise InputError(str(path), "expected keys 'visible_px' and 'thermal_px'")
    vis = np.asarray(data["visible_px"], np.float64)
    th = np.asarray(data["thermal_px"], np.float64)
    if vis.shape != th.shape:
        raise InputError(str(path), f"visible_px has shape {vis.shape}, thermal_px {th.shape}")
    return vis, th


def _size_of(image: Path | None, text: str | None, name: str) -> tuple[int, int] | None:
    if text:
        try:
            w, h = (int(v) for v in text.lower().split("x"))
        except ValueError:
            raise InputError(f"--{name}-size", f"expected WxH, got {text!r}") from None
        return w, h
    if image is not None:
        img = cv2.imread(str(image), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise SourceError(str(image), "not a readable image")
        return int(img.shape[1]), int(img.shape[0])
    return None


def calibrate(args: argparse.Namespace) -> int:
    vis_img, th_img = args.visible, args.thermal
    if args.content:
        return _calibrate_content(args)
    if args.pattern_visible or args.pattern_thermal:
        if not (args.pattern_visible and args.pattern_thermal):
            raise InputError("--pattern-visible/--pattern-thermal", "give both images")
        try:
            cols, rows = (int(v) for v in args.pattern.lower().split("x"))
        except ValueError:
            raise InputError("--pattern", f"expected COLSxROWS, got {args.pattern!r}") from None
        vi = cv2.imread(str(args.pattern_visible), cv2.IMREAD_GRAYSCALE)
        ti = cv2.imread(str(args.pattern_thermal), cv2.IMREAD_GRAYSCALE)
        if vi is None or ti is None:
            bad = args.pattern_visible if vi is None else args.pattern_thermal
            raise SourceError(str(bad), "not a readable image")
        if args.pattern_detector == "lattice":
            fit, bv, bt = fit_homography_board(
                vi, ti, (cols, rows), names=(str(args.pattern_visible), str(args.pattern_thermal)),
                mount_rotation_deg=args.mount_rotation)
            half = (cols + 1) * (rows + 1) // 2
            flipped = not np.array_equal(fit.dst, bt.corners)
            print(f"board found: visible {bv.found} of {half} dark squares "
                  f"({int(bv.refined.sum())} of {len(bv.corners)} corners refined), thermal "
                  f"{bt.found} of {half} warm squares; the warm squares are the visible image's "
                  f"{'light' if flipped else 'dark'} ones")
            method = "pattern-lattice"
        else:
            fit = fit_homography_pattern(vi, ti, (cols, rows), args.mount_rotation)
            method = "pattern"
        h, vis, th = fit.H, fit.src, fit.dst
        vis_img = vis_img or args.pattern_visible
        th_img = th_img or args.pattern_thermal
    elif args.points is not None:
        vis, th = read_correspondences(args.points)
        folder = args.points.parent
        if vis_img is None and (folder / "visible.png").is_file() and not args.visible_size:
            vis_img = folder / "visible.png"
        if th_img is None and (folder / "thermal.png").is_file() and not args.thermal_size:
            th_img = folder / "thermal.png"
        if args.ransac is not None:
            fit = fit_homography_ransac(vis, th, threshold=args.ransac)
            h, method = fit.H, "dlt-ransac"
            print(f"RANSAC: {int(fit.inliers.sum())} of {len(vis)} points are inliers")
        else:
            h, method = fit_homography_dlt(vis, th), "dlt"
    else:
        raise InputError("calibrate", "give a correspondences file or --pattern-visible and "
                         "--pattern-thermal")
    vsize = _size_of(vis_img, args.visible_size, "visible")
    tsize = _size_of(th_img, args.thermal_size, "thermal")
    if vsize is None or tsize is None:
        raise InputError("image sizes", "unknown: give --visible/--thermal images or "
                         "--visible-size/--thermal-size WxH")
    e_ir = transfer_errors(h, vis, th)
    e_vis = transfer_errors(np.linalg.inv(h), th, vis)
    rms = float(np.sqrt(np.mean(e_ir**2)))
    save_calibration(args.out, Calibration(h, vsize, tsize, method, len(vis), rms))
    print(f"H (visible {vsize[0]}x{vsize[1]} → thermal {tsize[0]}x{tsize[1]}) by {method} "
          f"from {len(vis)} points")
    print(f"reprojection error, thermal plane: mean {e_ir.mean():.3f} px, max {e_ir.max():.3f} px"
          f", rms {rms:.3f} px")
    print(f"reprojection error, visible plane: mean {e_vis.mean():.3f} px, "
          f"max {e_vis.max():.3f} px")
    print(f"wrote {args.out}")
    return 0


def _pair_folders(folders: list[Path]) -> list[Path]:
    out = []
    for f in folders:
        if not f.is_dir():
            raise SourceError(str(f), "not a folder")
        if any(f.glob("rgb.*")):
            out.append(f)
        else:
            out += sorted(d for d in f.iterdir() if d.is_dir() and any(d.glob("rgb.*")))
    if not out:
        raise InputError("--content", "no pair folders (with rgb.*) found")
    return out


def _calibrate_content(args: argparse.Namespace) -> int:
    from ..ir.thermal import read_thermal
    from ..register.content import fit_content_homography, thermal_display

    vis, th = [], []
    folders = _pair_folders(args.content)
    for f in folders:
        rgb = next(iter(sorted(f.glob("rgb.*"))))
        v = cv2.imread(str(rgb), cv2.IMREAD_GRAYSCALE)
        if v is None:
            raise SourceError(str(rgb), "not a readable image")
        temp = f / "temperature_c.tiff"
        if temp.is_file():
            t = thermal_display(read_thermal(temp))
        else:
            tj = next(iter(sorted(f.glob("thermal.*"))), None)
            if tj is None:
                raise SourceError(str(f), "no temperature_c.tiff or thermal.* image")
            t = thermal_display(read_thermal(tj).astype(np.float32))
        if vis and (v.shape != vis[0].shape or t.shape != th[0].shape):
            raise InputError(str(f), "all pairs of one camera head must share image sizes")
        vis.append(v)
        th.append(t)
    fit = fit_content_homography(vis, th)
    vsize = (vis[0].shape[1], vis[0].shape[0])
    tsize = (th[0].shape[1], th[0].shape[0])
    save_calibration(args.out, Calibration(fit.H, vsize, tsize, "content-ecc", len(vis)))
    print(f"H (visible {vsize[0]}x{vsize[1]} → thermal {tsize[0]}x{tsize[1]}) from the content "
          f"of {len(vis)} pairs (edge-image ECC; fitted on {folders[fit.source].name})")
    print("edge correlation per pair: " + ", ".join(
        f"{f.name} {c:.3f}" for f, c in zip(folders, fit.per_pair, strict=True))
          + f"; mean {fit.correlation:.3f}")
    print(f"wrote {args.out}")
    return 0
