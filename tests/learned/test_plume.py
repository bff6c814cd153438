"""Methods ``learned-plume`` / ``learned-fire-plume``: a distant-plume smoke model beside the
shared one, its own input scale, one pass per model; and ``firesight train plume``'s recipe."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from firesight.config import config_from_dict
from firesight.errors import ConfigError, InputError
from firesight.learned.model_file import DEFAULT_MODEL, PLUME_MODEL, ModelFileError
from firesight.learned.runtime import SegmentationModel
from firesight.methods.registry import make_detector
from firesight.types import Frame


def _frames(n: int = 3, shape: tuple[int, int] = (90, 160)) -> list[Frame]:
    rng = np.random.default_rng(5)
    base = rng.integers(0, 256, (*shape, 3), dtype=np.uint8)
    return [Frame(np.roll(base, 3 * k, axis=1), k, k / 25, f"{k}") for k in range(n)]


def _with_model(path, **extra) -> dict:
    """``[learned]`` with ``path`` as the plume model, at scale 1 unless ``extra`` says (the
    preset's 0.75 would make the comparisons with ``learned-smoke`` differ)."""
    return config_from_dict({"learned": {"plume_model": str(path), "plume_input_scale": 1.0,
                                         **extra}})


def test_plume_with_the_shared_model_equals_learned_smoke() -> None:
    """With the shared network as its "dedicated" model at scale 1, the method is
    ``learned-smoke`` exactly: the second pass changes where the maps come from, nothing else."""
    a = make_detector("learned-smoke")
    b = make_detector("learned-plume", _with_model(DEFAULT_MODEL))
    assert b.name == "learned-plume" and b.kind == "smoke"
    assert [p.kinds for p in b.passes] == [("smoke",)]
    for f in _frames():
        ra, rb = a.process(f), b.process(f)
        assert np.array_equal(ra.mask, rb.mask)
        assert np.array_equal(ra.stages["score"], rb.stages["score"])
        assert ra.detections == rb.detections


def test_fire_plume_runs_one_pass_per_model_and_times_both() -> None:
    a = make_detector("learned-fire-smoke")
    b = make_detector("learned-fire-plume", _with_model(DEFAULT_MODEL))
    assert [p.kinds for p in b.passes] == [("fire",), ("smoke",)]
    for f in _frames():
        ra, rb = a.process(f), b.process(f)
        assert np.array_equal(ra.mask, rb.mask)
        assert ra.detections == rb.detections
        assert {"network", "probability", "network/smoke", "probability/smoke"} <= set(
            rb.timings)
        assert "network/smoke" not in ra.timings


def test_plume_input_scale_runs_the_plume_model_on_a_smaller_frame() -> None:
    seg = SegmentationModel(DEFAULT_MODEL)
    img = _frames(1, (96, 160))[0].image
    half = seg.probabilities(img, ("smoke",), scale=0.5).maps["smoke"]
    full = seg.probabilities(img, ("smoke",)).maps["smoke"]
    assert half.shape == full.shape == (96, 160)
    assert not np.allclose(half, full)
    # the same as running on the area-shrunk frame and enlarging the map
    import cv2

    small = cv2.resize(img, (80, 48), interpolation=cv2.INTER_AREA)
    z = seg.logits(small)[seg.classes.index("smoke")] / seg.info.temperature["smoke"]
    ref = cv2.resize((1 / (1 + np.exp(-z))).astype(np.float32), (160, 96),
                     interpolation=cv2.INTER_LINEAR)
    assert np.allclose(half, ref, atol=1e-6)
    det = make_detector("learned-plume", _with_model(DEFAULT_MODEL,
                                                         plume_input_scale=0.5))
    assert det.passes[0].input_scale == 0.5
    r = det.process(Frame(img, 0, 0.0, "0"))
    assert np.array_equal(r.stages["score"], half)
    with pytest.raises(InputError, match="scale"):
        seg.probabilities(img, scale=0.0)
    for bad in (0.0, -1.0, 3.0):
        with pytest.raises(ConfigError, match="plume_input_scale"):
            config_from_dict({"learned": {"plume_input_scale": bad}})


def test_the_preset_runs_the_plume_network_at_three_quarters() -> None:
    det = make_detector("learned-plume", config_from_dict(
        {"learned": {"plume_model": str(DEFAULT_MODEL)}}))
    assert det.passes[0].input_scale == 0.75
    own = make_detector("learned-plume", _with_model(DEFAULT_MODEL, plume_input_scale=0.5))
    assert own.passes[0].input_scale == 0.5  # the user's value wins


def test_a_missing_plume_model_is_named(tmp_path) -> None:
    missing = tmp_path / "no_plume.onnx"
    with pytest.raises(ModelFileError, match="no_plume.onnx"):
        make_detector("learned-plume", _with_model(missing))


def test_shipped_plume_model_gives_smoke_and_has_a_card() -> None:
    if not PLUME_MODEL.is_file():
        pytest.fail(f"{PLUME_MODEL} is not shipped")
    seg = SegmentationModel(PLUME_MODEL)
    assert "smoke" in seg.classes and PLUME_MODEL.stat().st_size <= 5_000_000
    import json

    card = json.loads(PLUME_MODEL.with_name("plume_model_card.json").read_text())
    assert card["thresholds"]["smoke"] == seg.info.thresholds["smoke"]
    assert card["model_file"] == PLUME_MODEL.name
    assert "learned-plume" in card["summary"]
    det = make_detector("learned-plume")
    for f in _frames():
        r = det.process(f)
        assert r.mask.shape == f.image.shape[:2]
        assert all(d.kind == "smoke" for d in r.detections)


def test_plume_task_has_its_own_defaults_and_help() -> None:
    from firesight.train import plume_args

    p = argparse.ArgumentParser()
    plume_args.add_arguments(p)
    a = p.parse_args(["data", "--out", "x"])
    for key, value in plume_args.RECIPE.items():
        if value is not None:
            assert getattr(a, key) == value, key
    helps = {act.dest: act.help for act in p._actions}
    assert f"(default {plume_args.RECIPE['width']})" in helps["width"]
    assert "(default 4500)" not in helps["steps"]
    assert a.lr == 3e-3  # what the recipe leaves alone stays the detector's


def test_plume_every_reuses_the_last_map_between_its_frames() -> None:
    """With ``plume_every = 3`` the plume pass runs on frames 0, 3, … of a source (and on a
    size change); in between the smoke map is the last one; ``reset`` starts a new source."""
    det = make_detector("learned-fire-plume", _with_model(DEFAULT_MODEL, plume_every=3))
    seg = SegmentationModel(DEFAULT_MODEL)
    frames = _frames(5)
    smoke = [seg.probabilities(f.image, ("smoke",)).maps["smoke"] for f in frames]
    assert not np.array_equal(smoke[0], smoke[1])  # the frames differ: reuse is visible
    ran = []
    for k, f in enumerate(frames):
        r = det.process(f)
        ran.append(r.timings["network/smoke"] > 0)
        assert np.array_equal(det._last[1]["smoke"], smoke[k - k % 3])
        # the fire pass runs on every frame
        assert np.array_equal(r.stages["score"], seg.probabilities(f.image, ("fire",)).maps["fire"])
    assert ran == [True, False, False, True, False]
    det.reset()
    assert det.process(frames[1]).timings["network/smoke"] > 0  # a new source: computed
    other = Frame(np.zeros((64, 96, 3), np.uint8), 1, 0.04, "1")
    assert det.process(other).timings["network/smoke"] > 0  # another size: computed
    with pytest.raises(ConfigError, match="plume_every"):
        config_from_dict({"learned": {"plume_every": 0}})
