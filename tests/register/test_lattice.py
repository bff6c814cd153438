"""Chessboard from the lattice of one square colour (register/lattice.py): known answers on
rendered boards (a dark-square visible board, a warm-square thermal blob lattice) with a known
homography, random homographies, the visible → thermal fit, typed errors naming the image, the
CLI mode, and the real heated-checkerboard pairs."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from firesight.cli import main
from firesight.errors import InputError
from firesight.eval.protocols.registration_board import evaluate_board_pair
from firesight.register.calibration import load_calibration
from firesight.register.homography import apply_homography
from firesight.register.lattice import find_board_lattice, fit_homography_board
from tests.conftest import require_data

SQUARES = (10, 7)  # a 9×6 inner-corner board


def board_h(scale: float, angle_deg: float, centre: tuple[float, float],
            persp: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Board (square units, origin at the board's outer corner) → image homography."""
    a = np.radians(angle_deg)
    c, s = np.cos(a), np.sin(a)
    to_mid = np.array([[1, 0, -SQUARES[0] / 2], [0, 1, -SQUARES[1] / 2], [0, 0, 1.0]])
    p = np.array([[1, 0, 0], [0, 1, 0], [persp[0], persp[1], 1.0]])
    rs = np.array([[scale * c, -scale * s, centre[0]], [scale * s, scale * c, centre[1]],
                   [0, 0, 1.0]])
    return rs @ p @ to_mid


def render(h: np.ndarray, size: tuple[int, int], band: str, warm_parity: int = 0,
           seed: int = 0) -> np.ndarray:
    """uint8 image of the board through ``h`` (4× supersampled). visible: dark squares
    ((c + r) even) on light ones, a paper margin of one square; thermal: the squares of
    ``warm_parity`` warm, blurred, on a cool board, low contrast and noisy like a Lepton."""
    ppu, margin, ss = 24, 1.0, 4
    cols, rows = SQUARES
    w, hh = int((cols + 2 * margin) * ppu), int((rows + 2 * margin) * ppu)
    u = (np.arange(w) + 0.5) / ppu - margin
    v = (np.arange(hh) + 0.5) / ppu - margin
    cc, rr = np.floor(u)[None, :], np.floor(v)[:, None]
    inside = (cc >= 0) & (cc < cols) & (rr >= 0) & (rr < rows)
    parity = (cc + rr) % 2
    rng = np.random.default_rng(seed)
    if band == "visible":
        board = np.where(inside, np.where(parity == 0, 30.0, 190.0), 235.0)
        bg = 60.0
    else:
        board = np.where(inside & (parity == warm_parity), 1.0, 0.0)
        bg = -0.3
    board = board.astype(np.float32)
    a = np.array([[1 / ppu, 0, 0.5 / ppu - margin], [0, 1 / ppu, 0.5 / ppu - margin], [0, 0, 1]])
    s = np.array([[ss, 0, (ss - 1) / 2], [0, ss, (ss - 1) / 2], [0, 0, 1.0]])
    big = cv2.warpPerspective(board, s @ h @ a, (size[0] * ss, size[1] * ss),
                              flags=cv2.INTER_LINEAR, borderValue=bg)
    img = cv2.resize(big, size, interpolation=cv2.INTER_AREA)
    texture = cv2.GaussianBlur(rng.normal(0, 1, (size[1], size[0])).astype(np.float32),
                               (0, 0), 3) * 20
    if band == "visible":
        img = img + 0.3 * texture * (img < 100) + rng.normal(0, 2.0, img.shape)
        return np.clip(img, 0, 255).astype(np.uint8)
    side = float(np.linalg.norm(apply_homography(h, np.array([[0, 0], [1, 0]]))[1]
                                - apply_homography(h, np.array([[0, 0]]))[0]))
    img = cv2.GaussianBlur(img, (0, 0), 0.2 * side)
    img = 9 + 5 * img + 0.05 * texture + rng.normal(0, 0.3, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def true_corners(h: np.ndarray) -> np.ndarray:
    cc, rr = np.meshgrid(np.arange(1, SQUARES[0]), np.arange(1, SQUARES[1]))
    return apply_homography(h, np.stack([cc.ravel(), rr.ravel()], 1).astype(np.float64))


H_VIS = board_h(52.0, 8.0, (640, 360), (0.012, -0.01))
H_IR = board_h(8.8, 6.0, (84, 58), (0.01, -0.012))


def test_known_answer_visible_board():
    img = render(H_VIS, (1280, 720), "visible")
    b = find_board_lattice(img, (9, 6), band="visible")
    assert b.found == 35 and b.refined.all()
    err = np.linalg.norm(b.corners - true_corners(H_VIS), axis=1)
    assert err.max() < 0.5, err.max()


def test_known_answer_thermal_blob_lattice():
    img = render(H_IR, (160, 120), "thermal")
    assert img.max() - np.median(img) < 10  # a few grey levels of contrast, as on the rig
    b = find_board_lattice(img, (9, 6), band="thermal")
    assert b.found == 35
    err = np.linalg.norm(b.corners - true_corners(H_IR), axis=1)
    assert err.max() < 0.5, err.max()
    # the convention: the blob colour sits in square (0, 0)
    assert ((b.squares.sum(1)) % 2 == 0).all()
    # radiometric input (°C as float32) and a colour visible image give the same corners
    celsius = find_board_lattice(20.0 + 0.1 * img.astype(np.float32), (9, 6), band="thermal")
    np.testing.assert_allclose(celsius.corners, b.corners, atol=1e-3)
    vis = render(H_VIS, (1280, 720), "visible")
    grey = find_board_lattice(vis, (9, 6), band="visible")
    colour = find_board_lattice(cv2.cvtColor(vis, cv2.COLOR_GRAY2BGR), (9, 6), band="visible")
    np.testing.assert_allclose(colour.corners, grey.corners, atol=0.05)


@settings(max_examples=15, deadline=None)
@given(st.floats(-180, 180), st.floats(8.0, 11.0), st.floats(-0.02, 0.02),
       st.floats(-0.02, 0.02), st.floats(-6, 6), st.floats(-6, 6), st.integers(0, 2**16))
def test_property_random_homographies_thermal(angle, scale, px, py, dx, dy, seed):
    """Any board pose that keeps the board (with its margin) in the frame is found, at any
    rotation, with the right labelling (the (0, 0) convention pins it: a wrong one is off by
    whole squares), its corners to < 0.3 px on average and < 0.75 px at worst (the outer
    corners are extrapolated from blobs on one side; 5 grey levels of contrast, noisy)."""
    h = board_h(scale, angle, (80 + dx, 60 + dy), (px, py))
    outline = apply_homography(h, np.array([[-1, -1], [11, -1], [11, 8], [-1, 8]], float))
    w = np.array([-1, -1, 11, 11]) * h[2, 0] + np.array([-1, 8, -1, 8]) * h[2, 1] + 1
    assume(w.min() > 0.2)
    assume(outline.min() > 2 and outline[:, 0].max() < 157 and outline[:, 1].max() < 117)
    img = render(h, (160, 120), "thermal", seed=seed)
    b = find_board_lattice(img, (9, 6), band="thermal")
    err = np.linalg.norm(b.corners - true_corners(h), axis=1)
    assert err.mean() < 0.3 and err.max() < 0.75, (err.mean(), err.max())


@settings(max_examples=5, deadline=None)
@given(st.floats(-180, 180), st.floats(40.0, 55.0), st.floats(-0.015, 0.015),
       st.integers(0, 2**16))
def test_property_random_homographies_visible(angle, scale, px, seed):
    h = board_h(scale, angle, (640, 360), (px, -px))
    outline = apply_homography(h, np.array([[-1, -1], [11, -1], [11, 8], [-1, 8]], float))
    assume(outline.min() > 2 and outline[:, 0].max() < 1277 and outline[:, 1].max() < 717)
    img = render(h, (1280, 720), "visible", seed=seed)
    b = find_board_lattice(img, (9, 6), band="visible")
    err = np.linalg.norm(b.corners - true_corners(h), axis=1)
    assert err.max() < 0.5, err.max()


@pytest.mark.parametrize("warm_parity", [0, 1])
def test_pair_fit_recovers_h_either_warm_colour(warm_parity):
    """H (visible → thermal) = H_IR·H_VIS⁻¹ whichever colour is warm: the 180° labelling of
    the thermal board is resolved by the upright rule, not by the colour."""
    vis = render(H_VIS, (1280, 720), "visible")
    ir = render(H_IR, (160, 120), "thermal", warm_parity=warm_parity)
    fit, bv, bt = fit_homography_board(vis, ir)
    h_true = H_IR @ np.linalg.inv(H_VIS)
    pts = true_corners(H_VIS)
    err = np.linalg.norm(apply_homography(fit.H, pts) - apply_homography(h_true, pts), axis=1)
    assert err.max() < 0.3, err.max()
    assert fit.method == "board-lattice" and len(fit.src) == 54
    assert np.array_equal(fit.dst, bt.corners) == (warm_parity == 0)


def test_not_found_is_a_typed_error_naming_the_image():
    flat = np.full((120, 160), 9, np.uint8)
    with pytest.raises(InputError, match="thermal.png: chessboard of 9×6 inner corners not found"):
        find_board_lattice(flat, (9, 6), band="thermal", name="thermal.png")
    noise = np.random.default_rng(0).integers(0, 255, (480, 640)).astype(np.uint8)
    with pytest.raises(InputError, match="noise.png"):
        find_board_lattice(noise, (9, 6), band="visible", name="noise.png")
    with pytest.raises(InputError, match="square board"):
        find_board_lattice(flat, (6, 6))
    with pytest.raises(InputError, match="band"):
        find_board_lattice(flat, band="radar")
    with pytest.raises(InputError, match="NaN"):
        find_board_lattice(np.full((120, 160), np.nan, np.float32))


def test_calibrate_cli_lattice_mode(tmp_path, capsys):
    vis = tmp_path / "vis.png"
    ir = tmp_path / "ir.png"
    cv2.imwrite(str(vis), render(H_VIS, (1280, 720), "visible"))
    cv2.imwrite(str(ir), render(H_IR, (160, 120), "thermal", warm_parity=1))
    out = tmp_path / "cal.toml"
    assert main(["calibrate", "--pattern-visible", str(vis), "--pattern-thermal", str(ir),
                 "--pattern-detector", "lattice", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "thermal 35 of 35 warm squares" in text and "visible image's light ones" in text
    cal = load_calibration(out)
    assert cal.method == "pattern-lattice" and cal.points == 54 and cal.rms_px < 0.3
    assert cal.visible_size == (1280, 720) and cal.thermal_size == (160, 120)
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((120, 160), 9, np.uint8))
    assert main(["calibrate", "--pattern-visible", str(vis), "--pattern-thermal", str(blank),
                 "--pattern-detector", "lattice", "--out", str(out)]) == 2
    assert f"{blank}: chessboard of 9×6 inner corners not found" in capsys.readouterr().err


# measured on the 8 pairs (firesight eval --protocol registration-board ../shared/data/
# registration/*): the board is found in every visible and thermal image (34–35 of the 35
# squares of a colour), and its H leaves 4.49–6.87 px mean visible-plane error on the clicked
# corners in pixel-centre coordinates (mean 5.53; with the clicks as stored 4.79–9.21, mean
# 6.36), against 3.40–5.72 (mean 4.42) for the DLT fitted on those same clicks
@pytest.mark.realdata
def test_real_heated_checkerboard_pairs():
    root = require_data("registration")
    pairs = sorted(p for p in root.iterdir() if (p / "thermal.png").is_file())
    assert len(pairs) == 8
    rows = [evaluate_board_pair(p, opencv=False) for p in pairs]
    for r in rows:
        assert r["lattice_visible"] is not None, r
        assert r["lattice_visible"] >= 32 and r["lattice_thermal"] >= 32, r
        assert r["vis_mean_px_centre"] < 8.0 and r["vis_mean_px"] < 11.0, r
        assert r["corners_vis_px"] < 3.0 and r["corners_ir_px_centre"] < 1.0, r
        assert r["warm_squares"] == "light", r  # one physical board: the same on every pair
    assert np.mean([r["vis_mean_px_centre"] for r in rows]) < 6.0
    assert np.mean([r["vis_mean_px"] for r in rows]) < 7.0


@pytest.mark.realdata
def test_real_calibrate_cli_lattice(tmp_path, capsys):
    d = require_data("registration", "fwi-checkerboard-09")
    out = tmp_path / "cal.toml"
    assert main(["calibrate", "--pattern-visible", str(d / "visible.png"), "--pattern-thermal",
                 str(d / "thermal.png"), "--pattern-detector", "lattice", "--out",
                 str(out)]) == 0
    cal = load_calibration(out)
    assert cal.method == "pattern-lattice" and cal.points == 54 and cal.rms_px < 0.5
    assert cal.visible_size == (1920, 1080) and cal.thermal_size == (160, 120)
