"""Thermal input: normalisation of every kind, palette inversion, sources, pairing errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from firesight.errors import InputError, SourceError
from firesight.io.sources import FolderSource
from firesight.ir.thermal import (
    PairedSource,
    ThermalSource,
    palette_to_intensity,
    read_thermal,
    to_intensity,
)
from tests.conftest import require_data


def test_gray8_is_used_as_is():
    a = np.arange(256, dtype=np.uint8).reshape(16, 16)
    th = to_intensity(a)
    assert th.kind == "gray8" and th.temperature_c is None
    np.testing.assert_array_equal(th.intensity, a)
    rgb = np.repeat(a[:, :, None], 3, 2)
    assert to_intensity(rgb).kind == "gray8"


def test_counts_min_max_and_fixed_range():
    c = np.array([[2700, 5000], [8000, 11000]], np.uint16)
    th = to_intensity(c)
    assert th.kind == "counts"
    assert th.intensity.min() == 0 and th.intensity.max() == 255
    fixed = to_intensity(c, counts_range=(2000.0, 12000.0)).intensity
    want = np.floor((c - 2000.0) / 10000 * 255 + 0.5).astype(np.uint8)
    np.testing.assert_array_equal(fixed, want)


def test_celsius_maps_range_and_keeps_temperature():
    t = np.array([[-40.0, 0.0], [250.0, 900.0]], np.float32)
    th = to_intensity(t, celsius_range=(0.0, 500.0))
    assert th.kind == "celsius"
    np.testing.assert_array_equal(th.intensity, [[0, 0], [128, 255]])
    np.testing.assert_array_equal(th.temperature_c, t)
    with pytest.raises(InputError, match="NaN"):
        to_intensity(np.array([[np.nan, 1.0]], np.float32))


@pytest.mark.parametrize("palette", ["inferno", "jet", "hot"])
def test_palette_inversion_round_trip(palette):
    ramp = np.tile(np.arange(256, dtype=np.uint8), (8, 1))
    from firesight.ir.thermal import PALETTES

    bgr = cv2.applyColorMap(ramp, PALETTES[palette])
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    back, chosen = palette_to_intensity(rgb, "auto")
    assert chosen == palette
    # the 32³ quantisation costs a few levels where a palette changes slowly
    assert np.abs(back.astype(int) - ramp).mean() < 3
    assert to_intensity(rgb, palette=palette).kind == "colormap"


def test_bad_inputs():
    with pytest.raises(InputError):
        to_intensity(np.zeros((4, 4), bool))
    with pytest.raises(InputError):
        to_intensity(np.zeros((4, 4, 3), np.float32))
    with pytest.raises(InputError, match="palette"):
        palette_to_intensity(np.zeros((4, 4, 3), np.uint8), "nope")


def write_counts(folder, n, shape=(12, 16), start=1):
    folder.mkdir(parents=True, exist_ok=True)
    for k in range(n):
        img = np.full(shape, 3000 + 100 * k, np.uint16)
        img[2:5, 3:7] = 9000
        cv2.imwrite(str(folder / f"f_{k + start}.tiff"), img)


def test_thermal_source_reads_16_bit_folder(tmp_path):
    write_counts(tmp_path / "th", 3)
    src = ThermalSource(tmp_path / "th", fps=10)
    frames = list(src)
    assert len(src) == 3 and [f.name for f in frames] == ["f_1", "f_2", "f_3"]
    assert frames[0].ir.dtype == np.uint16 and frames[0].ir[3, 4] == 9000
    assert frames[2].t == pytest.approx(0.2)
    assert frames[0].image.shape == (12, 16, 3)
    cv2.imwrite(str(tmp_path / "th" / "f_9.tiff"), np.zeros((5, 5), np.uint16))
    # another camera's size: yielded as is (the run loop starts a new sequence there)
    assert [f.ir.shape for f in ThermalSource(tmp_path / "th")][-1] == (5, 5)
    with pytest.raises(SourceError, match="no such"):
        ThermalSource(tmp_path / "missing")


def _visible_folder(folder, n):
    folder.mkdir(parents=True)
    for k in range(n):
        cv2.imwrite(str(folder / f"{k:04d}.png"), np.full((20, 30, 3), 10 * k, np.uint8))


def test_paired_source_index_and_mismatched_lengths(tmp_path):
    _visible_folder(tmp_path / "vis", 3)
    write_counts(tmp_path / "th", 3)
    pair = PairedSource(FolderSource(tmp_path / "vis"), ThermalSource(tmp_path / "th"))
    frames = list(pair)
    assert len(frames) == 3 and frames[1].ir.dtype == np.uint16
    assert frames[1].image.shape == (20, 30, 3) and frames[1].ir.shape == (12, 16)
    write_counts(tmp_path / "th4", 4)
    with pytest.raises(SourceError, match="visible has 3 frames, thermal 4"):
        PairedSource(FolderSource(tmp_path / "vis"), ThermalSource(tmp_path / "th4"))


def test_paired_source_by_time(tmp_path):
    _visible_folder(tmp_path / "vis", 4)  # 25 fps: t = 0, .04, .08, .12
    write_counts(tmp_path / "th", 2)  # 12.5 fps: t = 0, .08
    vis = FolderSource(tmp_path / "vis", fps=25)
    th = ThermalSource(tmp_path / "th", fps=12.5)
    got = [int(f.ir[0, 0]) for f in PairedSource(vis, th, align="time", tolerance=0.05)]
    assert got == [3000, 3000, 3100, 3100]
    vis = FolderSource(tmp_path / "vis", fps=5)  # t up to 0.6 s: far past the thermal frames
    with pytest.raises(SourceError, match="visible frame 1"):
        list(PairedSource(vis, ThermalSource(tmp_path / "th", fps=12.5), align="time"))


@pytest.mark.realdata
def test_real_thermal_kinds():
    d = require_data("uav-rgb-thermal", "flame3-wilamette-00001")
    t = read_thermal(d / "temperature_c.tiff")
    assert t.dtype == np.float32 and t.shape == (512, 640)
    th = to_intensity(t)
    assert th.kind == "celsius" and th.temperature_c.max() > 100
    cm = read_thermal(d / "thermal.jpg")  # colour-mapped → intensity
    assert cm.dtype == np.uint8 and cm.shape == (512, 640)
    # the palette intensity ranks pixels like the radiometric temperature does
    r = np.corrcoef(cm.ravel().astype(float), t.ravel())[0, 1]
    assert r > 0.8
    raw = require_data("thermal-boxes", "flame-t-point-a", "raw16")
    counts = read_thermal(sorted(raw.iterdir())[0])
    assert counts.dtype == np.uint16 and to_intensity(counts).kind == "counts"
