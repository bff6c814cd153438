"""Method ``ir-plus``: hot spots (spot score over rings, hysteresis extent), optional temporal
gates, still images, bad input, a FLAME-T camera sequence and the CLI end to end."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from firesight.cli import main
from firesight.config import Config, config_from_dict, with_settings
from firesight.errors import ConfigError, InputError
from firesight.ir.spots import annulus_max, grow_spots, hot_spots, spot_score
from firesight.ir.thermal import gray_to_rgb
from firesight.methods.ir_plus import IRPlusDetector
from firesight.methods.registry import make_detector
from firesight.types import Frame

FIRE = (slice(30, 34), slice(30, 34))  # 4×4 px fire
ROOF = (slice(60, 74), slice(70, 90))  # 14×20 px warm roof


def _with_ir(cfg: Config, **kw) -> Config:
    return with_settings(cfg, {"ir": kw})  # flat spot_* names: the old keys still work


def scene(n: int = 6, seed: int = 0, flicker: float = 25.0, fire: float = 220.0,
          roof: float = 72.0) -> list[np.ndarray]:
    """8-bit frames: textured background ≈ 50 ± 3, a dim steady warm roof (≈ +22 grey levels) and
    a small fire whose level flickers by ±``flicker``."""
    rng = np.random.default_rng(seed)
    bg = 50 + 3 * cv2.GaussianBlur(rng.standard_normal((100, 120)).astype(np.float32), (0, 0), 1)
    out = []
    for _ in range(n):
        img = bg + rng.normal(0, 1, bg.shape).astype(np.float32)
        img[ROOF] = roof + rng.normal(0, 1, img[ROOF].shape)
        img[FIRE] = fire + flicker * rng.uniform(-1, 1)
        out.append(np.clip(img, 0, 255).astype(np.uint8))
    return out


def _frames(imgs: list[np.ndarray]) -> list[Frame]:
    return [Frame(gray_to_rgb(a), k, k / 10, f"{k:03d}", "test", ir=a) for k, a in enumerate(imgs)]


def test_annulus_max_matches_brute_force(rng):
    a = rng.integers(0, 256, (23, 31)).astype(np.uint8)
    for r, r_out in ((1, 2), (2, 4), (3, 5), (4, 8)):
        p = np.pad(a, r_out, mode="edge")
        want = np.zeros_like(a)
        for dy in range(-r_out, r_out + 1):
            for dx in range(-r_out, r_out + 1):
                if max(abs(dx), abs(dy)) > r:
                    y, x = r_out + dy, r_out + dx
                    want = np.maximum(want, p[y:y + 23, x:x + 31])
        np.testing.assert_array_equal(annulus_max(a, r, r_out), want)


def test_spot_score_known_answer():
    a = np.full((40, 40), 50, np.uint8)
    a[18:21, 18:21] = 200  # 3×3 spot, 150 above everything around it
    s = spot_score(a, (1, 2, 4))
    assert (s[18:21, 18:21] == 150).all()
    assert s[19, 19] == 150 and s.sum() == 9 * 150  # nothing else stands out
    assert (spot_score(a, (1,))[18:21, 18:21] < 150).any()  # r = 1 alone: ring cuts the spot


def test_small_fire_kept_whole_dim_roof_dropped():
    a = scene(1)[0]
    sp = hot_spots(a)
    assert sp.mask[FIRE].all()  # the whole fire, not only its core
    assert not sp.mask[ROOF].any()  # +22 grey levels < prominence 30
    n, _ = cv2.connectedComponents(sp.mask.view(np.uint8))
    assert n == 2  # background + the fire
    assert hot_spots(a, prominence=15).mask[ROOF].any()  # a lower prominence takes the roof


def test_bright_patch_of_bright_terrain_is_not_a_spot_but_a_fire_in_it_is():
    # Otsu's situation on the Lepton frames: half the frame is bright terrain
    a = np.full((80, 100), 40, np.uint8)
    a[:, 50:] = 200
    a[30:36, 70:78] = 210  # a roof 10 levels above the bright terrain
    a[55:58, 60:63] = 255  # a fire inside the terrain
    sp = hot_spots(a)
    assert sp.mask[55:58, 60:63].all()
    assert not sp.mask[30:36, 70:78].any()
    assert sp.mask.sum() == 9


def test_detector_still_image_decides_by_spots_alone():
    a = scene(1)[0]
    for gates in ({}, {"spot_min_flicker": 5.0}, {"spot_motion": "incoherent"}):
        det = IRPlusDetector(_with_ir(Config(), **gates))
        res = det.process(_frames([a])[0])  # no history: the temporal gates have no evidence
        assert len(res.detections) == 1, gates
        d = res.detections[0]
        assert d.bbox == (30, 30, 4, 4) and d.area == 16
        assert d.features["spot_prominence"] >= 150 and "ir_flicker" not in d.features
        assert set(res.stages) >= {"spot_core", "spots", "candidate"}


def test_celsius_still_with_floor():
    temp = np.full((60, 60), 20.0, np.float32)
    temp[10:14, 10:14] = 400.0  # fire
    temp[40:44, 40:44] = 120.0  # hot exhaust: a spot (100 °C above its ground) but below 200 °C
    cfg = _with_ir(Config(), celsius_range=(0.0, 500.0))
    res = IRPlusDetector(cfg).process(Frame(gray_to_rgb(np.zeros((60, 60), np.uint8)), 0, 0.0,
                                            "t", "t", ir=temp))
    assert sorted(d.bbox for d in res.detections) == [(10, 10, 4, 4), (40, 40, 4, 4)]
    assert max(d.features["temp_max_c"] for d in res.detections) == pytest.approx(400.0)
    res = IRPlusDetector(_with_ir(cfg, min_temperature_c=200.0)).process(
        Frame(gray_to_rgb(np.zeros((60, 60), np.uint8)), 0, 0.0, "t", "t", ir=temp))
    assert [d.bbox for d in res.detections] == [(10, 10, 4, 4)]


def test_flicker_gate_keeps_flickering_fire_drops_steady_spot():
    flick = scene(8, flicker=25.0)
    steady = scene(8, seed=1, flicker=0.0)
    cfg = _with_ir(Config(), spot_min_flicker=4.0)
    for imgs, want in ((flick, 1), (steady, 0)):
        det = IRPlusDetector(cfg)
        res = [det.process(f) for f in _frames(imgs)]
        assert len(res[0].detections) == 1  # first frame: no evidence yet, spot decision only
        assert all(len(r.detections) == want for r in res[3:]), want
    det = IRPlusDetector(Config())  # default: no flicker gate, both kept, flicker reported
    res = [det.process(f) for f in _frames(steady)]
    assert all(len(r.detections) == 1 for r in res)
    assert res[-1].detections[0].features["ir_flicker"] < 1.0


def test_size_change_resets_history_and_tracks_persist_for_alarm():
    imgs = scene(7)
    det = make_detector("ir-plus", Config())
    assert det.name == "ir-plus" and det.modality == "thermal"
    res = [det.process(f) for f in _frames(imgs)]
    assert len({r.detections[0].track_id for r in res}) == 1
    assert res[-1].alarm  # 6 of 10 frames; the 16 px fire is above the lowered alarm min_area
    small = np.ascontiguousarray(imgs[0][:80, :100])
    r = det.process(Frame(gray_to_rgb(small), 8, 0.8, "s", "test", ir=small))
    assert len(r.detections) == 1 and "ir_flicker" not in r.detections[0].features


def test_bad_input():
    with pytest.raises(InputError, match="thermal intensity"):
        hot_spots(np.zeros((10, 10), np.float32))
    with pytest.raises(InputError, match="prominence"):
        hot_spots(np.zeros((10, 10), np.uint8), prominence=0)
    with pytest.raises(InputError, match="radii"):
        hot_spots(np.zeros((10, 10), np.uint8), radii=(0, 2))
    with pytest.raises(InputError, match="annulus"):
        annulus_max(np.zeros((10, 10), np.uint8), 3, 2)
    for key, value in (("extent", 0.0), ("prominence", -1.0), ("radii", []),
                       ("history", 1), ("motion", "lk")):
        with pytest.raises(ConfigError, match=f"ir.spots.{key}"):
            config_from_dict({"ir": {"spots": {key: value}}})
        with pytest.raises(ConfigError, match=f"ir.spots.{key}"):  # the old flat key
            config_from_dict({"ir": {f"spot_{key}": value}})
    det = IRPlusDetector()
    with pytest.raises(InputError):
        det.process(Frame(np.zeros((8, 8, 3), np.uint8), 0, 0.0, "x", "x",
                          ir=np.zeros((8, 8, 2), np.uint8)))


def test_cli_detect_ir_plus_on_folder(tmp_path):
    folder = tmp_path / "th"
    folder.mkdir()
    for k, a in enumerate(scene(5)):
        cv2.imwrite(str(folder / f"{k:03d}.png"), a)
    out = tmp_path / "out"
    assert main(["detect", str(folder), "--method", "ir-plus", "--out", str(out),
                 "--save-masks", "--no-progress", "--no-video"]) == 0
    recs = [json.loads(x) for x in (out / "detections.jsonl").read_text().splitlines()]
    assert len(recs) == 5
    assert all(len(r["detections"]) == 1 for r in recs)  # the first frame too: no flow needed
    m = cv2.imread(str(out / "masks" / "004.png"), cv2.IMREAD_GRAYSCALE) > 0
    assert m[FIRE].all() and not m[ROOF].any() and m.sum() == 16


@pytest.mark.parametrize("method", ["ir", "ir-otsu", "ir-plus"])
def test_cli_reads_a_celsius_tiff_for_every_thermal_method(tmp_path, method, capsys):
    """A float °C TIFF is opened as thermal for every thermal method, not only ``ir``."""
    temp = np.full((40, 50), 20.0, np.float32)
    temp[10:14, 20:24] = 400.0
    path = tmp_path / "temperature_c.tiff"
    assert cv2.imwrite(str(path), temp)
    out = tmp_path / "out"
    assert main(["detect", str(path), "--method", method, "--out", str(out),
                 "--no-progress", "--no-video"]) == 0
    recs = [json.loads(x) for x in (out / "detections.jsonl").read_text().splitlines()]
    assert len(recs) == 1
    # ``ir`` has no motion evidence on a single still (and says so); the others find the square.
    assert len(recs[0]["detections"]) == (0 if method == "ir" else 1)
    assert ("no motion evidence" in capsys.readouterr().err) == (method == "ir")


def test_spot_grow_takes_a_fire_front_but_not_a_terrain_split():
    a = np.full((120, 160), 30, np.uint8)
    a[50:58, 30:130] = 120  # a fire front: an 8 × 100 px hot ridge (4 % of the frame)
    a[52:55, 70:73] = 250  # its hottest core
    frame = Frame(gray_to_rgb(a), 0, 0.0, "f", "t", ir=a)
    # spot_grow = "off" (the default before "relative"): only the hot core
    plain = IRPlusDetector(_with_ir(Config(), spot_grow="off")).process(frame)
    assert [d.area for d in plain.detections] == [9]
    grown = IRPlusDetector(_with_ir(Config(), spot_grow="hot")).process(frame)
    assert [d.bbox for d in grown.detections] == [(30, 50, 100, 8)]
    b = a.copy()
    b[:, 80:] = np.maximum(b[:, 80:], 120)  # now the hot object is half the frame (> 5 %)
    big = IRPlusDetector(_with_ir(Config(), spot_grow="hot")).process(
        Frame(gray_to_rgb(b), 0, 0.0, "f", "t", ir=b))
    assert [d.area for d in big.detections] == [9]


def _front(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A UAV still of a fire front: warm textured terrain ≈ 40 ± 2, a 300 × 50 px burning
    region (4.6 % of the 640 × 512 frame) at 90–150 grey levels rising towards a flaming line
    at 200–220 with three hotter cores at 255 (a ridge, not a spot: only the cores pass the
    ring test). Returns (A, truth = the burning region)."""
    rng = np.random.default_rng(seed)
    h, w = 512, 640
    a = 40 + 2 * rng.standard_normal((h, w))
    truth = np.zeros((h, w), bool)
    truth[200:250, 150:450] = True
    yy = np.arange(200, 250)[:, None]
    a[200:250, 150:450] = 90 + (yy - 200) + 10 * rng.standard_normal((50, 300))
    a[242:248, 150:450] = 200 + 20 * rng.random((6, 300))
    for x in (200, 300, 400):
        a[241:249, x:x + 8] = 255
    return np.clip(a, 0, 255).astype(np.uint8), truth


def test_fire_front_masked_as_a_whole_by_default():
    a, truth = _front()
    res = IRPlusDetector().process(Frame(gray_to_rgb(a), 0, 0.0, "f", "t", ir=a))
    tp = (res.mask & truth).sum()
    assert tp / truth.sum() > 0.99  # the whole burning region, not only the flaming line
    assert (res.mask & ~truth).sum() == 0  # and nothing of the terrain
    assert len(res.detections) == 1
    assert res.stages["spots"].sum() == res.mask.sum() > 5 * res.stages["spot_core"].sum()
    off = IRPlusDetector(_with_ir(Config(), spot_grow="off")).process(
        Frame(gray_to_rgb(a), 0, 0.0, "f", "t", ir=a))
    assert (off.mask & truth).sum() < 0.2 * truth.sum()  # the old default: the hot line only


def test_small_spot_kept_whole_by_the_default_growth():
    a = scene(1)[0]
    sp = hot_spots(a)
    grown = grow_spots(a, sp.mask)
    np.testing.assert_array_equal(grown, sp.mask)  # nothing around the 4×4 fire is hot enough
    res = IRPlusDetector().process(_frames([a])[0])
    assert [d.bbox for d in res.detections] == [(30, 30, 4, 4)]


def test_growth_does_not_enter_a_bright_terrain_split():
    # a fire on bright terrain next to dark sky: the terrain is far hotter than the local
    # background but the fire is its summit only by a spot's margin; the terrain region also
    # covers > spot_grow_max of the frame
    a = np.full((120, 160), 40, np.uint8)
    a[:, 80:] = 200
    a[60:63, 100:103] = 255
    sp = hot_spots(a)
    assert sp.mask.sum() == 9
    np.testing.assert_array_equal(grow_spots(a, sp.mask), sp.mask)
    # a small warm patch of textured terrain next to a fire (the Lepton's case): the level is at
    # least spread·D above the background, so the patch (within the terrain's texture) stays out
    rng = np.random.default_rng(3)
    n = cv2.GaussianBlur(rng.standard_normal((120, 160)), (0, 0), 2)
    b = np.clip(170 + 12 * n / n.std(), 0, 255).astype(np.uint8)  # terrain 170 ± 12
    b[58:61, 78:81] = 255
    b[61:70, 75:90] = np.maximum(b[61:70, 75:90], 185)  # a warm patch touching the fire
    sp = hot_spots(b)
    assert sp.mask[58:61, 78:81].all()
    assert not grow_spots(b, sp.mask)[61:70, 75:90].any()
    assert grow_spots(b, sp.mask, spread=0)[61:70, 75:90].all()  # without the texture floor


def test_grow_dim_spot_next_to_a_hotter_one_keeps_its_extent():
    # summit rule: a spot grows only into a region whose hottest pixel is its own peak
    a = np.full((200, 300), 20, np.uint8)
    a[40:60, 10:90] = 60  # a warm band linking both (2.7 % of the frame)
    a[48:51, 20:23] = 110  # a dim spot (grown alone its level would take the band)
    a[48:51, 70:73] = 250  # the hot spot
    sp = hot_spots(a)
    grown = grow_spots(a, sp.mask)
    assert grown[40:60, 10:90].all()  # the hot spot's region (level 20 + 0.14·230 ≈ 52)
    lone = sp.mask.copy()
    lone[48:51, 70:73] = False  # seed the dim spot alone: its region holds a hotter pixel
    np.testing.assert_array_equal(grow_spots(a, lone, summit="image"), lone)
    assert grow_spots(a, lone, summit="spots")[40:60, 10:90].all()  # no hotter *spot* there
    assert grow_spots(a, sp.mask, summit="off")[40:60, 10:90].all()
    # a hot plateau too wide to be a spot (no core of its own) does not stop the growth of the
    # spots around it under the default summit = "spots", but does under "image"
    b = np.full((200, 300), 20, np.uint8)
    b[40:60, 10:90] = 60
    b[48:51, 20:23] = 250  # a spot
    b[40:60, 50:90] = 255  # a saturated plateau 20 × 40 px (ring r ≤ 16 is inside it)
    sp = hot_spots(b)
    assert not sp.core[40:60, 55:85].any()
    assert grow_spots(b, sp.mask)[40:60, 10:90].all()
    assert not grow_spots(b, sp.mask, summit="image")[40:60, 55:85].any()


def test_grow_bad_input():
    for key, value in (("grow", "otsu"), ("grow_fraction", 1.0),
                       ("grow_spread", -1.0), ("grow_scale", 4)):
        with pytest.raises(ConfigError, match=f"ir.spots.{key}"):
            config_from_dict({"ir": {"spots": {key: value}}})
