"""The smoke methods, ``A+B`` combined runs, the train-smoke CLI and real-data checks."""

from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest

from firesight.cli import main
from firesight.config import Config, config_from_dict
from firesight.errors import ConfigError, InputError, MethodError
from firesight.methods.combined import CombinedDetector
from firesight.methods.registry import make_detector, method_names
from firesight.methods.smoke import SHIPPED_MODELS, learned_model_path, load_smoke_model
from firesight.smoke.params import load_model
from firesight.types import Frame


def _scene(h: int = 120, w: int = 160, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Dark green forest with a bluish-white plume (grey, I ≈ 205, Ts = 8) in a box."""
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 1] = rng.integers(60, 90, (h, w))
    img[..., 0] = img[..., 1] // 2
    img[..., 2] = img[..., 1] // 3
    truth = np.zeros((h, w), bool)
    truth[20:60, 50:100] = True
    img[truth] = (200, 204, 208)
    return img, truth


def _cfg(**smoke) -> Config:
    c = Config()
    return dataclasses.replace(c, smoke=dataclasses.replace(c.smoke, **smoke))


def test_methods_registered():
    names = method_names()
    for m in ("smoke", "smoke-fixed", "smoke-otsu"):
        assert m in names


@pytest.mark.parametrize("method", ["smoke", "smoke-fixed", "smoke-otsu"])
def test_smoke_methods_find_the_plume(method):
    img, truth = _scene()
    det = make_detector(method, _cfg(params="initial", rules="corrected"))
    res = None
    for k in range(8):
        res = det.process(Frame(img, k, k / 25, f"{k:04d}"))
    assert res is not None
    assert res.mask[truth].mean() > 0.9
    assert res.mask[~truth].mean() < 0.05
    assert res.detections and all(d.kind == "smoke" for d in res.detections)
    assert res.alarm  # persistent for ≥ 6 of 10 frames
    big = max(res.detections, key=lambda d: d.area)
    assert big.bbox == (50, 20, 50, 40)
    if method != "smoke-otsu":
        assert big.score is not None and 0.5 < big.score <= 1.0


def test_online_smoke_updates_parameters_and_reset_restores():
    img, truth = _scene()
    img[truth] = (240, 242, 244)  # bright white: likelihood ≈ 0.8
    img[100:, :] = (190, 192, 200)  # light grey-blue: a weak, active rule
    det = make_detector("smoke", _cfg(params="initial", rules="corrected", online_high=0.7,
                                      online_low=0.6))
    before = det.fuzzy.params
    det.process(Frame(img, 0, 0.0, "0"))
    assert det.tuner.updates == 1 and det.fuzzy.params != before
    det.reset()
    assert det.fuzzy.params == before and det.tuner.updates == 0
    fixed = make_detector("smoke-fixed", _cfg(params="initial", rules="corrected"))
    fixed.process(Frame(img, 0, 0.0, "0"))
    assert fixed.fuzzy.params == before


def test_combined_runs_both_and_keeps_track_ids_distinct():
    img, truth = _scene()
    img[90:110, 10:30] = (255, 120, 20)  # a flame-coloured patch
    det = make_detector("colour+smoke-otsu", Config())
    assert isinstance(det, CombinedDetector)
    res = None
    for k in range(7):
        res = det.process(Frame(img, k, k / 25, f"{k}"))
    assert res is not None
    kinds = {d.kind for d in res.detections}
    assert kinds == {"fire", "smoke"}
    ids = [d.track_id for d in res.detections]
    assert len(ids) == len(set(ids))
    single = {m: make_detector(m).process(Frame(img, 0, 0, "0")).mask
              for m in ("colour", "smoke-otsu")}
    assert np.array_equal(res.mask, single["colour"] | single["smoke-otsu"])
    assert res.alarm
    assert "smoke-otsu/opening" in res.stages and "colour/colour" in res.stages
    with pytest.raises(MethodError):
        make_detector("colour+nonsense")


def test_smoke_config_section_and_errors(tmp_path):
    cfg = config_from_dict({"smoke": {"params": "initial", "threshold": 0.6}})
    assert cfg.smoke.params == "initial" and cfg.smoke.threshold == 0.6
    with pytest.raises(ConfigError, match="threshold"):
        config_from_dict({"smoke": {"threshold": 1.5}})
    with pytest.raises(ConfigError, match="smoke.nope"):
        config_from_dict({"smoke": {"nope": 1}})
    with pytest.raises(InputError, match="absent.toml"):
        load_smoke_model(_cfg(params=str(tmp_path / "absent.toml")))


def test_shipped_models_load_and_record_their_tuning_split():
    for name in SHIPPED_MODELS:
        m = load_model(learned_model_path(name))
        assert m.meta["split"] == "half" and len(m.meta["files"]) == 12
    assert load_smoke_model(Config()).rules.name == "corrected"


def _write_dataset(root, n=4):
    (root / "images").mkdir(parents=True)
    (root / "masks").mkdir()
    for k in range(n):
        img, truth = _scene(seed=k)
        cv2.imwrite(str(root / "images" / f"im{k}.jpg"), img[..., ::-1])
        cv2.imwrite(str(root / "masks" / f"im{k}.png"), truth.astype(np.uint8) * 255)


def test_train_smoke_cli_then_detect_with_learned_params(tmp_path, capsys):
    data = tmp_path / "set"
    _write_dataset(data)
    out = tmp_path / "p.toml"
    plot = tmp_path / "mf.png"
    rc = main(["train-smoke", str(data), "--out", str(out), "--split", "half", "--steps", "40",
               "--rules", "corrected", "--plot", str(plot)])
    assert rc == 0
    model = load_model(out)
    assert model.meta["files"] == ["im0", "im2"] and model.rules.name == "corrected"
    assert plot.stat().st_size > 10_000
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[smoke]\nparams = "{out}"\n')
    res_dir = tmp_path / "run"
    rc = main(["detect", str(data / "images"), "--out", str(res_dir), "--method", "smoke",
               "--config", str(cfg), "--save-masks", "--no-video", "--no-progress"])
    assert rc == 0
    lines = [json.loads(x) for x in (res_dir / "detections.jsonl").read_text().splitlines()]
    assert len(lines) == 4 and all(d["kind"] == "smoke" for ln in lines for d in ln["detections"])
    import jsonschema

    from tests.test_cli import SCHEMA

    for ln in lines:
        jsonschema.validate(ln, SCHEMA)
    assert len(list((res_dir / "masks").glob("*.png"))) == 4
    bad = tmp_path / "bad.toml"
    bad.write_text(out.read_text().replace("centre = [", "centre = [300.0, ", 1))
    cfg.write_text(f'[smoke]\nparams = "{bad}"\n')
    rc = main(["detect", str(data / "images"), "--out", str(res_dir), "--method", "smoke",
               "--config", str(cfg), "--no-video", "--no-progress"])
    assert rc == 2
    assert "intensity.centre" in capsys.readouterr().err
