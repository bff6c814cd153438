"""Run time of the learned method: ONNX Runtime only, odd sizes, grey/RGBA, bad model files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from firesight.learned.model_file import DEFAULT_MODEL, FORMAT, ModelFileError, open_session
from firesight.learned.runtime import SegmentationModel, as_rgb, pad_to
from firesight.methods.registry import make_detector
from firesight.pipeline.detector import Stopwatch
from firesight.types import Frame


@pytest.fixture(scope="module")
def seg() -> SegmentationModel:
    return SegmentationModel()


def test_shipped_model_is_small_valid_and_documented(seg: SegmentationModel) -> None:
    assert DEFAULT_MODEL.stat().st_size <= 5_000_000
    assert seg.classes == ("fire", "smoke")
    card = json.loads(DEFAULT_MODEL.with_name("model_card.json").read_text())
    assert card["thresholds"] == seg.info.thresholds
    assert card["temperature"] == seg.info.temperature
    assert DEFAULT_MODEL.with_name("model_card.md").is_file()


@pytest.mark.parametrize("h,w", [(37, 53), (32, 32), (101, 257), (1, 1)])
def test_odd_sizes_are_padded(seg: SegmentationModel, h: int, w: int) -> None:
    rng = np.random.default_rng(h * w)
    p = seg.probabilities(rng.integers(0, 256, (h, w, 3), dtype=np.uint8))
    for m in p.maps.values():
        assert m.shape == (h, w) and m.dtype == np.float32
        assert np.isfinite(m).all() and m.min() >= 0 and m.max() <= 1


def test_padding_does_not_change_the_inside(seg: SegmentationModel) -> None:
    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, (64, 96, 3), dtype=np.uint8)
    a = seg.logits(img)
    b = seg.logits(pad_to(img, 32))
    assert a.shape == (2, 32, 48) and np.allclose(a, b, atol=1e-5)


def test_grey_and_rgba_inputs(seg: SegmentationModel) -> None:
    rng = np.random.default_rng(7)
    grey = rng.integers(0, 256, (45, 70), dtype=np.uint8)
    rgb = np.repeat(grey[..., None], 3, axis=2)
    pg, prgb = seg.probabilities(grey), seg.probabilities(rgb)
    assert np.array_equal(pg.maps["fire"], prgb.maps["fire"])
    assert np.array_equal(seg.logits(grey[..., None]), seg.logits(rgb))
    rgba = np.concatenate([rgb, np.full((45, 70, 1), 7, np.uint8)], axis=2)
    assert np.array_equal(seg.probabilities(rgba).maps["smoke"], prgb.maps["smoke"])
    with pytest.raises(Exception, match="image"):
        as_rgb(np.zeros((4, 4, 2), np.uint8))
    with pytest.raises(Exception, match="uint8"):
        as_rgb(np.zeros((4, 4, 3), np.float32))


def _patched(tmp_path: Path, old: bytes, new: bytes, name: str) -> Path:
    data = DEFAULT_MODEL.read_bytes()
    assert old in data and len(old) == len(new)
    p = tmp_path / name
    p.write_bytes(data.replace(old, new))
    return p


def test_missing_truncated_and_foreign_files_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.onnx"
    with pytest.raises(ModelFileError, match=r"nope\.onnx: model file not found"):
        open_session(missing)
    trunc = tmp_path / "trunc.onnx"
    trunc.write_bytes(DEFAULT_MODEL.read_bytes()[: DEFAULT_MODEL.stat().st_size // 2])
    with pytest.raises(ModelFileError, match=r"trunc\.onnx: not a complete ONNX model"):
        open_session(trunc)
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(ModelFileError, match=r"junk\.onnx"):
        SegmentationModel(junk)


def test_wrong_version_is_refused(tmp_path: Path) -> None:
    assert FORMAT.endswith("/1")
    p = _patched(tmp_path, FORMAT.encode(), FORMAT[:-1].encode() + b"9", "v9.onnx")
    with pytest.raises(ModelFileError, match=r"v9\.onnx: model format 'firesight-segmentation/9'"):
        open_session(p)


def test_wrong_input_size_and_channels_are_refused(tmp_path: Path) -> None:
    onnx = pytest.importorskip("onnx", reason="editing a model needs the onnx package (train "
                               "extra)")
    m = onnx.load(str(DEFAULT_MODEL))
    dims = m.graph.input[0].type.tensor_type.shape.dim
    dims[2].dim_value, dims[3].dim_value = 224, 224
    fixed = tmp_path / "fixed224.onnx"
    onnx.save(m, str(fixed))
    with pytest.raises(ModelFileError, match=r"fixed224\.onnx: input size fixed to 224×224"):
        open_session(fixed)
    m = onnx.load(str(DEFAULT_MODEL))
    m.graph.input[0].type.tensor_type.shape.dim[1].dim_value = 1
    grey = tmp_path / "one_channel.onnx"
    onnx.save(m, str(grey))
    with pytest.raises(ModelFileError, match=r"one_channel\.onnx"):
        open_session(grey)


def test_methods_run_through_the_shared_tail() -> None:
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (75, 131, 3), dtype=np.uint8)
    for name, kinds in (("learned", {"fire"}), ("learned-smoke", {"smoke"}),
                        ("learned-fire-smoke", {"fire", "smoke"})):
        det = make_detector(name)
        assert det.modality == "visible" and det.kind == sorted(kinds)[0] if len(kinds) == 1 \
            else det.kind == "fire"
        for k in range(3):
            r = det.process(Frame(img, k, k / 25, f"{k}"))
            assert r.mask.shape == (75, 131) and r.mask.dtype == np.bool_
            assert {"network", "probability", "blobs", "tracking"} <= set(r.timings)
            assert r.stages["score"].shape == (75, 131)
            assert all(d.kind in kinds and 0 <= d.score <= 1 for d in r.detections)
        det.reset()


def test_detection_score_is_the_mean_calibrated_probability() -> None:
    """Without the candidate verifier (with it: test_fire_verifier.py)."""
    from firesight.config import Config
    from firesight.config.presets import with_settings

    det = make_detector("learned", with_settings(Config(), {"learned": {"fire_verifier": "off"}}))
    det.thresholds["fire"] = 0.0  # everything is a candidate: one blob = the whole frame
    img = np.random.default_rng(0).integers(0, 256, (40, 60, 3), dtype=np.uint8)
    r = det.process(Frame(img, 0, 0.0, "0"))
    (d,) = r.detections
    assert d.area == 40 * 60
    assert d.score == pytest.approx(float(r.stages["score"].mean()), abs=1e-5)


def test_learned_motion_gates_on_video_only() -> None:
    from firesight.synth import render_clip

    clip = render_clip(n_frames=4, size=(96, 128), fire_start=0)
    det = make_detector("learned-motion")
    assert det.needs_motion and det.name == "learned-motion"
    results = [det.process(Frame(img, k, k / clip.fps, f"{k}")) for k, img in
               enumerate(clip.frames)]
    assert not results[0].detections and not results[0].mask.any()  # no previous frame
    for r in results:
        assert r.mask.shape == (96, 128)
        assert "motion" in r.stages and "colour" in r.stages
        # the gate only removes: the final mask lies inside the learned candidate mask
        assert not (r.mask & ~r.stages["colour"]).any()


def _score(img: np.ndarray, **learned) -> np.ndarray:
    """The ``learned`` detector's probability map (``stages["score"]``) of ``img`` with these
    ``[learned]`` settings."""
    from firesight.config import config_from_dict

    det = make_detector("learned", config_from_dict({"learned": learned}))
    return det.process(Frame(img, 0, 0.0, "0")).stages["score"]


def test_learned_section_sets_threshold_model_and_upscaling(tmp_path: Path) -> None:
    from firesight.config import config_from_dict
    from firesight.errors import ConfigError
    from firesight.learned.model_file import DEFAULT_MODEL

    img = np.random.default_rng(5).integers(0, 256, (60, 80, 3), dtype=np.uint8)
    frame = Frame(img, 0, 0.0, "0")
    base = make_detector("learned")
    own = make_detector("learned", config_from_dict({"learned": {"fire_threshold": 0.35}}))
    assert own.thresholds["fire"] == 0.35 != base.thresholds["fire"]
    r = own.process(frame)
    assert np.array_equal(r.stages["fire"], r.stages["score"] >= 0.3)
    # upscaling: the network sees 2× the frame, the maps come back at the frame size
    seg = base.model
    up = _score(img, upscale_below=100)
    assert up.shape == (60, 80)
    twice = seg.probabilities(img, ("fire",), scale=2).maps["fire"]
    assert np.allclose(up, twice)
    assert not np.allclose(twice, seg.probabilities(img, ("fire",)).maps["fire"])
    # a frame at/above the limit is not enlarged
    assert np.allclose(_score(img, upscale_below=80), base.process(frame).stages["score"])
    # a model path in the section is used (and a missing one names the file)
    copy = tmp_path / "copy.onnx"
    copy.write_bytes(Path(DEFAULT_MODEL).read_bytes())
    assert make_detector("learned", config_from_dict(
        {"learned": {"model": str(copy)}})).model.info.path == copy
    with pytest.raises(ModelFileError, match="nowhere.onnx"):
        make_detector("learned", config_from_dict(
            {"learned": {"model": str(tmp_path / "nowhere.onnx")}}))
    for bad in ({"fire_threshold": 1.5}, {"threads": 0}, {"upscale_below": -1}):
        with pytest.raises(ConfigError, match="learned"):
            config_from_dict({"learned": bad})


def test_network_max_side_runs_a_large_frame_shrunk_and_leaves_small_ones_alone() -> None:
    """``[learned] network_max_side``: a frame whose long side is above it goes through the
    network at that long side (the maps come back at the frame size); a frame at or below it,
    and the plume network, are untouched."""
    from firesight.config import config_from_dict
    from firesight.errors import ConfigError

    img = np.random.default_rng(11).integers(0, 256, (90, 160, 3), dtype=np.uint8)
    seg = make_detector("learned").model
    own = _score(img)
    small = _score(img, network_max_side=80)
    assert small.shape == (90, 160)
    half = seg.probabilities(img, ("fire",), scale=0.5).maps["fire"]
    assert np.allclose(small, half)
    assert np.allclose(seg.probabilities(img, ("fire",), max_side=80).maps["fire"], half)
    assert not np.allclose(half, own)
    assert np.allclose(_score(img, network_max_side=160), own)
    plume = make_detector("learned-fire-plume",
                          config_from_dict({"learned": {"network_max_side": 80}}))
    assert [ps.max_side for ps in plume.passes] == [80, 0]
    for bad in (-1, 8):
        with pytest.raises(ConfigError, match="network_max_side"):
            config_from_dict({"learned": {"network_max_side": bad}})


@pytest.mark.parametrize("how", ["min", "mean"])
def test_network_second_side_combines_the_frame_at_two_scales(how: str) -> None:
    """``[learned] network_second_side``: a frame larger than it gets the per-pixel min / mean
    of the network's maps at its own size and shrunk to that side; a smaller frame one run."""
    from firesight.config import config_from_dict
    from firesight.errors import ConfigError

    img = np.random.default_rng(12).integers(0, 256, (90, 160, 3), dtype=np.uint8)
    seg = make_detector("learned").model
    a = seg.probabilities(img, ("fire",)).maps["fire"]
    b = seg.probabilities(img, ("fire",), max_side=80).maps["fire"]
    want = np.minimum(a, b) if how == "min" else 0.5 * (a + b)
    got = _score(img, network_second_side=80, network_second_combine=how)
    assert np.allclose(got, want, atol=1e-6) and not np.allclose(got, a)
    assert np.allclose(_score(img, network_second_side=160), a)
    for bad in ({"network_second_side": 8}, {"network_second_combine": "max"}):
        with pytest.raises(ConfigError, match="network_second"):
            config_from_dict({"learned": bad})


@pytest.mark.parametrize("how", ["min", "mean"])
def test_still_second_side_runs_twice_on_a_sources_first_frame_only(how: str) -> None:
    """``[learned] still_second_side``: the first frame after a reset (a still, a video's first
    frame) gets the two-scale map of ``network_second_side``; the frames after it one run, and
    a reset makes the next frame a first frame again. ``network_second_side`` takes
    precedence: with it every frame runs twice."""
    from firesight.config import config_from_dict
    from firesight.errors import ConfigError

    img = np.random.default_rng(13).integers(0, 256, (90, 160, 3), dtype=np.uint8)
    seg = make_detector("learned").model
    a = seg.probabilities(img, ("fire",)).maps["fire"]
    b = seg.probabilities(img, ("fire",), max_side=80).maps["fire"]
    two = np.minimum(a, b) if how == "min" else 0.5 * (a + b)
    det = make_detector("learned", config_from_dict({"learned": {
        "still_second_side": 80, "network_second_combine": how}}))
    maps = [det.process(Frame(img, k, k / 25, f"{k}")).stages["score"] for k in range(3)]
    assert np.allclose(maps[0], two, atol=1e-6) and not np.allclose(two, a)
    assert all(np.allclose(m, a) for m in maps[1:])
    det.reset()
    assert np.allclose(det.process(Frame(img, 0, 0.0, "0")).stages["score"], two, atol=1e-6)
    both = make_detector("learned", config_from_dict({"learned": {
        "still_second_side": 120, "network_second_side": 80, "network_second_combine": how}}))
    for k in range(2):
        got = both.process(Frame(img, k, k / 25, f"{k}")).stages["score"]
        assert np.allclose(got, two, atol=1e-6)
    assert np.allclose(_score(img, still_second_side=160), a)  # not above the side: one run
    # the fire map only: smoke keeps its one run (learned-smoke, learned-fire-smoke)
    smoke = seg.probabilities(img, ("smoke",)).maps["smoke"]
    cfg = config_from_dict({"learned": {"still_second_side": 80, "network_second_combine": how}})
    fs = make_detector("learned-fire-smoke", cfg).process(Frame(img, 0, 0.0, "0"))
    assert np.allclose(fs.stages["score"], two, atol=1e-6)
    only = make_detector("learned-smoke", cfg).process(Frame(img, 0, 0.0, "0"))
    assert np.allclose(only.stages["score"], smoke)
    with pytest.raises(ConfigError, match="still_second_side"):
        config_from_dict({"learned": {"still_second_side": 8}})


def test_learned_preset_merges_fragments_unless_the_user_says_otherwise() -> None:
    from firesight.config import config_from_dict

    assert make_detector("learned").config.blobs.merge_gap == 15
    assert make_detector("learned-fire-smoke").config.blobs.merge_gap == 15
    own = make_detector("learned", config_from_dict({"blobs": {"merge_gap": 0}}))
    assert own.config.blobs.merge_gap == 0  # the user's file wins, also at the default value
    # the whole frame one candidate (the verifier off: it is no flame)
    det = make_detector("learned", config_from_dict({"learned": {"fire_verifier": "off"}}))
    assert det.config.blobs.merge_gap == 15
    det.thresholds["fire"] = 0.0
    img = np.zeros((40, 60, 3), np.uint8)
    r = det.process(Frame(img, 0, 0.0, "0"))
    assert len(r.detections) == 1


def test_learned_preset_groups_smoke_relative_to_the_frame() -> None:
    """The smoke tail of ``learned-smoke`` / ``learned-fire-smoke`` takes the preset's frame-
    relative grouping; the fire tail does not; the user's values win."""
    from firesight.config import config_from_dict
    from firesight.errors import ConfigError

    det = make_detector("learned-fire-smoke")
    smoke, fire = det.tails["smoke"], det.tails["fire"]
    assert (smoke.merge_gap_fraction, smoke.min_area_fraction) == (0.33, 0.002)
    assert (fire.merge_gap_fraction, fire.min_area_fraction) == (0.0, 0.0)
    assert fire.detected_mask and not smoke.detected_mask  # the smoke mask keeps faint pieces
    own = make_detector("learned-smoke", config_from_dict(
        {"learned": {"smoke_merge_gap_fraction": 0.0, "smoke_min_area_fraction": 0.0}}))
    assert (own.tail.merge_gap_fraction, own.tail.min_area_fraction) == (0.0, 0.0)
    # two smoke pieces 60 px apart in a 200-px frame: one detection with the preset, two without
    det = make_detector("learned-smoke")
    det.thresholds["smoke"] = 0.5
    img = np.zeros((100, 200, 3), np.uint8)
    frame = Frame(img, 0, 0.0, "0")
    p = np.zeros((100, 200), np.float32)
    p[40:60, 20:40] = p[40:60, 100:120] = 0.9
    cand = p >= 0.5
    preset = det.tail(frame, cand, Stopwatch(), score=p)
    plain = own.tail(frame, cand, Stopwatch(), score=p)
    assert len(preset.detections) == 1 and len(plain.detections) == 2
    assert np.array_equal(preset.mask, plain.mask)
    for bad in ({"smoke_merge_gap_fraction": 1.5}, {"smoke_min_area_fraction": -0.1}):
        with pytest.raises(ConfigError, match="learned"):
            config_from_dict({"learned": bad})
