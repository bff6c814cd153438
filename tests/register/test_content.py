"""Content-based visible → thermal homography (``firesight calibrate --content``) and the
shipped FLAME 3 calibration."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from firesight.cli import main
from firesight.register.calibration import load_calibration
from firesight.register.content import (
    edge_correlation,
    edge_image,
    fit_content_homography,
    thermal_display,
)

from ..conftest import require_data


def _scene(rng: np.random.Generator, h: int = 200, w: int = 240) -> np.ndarray:
    img = np.full((h, w), 90, np.uint8)
    for _ in range(25):  # fields, roads: straight edges of many orientations
        x, y = rng.integers(0, w), rng.integers(0, h)
        cv2.rectangle(img, (int(x), int(y)), (int(x + rng.integers(15, 60)),
                                              int(y + rng.integers(15, 60))),
                      int(rng.integers(30, 220)), -1)
    return cv2.GaussianBlur(img, (0, 0), 1.0)


def test_recovers_a_known_homography_across_modalities(rng):
    h_true = np.array([[0.9, 0.02, 12.0], [-0.03, 0.88, 18.0], [1e-5, -2e-5, 1.0]])
    pairs_v, pairs_t = [], []
    for _ in range(2):
        vis = _scene(rng)
        th = cv2.warpPerspective(vis, h_true, (240, 200), borderMode=cv2.BORDER_REFLECT)
        th = (255 - th).astype(np.float32) * 0.1 + 20  # another band: inverted, °C-like
        th += rng.normal(0, 0.3, th.shape).astype(np.float32)
        pairs_v.append(vis)
        pairs_t.append(thermal_display(th))
    fit = fit_content_homography(pairs_v, pairs_t, zooms=(1.0, 1.15))
    pts = np.array([[40, 40], [200, 40], [40, 160], [200, 160], [120, 100]], np.float64)
    got = cv2.perspectiveTransform(pts[None], fit.H)[0]
    want = cv2.perspectiveTransform(pts[None], h_true)[0]
    assert np.abs(got - want).max() < 1.5
    assert fit.correlation > 0.5
    # the fitted H correlates better than the plain resize
    ve, te = edge_image(pairs_v[0]), edge_image(pairs_t[0])
    assert edge_correlation(fit.H, ve, te) > edge_correlation(np.eye(3), ve, te) + 0.2


def test_shipped_flame3_calibration_loads_by_name():
    cal = load_calibration("flame3")
    assert cal.visible_size == (640, 512) and cal.thermal_size == (640, 512)
    assert cal.method == "content-ecc"
    cal.check_sizes((512, 640), (512, 640))


@pytest.mark.realdata
@pytest.mark.slow
def test_calibrate_content_command_on_flame3(tmp_path, capsys):
    data = require_data("uav-rgb-thermal")
    out = tmp_path / "c.toml"
    assert main(["calibrate", "--content", str(data / "flame3-wilamette-00001"),
                 str(data / "flame3-sycan-00006"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "edge correlation per pair" in text
    cal = load_calibration(out)
    assert cal.method == "content-ecc" and cal.points == 2
    # the fit aligns the bands' edges better than the plain resize, over its pairs
    from firesight.ir.thermal import read_thermal

    fit, plain = [], []
    for name in ("flame3-wilamette-00001", "flame3-sycan-00006"):
        vis = cv2.imread(str(data / name / "rgb.jpg"), cv2.IMREAD_GRAYSCALE)
        th = thermal_display(read_thermal(data / name / "temperature_c.tiff"))
        ve, te = edge_image(vis), edge_image(th)
        fit.append(edge_correlation(cal.H, ve, te))
        plain.append(edge_correlation(np.eye(3), ve, te))
    assert np.mean(fit) > np.mean(plain)
