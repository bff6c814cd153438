"""Lawnmower coverage (spec §9)."""

from __future__ import annotations

import numpy as np
import pytest

from firesight.errors import InputError
from firesight.uav.params import CameraParams
from firesight.uav.planner import Path, coverage, footprint_half_sizes, lawnmower
from firesight.uav.scene import Field

CAM = CameraParams()


def test_lab_lawnmower_tracks_are_1m_apart_and_cover_the_field():
    f = Field(0, 0, 4, 4)
    path = lawnmower(f, 1.0, 1.5, 0.3, start=(0.0, 0.0))
    w = path.waypoints
    assert np.allclose(w[0], [0, 0, 1.5])
    ys = sorted(set(np.round(w[1:, 1], 6)))
    assert np.allclose(ys, [0.5, 1.5, 2.5, 3.5])
    assert np.allclose(w[:, 2], 1.5)
    # alternating direction
    assert w[1, 0] < w[2, 0] and w[3, 0] > w[4, 0]
    ha, hl = footprint_half_sizes(1.5, CAM.focal_mm, CAM.sensor_w_mm, CAM.sensor_h_mm)
    assert ha == pytest.approx(1.0) and hl == pytest.approx(0.75)
    assert coverage(path, f, ha, hl) == 1.0


@pytest.mark.parametrize("width,height,spacing,alt", [(100, 100, 25, 25), (37, 23, 5, 6),
                                                       (10, 3, 1, 1)])
def test_lawnmower_covers_other_fields_when_spacing_fits_the_footprint(width, height, spacing,
                                                                        alt):
    f = Field(-5, 7, width, height)
    ha, hl = footprint_half_sizes(alt, CAM.focal_mm, CAM.sensor_w_mm, CAM.sensor_h_mm)
    assert spacing <= 2 * ha
    path = lawnmower(f, spacing, alt, 5.0)
    assert coverage(path, f, ha, hl) == 1.0


def test_too_wide_spacing_leaves_gaps():
    f = Field(0, 0, 20, 20)
    ha, hl = footprint_half_sizes(2.0, CAM.focal_mm, CAM.sensor_w_mm, CAM.sensor_h_mm)
    path = lawnmower(f, 4 * ha, 2.0, 1.0)
    assert coverage(path, f, ha, hl) < 0.9


def test_path_sampling_and_segments():
    p = Path(np.array([[0, 0, 1], [2, 0, 1], [2, 1, 1]], float), 0.5)
    assert p.length == pytest.approx(3.0)
    assert p.duration == pytest.approx(6.0)
    pos, vel = p.sample(2.5)
    assert np.allclose(pos, [2, 0.5, 1]) and np.allclose(vel, [0, 0.5, 0])
    assert p.segment(0.0) == 0 and p.segment(1.99) == 0 and p.segment(2.5) == 1
    assert p.segment(99) == 1
    pos, vel = p.sample(10)
    assert np.allclose(pos, [2, 1, 1]) and np.allclose(vel, 0)


def test_bad_path_input():
    with pytest.raises(InputError, match="spacing"):
        lawnmower(Field(), 0.0, 1.0, 1.0)
    with pytest.raises(InputError, match="speed"):
        Path(np.zeros((2, 3)), 0.0)
