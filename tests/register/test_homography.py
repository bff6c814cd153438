"""Registration (55)–(56): DLT and RANSAC known answers, rotation homography, pattern pairs,
calibration files, bad input, and the real checkerboard pairs."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from firesight.cli import main
from firesight.errors import ConfigError, InputError
from firesight.register.calibration import Calibration, load_calibration, save_calibration
from firesight.register.homography import (
    apply_homography,
    board_rotation_deg,
    find_pattern,
    fit_board_labelling,
    fit_homography_dlt,
    fit_homography_pattern,
    fit_homography_ransac,
    homography_from_rotation,
    transfer_errors,
)
from tests.conftest import require_data

H_TRUE = np.array([[0.09, -0.006, -12.0], [0.003, 0.1, -11.0], [-7e-5, -8e-5, 1.0]])


def grid(n: int = 9, m: int = 6) -> np.ndarray:
    xs, ys = np.meshgrid(np.linspace(800, 1500, n), np.linspace(200, 600, m))
    return np.stack([xs.ravel(), ys.ravel()], 1)


def test_dlt_recovers_known_h_from_exact_points():
    src = grid()
    dst = apply_homography(H_TRUE, src)
    h = fit_homography_dlt(src, dst)
    np.testing.assert_allclose(h, H_TRUE, rtol=1e-7, atol=1e-10)
    four = fit_homography_dlt(src[[0, 8, 45, 53]], dst[[0, 8, 45, 53]])  # the minimal case
    np.testing.assert_allclose(four, H_TRUE, rtol=1e-6, atol=1e-9)


def test_dlt_with_noise_matches_opencv(rng):
    src = grid()
    dst = apply_homography(H_TRUE, src) + rng.normal(0, 0.3, (len(src), 2))
    h = fit_homography_dlt(src, dst)
    ref, _ = cv2.findHomography(src, dst, 0)
    dense = np.stack(np.meshgrid(np.linspace(800, 1500, 20), np.linspace(200, 600, 20)),
                     -1).reshape(-1, 2)
    truth = apply_homography(H_TRUE, dense)
    err = np.linalg.norm(apply_homography(h, dense) - truth, axis=1)
    err_cv = np.linalg.norm(apply_homography(ref, dense) - truth, axis=1)
    assert err.mean() < 0.2 and err.max() < 0.6
    assert err.mean() < 1.2 * err_cv.mean() + 0.01


def test_ransac_with_outliers(rng):
    src = grid()
    dst = apply_homography(H_TRUE, src) + rng.normal(0, 0.2, (len(src), 2))
    bad = rng.choice(len(src), 15, replace=False)
    dst[bad] += rng.uniform(5, 30, (15, 2)) * rng.choice([-1, 1], (15, 2))
    fit = fit_homography_ransac(src, dst, threshold=1.5)
    assert not fit.inliers[bad].any()
    assert fit.inliers.sum() == len(src) - 15
    good = np.setdiff1d(np.arange(len(src)), bad)
    assert transfer_errors(fit.H, src[good], apply_homography(H_TRUE, src[good])).max() < 0.5
    plain = fit_homography_dlt(src, dst)  # least squares is pulled away by the outliers
    assert transfer_errors(plain, src[good], apply_homography(H_TRUE, src[good])).mean() > 1.0


def test_homography_from_rotation_maps_rays():
    w_vis = np.array([[1400.0, 0, 960], [0, 1400, 540], [0, 0, 1]])
    w_ir = np.array([[150.0, 0, 80], [0, 150, 60], [0, 0, 1]])
    a = np.deg2rad(3.0)
    r = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    h = homography_from_rotation(w_vis, w_ir, r)
    rays = np.array([[0.1, -0.05, 1.0], [-0.2, 0.1, 1.0], [0.0, 0.0, 1.0]])
    q_vis = (w_vis @ rays.T).T
    q_ir = (w_ir @ r @ rays.T).T
    np.testing.assert_allclose(apply_homography(h, q_vis[:, :2] / q_vis[:, 2:]),
                               q_ir[:, :2] / q_ir[:, 2:], atol=1e-9)
    with pytest.raises(InputError, match="rotation"):
        homography_from_rotation(w_vis, w_ir, 2 * np.eye(3))


def test_bad_correspondences():
    src = grid()
    dst = apply_homography(H_TRUE, src)
    with pytest.raises(InputError, match="at least 4"):
        fit_homography_dlt(src[:3], dst[:3])
    line = np.stack([np.arange(6.0), 2 * np.arange(6.0) + 1], 1)
    with pytest.raises(InputError, match="collinear"):
        fit_homography_dlt(line, line)
    three_collinear = np.array([[0, 0], [1, 1], [2, 2], [0, 5.0]])
    with pytest.raises(InputError, match="degenerate"):
        fit_homography_dlt(three_collinear, apply_homography(H_TRUE, three_collinear))
    with pytest.raises(InputError, match="source points but"):
        fit_homography_dlt(src, dst[:-1])
    nan = src.copy()
    nan[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        fit_homography_ransac(nan, dst)


def test_calibration_file_round_trip_and_size_check(tmp_path):
    cal = Calibration(H_TRUE, (1920, 1080), (160, 120), "dlt", 54, 0.5)
    p = tmp_path / "cal.toml"
    save_calibration(p, cal)
    back = load_calibration(p)
    np.testing.assert_allclose(back.H, H_TRUE, rtol=1e-15)
    assert back.visible_size == (1920, 1080) and back.thermal_size == (160, 120)
    back.check_sizes((1080, 1920), (120, 160))
    with pytest.raises(InputError, match="made for 1920x1080 visible frames, got 1280x720"):
        back.check_sizes((720, 1280), (120, 160))
    with pytest.raises(InputError, match="thermal"):
        back.check_sizes((1080, 1920), (512, 640))
    (tmp_path / "bad.toml").write_text("[homography]\nH = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n")
    with pytest.raises(ConfigError, match="visible_size"):
        load_calibration(tmp_path / "bad.toml")
    with pytest.raises(ConfigError, match="cannot read"):
        load_calibration(tmp_path / "missing.toml")


def chessboard(cols: int = 10, rows: int = 7, sq: int = 40, margin: int = 60) -> np.ndarray:
    img = np.full((rows * sq + 2 * margin, cols * sq + 2 * margin), 255, np.uint8)
    for r in range(rows):
        for c in range(cols):
            if (r + c) % 2 == 0:
                y, x = margin + r * sq, margin + c * sq
                img[y:y + sq, x:x + sq] = 0
    return img


def test_pattern_pair_recovers_h():
    board = chessboard()
    s = np.array([[1.2, 0.05, 80], [-0.03, 1.15, 60], [1e-5, 2e-5, 1.0]])
    visible = cv2.warpPerspective(board, s, (800, 600), borderValue=255)
    h_true = np.array([[0.3, 0.01, 5.0], [-0.005, 0.31, 4.0], [0, 0, 1.0]])
    thermal = 255 - cv2.warpPerspective(visible, h_true, (260, 200), flags=cv2.INTER_AREA,
                                        borderValue=255)  # heated board: inverted
    fit = fit_homography_pattern(visible, thermal, (9, 6))
    pts = np.array([[300.0, 250], [500, 300], [400, 420]])
    np.testing.assert_allclose(apply_homography(fit.H, pts), apply_homography(h_true, pts),
                               atol=0.5)
    with pytest.raises(InputError, match="not found"):
        fit_homography_pattern(np.full((200, 200), 128, np.uint8), thermal)


def _board_pair(shift: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A rendered visible board and its inverted (heated) thermal view through a known H, the
    thermal board moved by a sub-pixel ``shift``-dependent offset."""
    board = chessboard()
    s = np.array([[1.2, 0.05, 80], [-0.03, 1.15, 60], [1e-5, 2e-5, 1.0]])
    visible = cv2.warpPerspective(board, s, (800, 600), borderValue=255)
    h_true = np.array([[0.3, 0.01, 5.0 + 0.37 * shift], [-0.005, 0.31, 4.0 + 0.21 * shift],
                       [0, 0, 1.0]])
    thermal = 255 - cv2.warpPerspective(visible, h_true, (260, 200), flags=cv2.INTER_AREA,
                                        borderValue=255)
    return visible, thermal, h_true


@pytest.mark.parametrize("shift", range(6))
def test_pattern_labelling_is_chosen_upright_not_by_error(shift):
    """Both corner orderings of the thermal board (as found, turned 180°) are exact homographies
    of a planar grid: their errors differ only by detection noise (here < 2 %), so the smaller
    error picks the 180°-turned H about half the time (shifts 1, 4, 5 with OpenCV 4.x before
    the fix). The upright rule recovers the true H in every case."""
    visible, thermal, h_true = _board_pair(shift)
    pv, pt = find_pattern(visible, (9, 6)), find_pattern(thermal, (9, 6))
    e = [transfer_errors(fit_homography_dlt(pv, c), pv, c).mean() for c in (pt, pt[::-1])]
    assert abs(e[0] - e[1]) < 0.02 * min(e)  # the error cannot tell the two apart
    fit = fit_homography_pattern(visible, thermal, (9, 6))
    pts = np.array([[300.0, 250], [500, 300], [400, 420]])
    np.testing.assert_allclose(apply_homography(fit.H, pts), apply_homography(h_true, pts),
                               atol=0.5)
    assert abs(board_rotation_deg(fit.H, pv.mean(0))) < 5.0


def test_pattern_mount_rotation_escape_hatch():
    """A thermal camera mounted upside down: ``mount_rotation_deg=180`` recovers the true H
    (turning the image by 180°); the default upright rule then keeps the other labelling."""
    visible, thermal, h_true = _board_pair(0)
    w, h = thermal.shape[1], thermal.shape[0]
    turn = np.array([[-1.0, 0, w - 1], [0, -1, h - 1], [0, 0, 1]])
    upside_down, h_turned = cv2.rotate(thermal, cv2.ROTATE_180), turn @ h_true
    pts = np.array([[300.0, 250], [500, 300], [400, 420]])
    fit = fit_homography_pattern(visible, upside_down, (9, 6), mount_rotation_deg=180.0)
    np.testing.assert_allclose(apply_homography(fit.H, pts), apply_homography(h_turned, pts),
                               atol=0.5)
    assert abs(abs(board_rotation_deg(fit.H, pts.mean(0))) - 180.0) < 5.0
    upright = fit_homography_pattern(visible, upside_down, (9, 6))  # wrong for this rig
    assert abs(board_rotation_deg(upright.H, pts.mean(0))) < 5.0
    assert np.abs(apply_homography(upright.H, pts) - apply_homography(h_turned, pts)).max() > 10
    with pytest.raises(InputError, match="mount_rotation_deg"):
        fit_homography_pattern(visible, thermal, (9, 6), mount_rotation_deg=float("nan"))


def test_calibrate_cli_pattern_mount_rotation(tmp_path):
    """End to end: ``firesight calibrate --pattern-visible/--pattern-thermal`` (OpenCV mode)
    writes the true H for an upright pair, and for an upside-down thermal camera with
    ``--mount-rotation 180``."""
    visible, thermal, h_true = _board_pair(1)  # a shift where the smaller error was wrong
    w, h = thermal.shape[1], thermal.shape[0]
    turn = np.array([[-1.0, 0, w - 1], [0, -1, h - 1], [0, 0, 1]])
    pts = np.array([[300.0, 250], [500, 300], [400, 420]])
    cv2.imwrite(str(tmp_path / "v.png"), visible)
    for name, img, truth, extra in (("t.png", thermal, h_true, []),
                                    ("u.png", cv2.rotate(thermal, cv2.ROTATE_180), turn @ h_true,
                                     ["--mount-rotation", "180"])):
        cv2.imwrite(str(tmp_path / name), img)
        out = tmp_path / f"{name}.toml"
        assert main(["calibrate", "--pattern-visible", str(tmp_path / "v.png"),
                     "--pattern-thermal", str(tmp_path / name), "--out", str(out), *extra]) == 0
        np.testing.assert_allclose(apply_homography(load_calibration(out).H, pts),
                                   apply_homography(truth, pts), atol=0.5)


@settings(max_examples=40, deadline=None)
@given(st.floats(-80, 80), st.floats(-180, 180), st.floats(0.05, 0.5),
       st.integers(0, 2**31 - 1), st.booleans())
def test_board_labelling_keeps_the_rotation_nearest_the_mount(theta, mount, scale, seed, rev):
    """Property: corners of a planar grid seen through a similarity turned by ``mount + theta``
    (|theta| < 90°) plus noise, given in either order, are relabelled so that H turns by
    ``mount + theta`` — the labelling nearest the mount rotation — whatever the errors say."""
    rng = np.random.default_rng(seed)
    src = grid() + rng.normal(0, 0.5, (54, 2))
    a = np.radians(mount + theta)
    c, s = np.cos(a) * scale, np.sin(a) * scale
    h = np.array([[c, -s, 80.0], [s, c, 60.0], [0, 0, 1]])
    dst = apply_homography(h, grid()) + rng.normal(0, 0.1, (54, 2))
    fit = fit_board_labelling(src, dst[::-1] if rev else dst, "pattern",
                              mount_rotation_deg=mount)
    np.testing.assert_allclose(fit.dst, dst)
    rot = board_rotation_deg(fit.H, src.mean(0))
    assert abs((rot - mount - theta + 180) % 360 - 180) < 5.0


def test_calibrate_cli_and_bad_points(tmp_path, capsys):
    src = grid()
    data = {"visible_px": src.tolist(), "thermal_px": apply_homography(H_TRUE, src).tolist()}
    (tmp_path / "c.json").write_text(json.dumps(data))
    out = tmp_path / "cal.toml"
    code = main(["calibrate", str(tmp_path / "c.json"), "--out", str(out),
                 "--visible-size", "1920x1080", "--thermal-size", "160x120"])
    assert code == 0
    assert "reprojection error, thermal plane: mean 0.000" in capsys.readouterr().out
    np.testing.assert_allclose(load_calibration(out).H, H_TRUE, rtol=1e-6, atol=1e-10)
    data = {"visible_px": src[:3].tolist(), "thermal_px": src[:3].tolist()}
    (tmp_path / "few.json").write_text(json.dumps(data))
    code = main(["calibrate", str(tmp_path / "few.json"), "--out", str(out),
                 "--visible-size", "1920x1080", "--thermal-size", "160x120"])
    assert code == 2 and "at least 4" in capsys.readouterr().err


@pytest.mark.realdata
def test_real_calibrate_cli_reads_sizes_from_pair(tmp_path, capsys):
    pair = require_data("registration", "fwi-checkerboard-01")
    out = tmp_path / "cal.toml"
    assert main(["calibrate", str(pair / "correspondences.json"), "--out", str(out)]) == 0
    cal = load_calibration(out)
    assert cal.visible_size == (1920, 1080) and cal.thermal_size == (160, 120)
    assert cal.points == 54 and cal.rms_px < 1.0
    assert "visible plane: mean" in capsys.readouterr().out


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_dlt_property_random_homographies(seed):
    """Any well-conditioned homography is recovered from exact correspondences. The draw is
    never degenerate: the four corners of the image are always among the points (no three
    collinear), the rest random; only homographies that send a point (near) to infinity are
    skipped (``assume``), so a fitter that refuses good data fails here."""
    rng = np.random.default_rng(seed)
    h = np.eye(3) + rng.normal(0, [[0.2, 0.2, 20], [0.2, 0.2, 20], [1e-4, 1e-4, 0]])
    corners = np.array([[0.0, 0.0], [640.0, 0.0], [640.0, 640.0], [0.0, 640.0]])
    src = np.vstack([corners, rng.uniform(0, 640, (int(rng.integers(0, 36)), 2))])
    dst = apply_homography(h, src)
    w = (src @ h[2, :2]) + h[2, 2]
    assume(np.isfinite(dst).all() and np.abs(dst).max() < 1e5 and np.abs(w).min() > 0.05)
    fit = fit_homography_dlt(src, dst)
    assert transfer_errors(fit, src, dst).max() < 1e-5 * max(1.0, np.abs(dst).max())
