"""`firesight train detector` end to end on a tiny generated set; export; determinism; data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="training tests need the train extra: "
                            "pip install 'firesight[train]' (make install does)")

from firesight.cli import main  # noqa: E402
from firesight.learned.runtime import SegmentationModel  # noqa: E402
from firesight.train.data import IGNORE, NEG, POS, WEAK, load_sources  # noqa: E402
from firesight.train.export import export_onnx, max_export_error  # noqa: E402
from firesight.train.loop import TrainConfig, train  # noqa: E402
from firesight.train.model import FireSmokeNet  # noqa: E402

from .tiny import tiny_training_set  # noqa: E402

TINY = ["--steps", "4", "--batch", "2", "--crop", "64", "--max-side", "64", "--frame-step", "1",
        "--ensemble", "1"]
"""A few steps on tiny crops, one network (the ensemble test asks for two)."""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tiny_training_set(tmp_path_factory.mktemp("tiny"))


@pytest.fixture(scope="module")
def trained(tiny: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("model")
    rc = main(["train", "detector", str(tiny), "--out", str(out), *TINY, "--refit",
               "--val", "visible-fire-video/clip-b,image-labels/*"])
    assert rc == 0
    return out


def test_train_cli_end_to_end(trained: Path) -> None:
    onnx_file = trained / "fire_smoke.onnx"
    card = json.loads((trained / "model_card.json").read_text())
    assert onnx_file.is_file() and (trained / "model_card.md").is_file()
    assert {s["name"] for s in card["sources"]["train"]} == {"boxes/cctv",
                                                             "visible-fire-video/clip-a"}
    assert {s["name"] for s in card["sources"]["validation"]} == {
        "visible-fire-video/clip-b", "image-labels/photos"}
    assert card["config"]["steps"] == 4 and card["seed"] == 0
    assert card["export_max_abs_error"] <= 1e-4
    # the thresholds and temperatures of the card are those inside the model file
    seg = SegmentationModel(onnx_file)
    assert seg.info.thresholds == card["thresholds"]
    assert seg.info.temperature == card["temperature"]
    assert set(card["validation"]["per_source"]) == {"visible-fire-video/clip-b",
                                                    "image-labels/photos"}
    assert "image-labels/photos" in (trained / "model_card.md").read_text()


def test_bad_training_files_are_reported_and_skipped(tiny: Path) -> None:
    (src,) = load_sources(tiny, include=["boxes/*"], max_side=64)
    problems = {(Path(i.path.split(":")[0]).name, i.problem.split(";")[0]) for i in src.issues}
    assert ("broken.png", "unreadable image (broken.png: not a readable image)") in {
        (a, b.replace(str(tiny / "boxes" / "cctv" / "images") + "/", "")) for a, b in problems}
    assert any(n == "im1.txt" and p.startswith("empty label file") for n, p in problems)
    assert any(n == "im2.txt" and p == "box outside the image" for n, p in problems)
    # nothing else is lost: im0, im2 (its good box kept), im3
    assert sorted(it.name for it in src.items) == ["im0", "im2", "im3"]
    im2 = next(it for it in src.items if it.name == "im2")
    assert (im2.target[0] == WEAK).any() and not (im2.target[1] == WEAK).any()


def test_target_maps_per_layout(tiny: Path) -> None:
    srcs = {s.name: s for s in load_sources(tiny, max_side=64, frame_step=1)}
    vid = srcs["visible-fire-video/clip-a"]
    assert (vid.items[1].target[0] == POS).any() and (vid.items[0].target[0] == NEG).all()
    assert (vid.items[1].target[1] == IGNORE).all()  # smoke not labelled on fire clips
    photos = srcs["image-labels/photos"]
    by = {it.name.split("/")[0]: it for it in photos.items}
    assert (by["fire"].target[0] == WEAK).all() and (by["fire"].target[1] == IGNORE).all()
    assert (by["nofire"].target == NEG).all()


def test_same_seed_same_weights_and_other_seed_differs(tiny: Path) -> None:
    srcs = list(load_sources(tiny, max_side=64, frame_step=1))

    def weights(seed: int) -> list[np.ndarray]:
        res = train(srcs, TrainConfig(steps=3, batch=2, crop=64, seed=seed))
        return [p.detach().numpy().copy() for p in res.model.state_dict().values()]

    a, b, c = weights(3), weights(3), weights(4)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_onnx_export_matches_pytorch(tmp_path: Path) -> None:
    torch.manual_seed(0)
    model = FireSmokeNet()
    # non-trivial batch-norm statistics, so the fused export is really compared
    model.train()
    with torch.no_grad():
        for _ in range(3):
            model(torch.rand(2, 3, 64, 64))
    model.eval()
    path = export_onnx(model, tmp_path / "m.onnx",
                       {"temperature": {"fire": 1.0, "smoke": 1.0},
                        "thresholds": {"fire": 0.5, "smoke": 0.5}})
    for shape in ((64, 96), (96, 160), (224, 320)):
        assert max_export_error(model, path, shape) <= 1e-4


def test_refit_ships_all_source_network_with_validation_thresholds(trained: Path) -> None:
    """--refit: the shipped network trained on every source; the validation network
    (never saw the validation sources) is kept beside it and gave the thresholds."""
    card = json.loads((trained / "model_card.json").read_text())
    assert card["refit"] is True
    val_file = trained / card["validation_model_file"]
    shipped = SegmentationModel(trained / "fire_smoke.onnx")
    val = SegmentationModel(val_file)
    assert shipped.info.thresholds == val.info.thresholds == card["thresholds"]
    assert shipped.info.temperature == val.info.temperature
    x = np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    assert not np.allclose(shipped.logits(x), val.logits(x))  # two different networks
    assert "refit" in (trained / "model_card.md").read_text()


def test_default_ships_the_validation_network(tiny: Path, tmp_path: Path) -> None:
    rc = main(["train", "detector", str(tiny), "--out", str(tmp_path), *TINY,
               "--val", "visible-fire-video/clip-b"])
    assert rc == 0
    card = json.loads((tmp_path / "model_card.json").read_text())
    assert card["refit"] is False and card["validation_model_file"] is None
    assert sorted(p.name for p in tmp_path.glob("*.onnx")) == ["fire_smoke.onnx"]


def test_hard_negative_mining_draws_confusing_negatives_more_often(tiny: Path) -> None:
    from firesight.train.loop import Sampler

    srcs = [s for s in load_sources(tiny, include=["image-labels/*"], max_side=64) if s.items]
    sampler = Sampler(srcs, TrainConfig(batch=32, crop=64, mine_fraction=1.0))
    (name,) = sampler.negatives
    neg = sampler.negatives[name]
    assert neg.size == 3  # the three nofire photos
    # the network "still calls" the first negative fire: its hardness grows
    for step in range(6):
        sampler.batch(step)
        sampler.update({n: (5.0 if ref == (name, int(neg[0])) else 0.01)
                        for n, ref in enumerate(sampler.last) if ref is not None})
    counts = {int(k): 0 for k in neg}
    for step in range(6, 12):
        sampler.batch(step)
        for ref in sampler.last:
            if ref is not None and ref[1] in counts:
                counts[ref[1]] += 1
    assert counts[int(neg[0])] > 3 * max(counts[int(neg[1])], counts[int(neg[2])], 1)


def test_negative_crop_with_padding_still_pushes_its_score_down() -> None:
    """A flame-free crop padded (small photo) is still an image-level negative."""
    from firesight.train.loop import losses

    t = torch.full((1, 2, 8, 8), NEG, dtype=torch.uint8)
    t[:, :, :, 6:] = IGNORE  # padding
    low, high = torch.full((1, 2, 8, 8), -4.0), torch.full((1, 2, 8, 8), -4.0)
    high[0, 0, 2, 2] = 6.0  # one confident "fire" pixel inside the labelled part
    cfg = TrainConfig(dice_weight=0.0)
    terms_low: dict[int, float] = {}
    terms_high: dict[int, float] = {}
    assert losses(high, t, cfg, terms_high) > losses(low, t, cfg, terms_low)
    assert terms_high[0] > terms_low[0] > 0


def test_threshold_rule_balances_pixel_f1_and_youden_j_within_the_fpr_limit() -> None:
    from firesight.train.validate import _balance

    rows = [{"pixel_f1": 0.5, "image_tpr": 1.0, "image_fpr": 0.6},   # 0.9
            {"pixel_f1": 0.7, "image_tpr": 0.9, "image_fpr": 0.2},   # 1.4  ← best balance
            {"pixel_f1": 0.6, "image_tpr": 0.5, "image_fpr": 0.04}]  # 1.06 ← only one ≤ 0.05
    assert max(range(3), key=lambda j: _balance(rows, j)) == 1
    ok = [j for j, r in enumerate(rows) if r["image_fpr"] <= 0.05]
    assert max(ok, key=lambda j: _balance(rows, j)) == 2
    tie = [{"pixel_f1": 0.5, "image_tpr": 1.0, "image_fpr": 0.5}] * 2
    assert max(range(2), key=lambda j: _balance(tie, j)) == 0  # ties → the lower threshold


def test_positive_centred_crops_contain_a_positive_pixel() -> None:
    """``positive_crops = 1``: every window of an item with positives contains one of them."""
    from firesight.train.data import SourceData, TrainItem
    from firesight.train.loop import Sampler

    rng = np.random.default_rng(3)
    items = []
    for k in range(4):
        img = rng.integers(0, 255, (200, 300, 3), dtype=np.uint8)
        tgt = np.zeros((2, 200, 300), np.uint8)
        y, x = int(rng.integers(0, 196)), int(rng.integers(0, 296))
        tgt[0, y:y + 4, x:x + 4] = POS  # a 4-px "fire" somewhere in a 200×300 image
        items.append(TrainItem(img, tgt, f"i{k}"))
    src = SourceData("video/x", "frame-masks", Path("."), items)
    base = dict(batch=16, crop=48, scale_range=(1.0, 1.0), mine_fraction=0.0)
    hits = {}
    for share in (0.0, 1.0):
        sampler = Sampler([src], TrainConfig(positive_crops=share, **base))
        _, t = sampler.batch(0)
        hits[share] = int(sum((ti[0] == POS).any() for ti in t))
    assert hits[1.0] == 16  # every crop holds the fire
    assert hits[0.0] < 8  # random 48-px windows of a 200×300 image mostly miss it


def test_sqrt_source_draw_weights_sources_by_size() -> None:
    from firesight.train.data import SourceData, TrainItem
    from firesight.train.loop import Sampler

    def source(name: str, n: int) -> SourceData:
        its = [TrainItem(np.zeros((40, 40, 3), np.uint8), np.full((2, 40, 40), NEG, np.uint8),
                         f"{name}{k}") for k in range(n)]
        return SourceData(f"smoke-polygons/{name}", "via-polygons", Path("."), its)

    big, one = source("big", 100), source("one", 1)
    counts = {}
    for draw in ("uniform", "sqrt"):
        sampler = Sampler([big, one], TrainConfig(batch=50, crop=32, source_draw=draw,
                                                  mine_fraction=0.0))
        sampler.batch(0)  # runs with either draw
        rng_draws = [sampler._source([big, one], np.random.default_rng(i)).name
                     for i in range(400)]
        counts[draw] = rng_draws.count(one.name) / 400
    assert 0.4 < counts["uniform"] < 0.6
    assert counts["sqrt"] < 0.16  # √1 / (√100 + √1) ≈ 0.09


def test_positive_crops_max_share_skips_large_positives() -> None:
    from firesight.train.data import POS, SourceData, TrainItem
    from firesight.train.loop import Sampler

    small = np.zeros((2, 100, 100), np.uint8)
    small[0, 10:14, 10:14] = POS  # 0.16 % of the image
    large = np.zeros((2, 100, 100), np.uint8)
    large[0, :50] = POS  # half of it
    img = np.zeros((100, 100, 3), np.uint8)
    src = SourceData("video/x", "frame-masks", Path("."),
                     [TrainItem(img, small, "small"), TrainItem(img, large, "large")])
    sampler = Sampler([src], TrainConfig(positive_crops=1.0, positive_crops_max_share=0.02))
    assert set(sampler.positives) == {("video/x", 0)}


def test_group_weights_option_overrides_the_recipe_and_rejects_bad_pairs() -> None:
    from firesight.errors import InputError
    from firesight.train.detector import _group_weights

    base = TrainConfig().group_weights
    w = _group_weights("smoke=0.6, video-masks=0", base)
    assert w["smoke"] == 0.6 and w["video-masks"] == 0.0
    assert {k: v for k, v in w.items() if k not in ("smoke", "video-masks")} == {
        k: v for k, v in base.items() if k not in ("smoke", "video-masks")}
    assert _group_weights("", base) == base
    for bad in ("smoke", "plumes=0.3", "smoke=-1", "smoke=x"):
        with pytest.raises(InputError, match="--group-weights"):
            _group_weights(bad, base)


def test_group_weights_reach_the_sampler_and_the_card(tiny: Path, tmp_path: Path) -> None:
    out = tmp_path / "gw"
    rc = main(["train", "detector", str(tiny), "--out", str(out), *TINY, "--val", "",
               "--group-weights", "boxes=0"])
    assert rc == 0
    card = json.loads((out / "model_card.json").read_text())
    assert card["config"]["group_weights"]["boxes"] == 0.0
    from firesight.train.loop import Sampler

    srcs = [s for s in load_sources(tiny, max_side=64, frame_step=1) if s.items]
    cfg = TrainConfig(batch=2, crop=64, group_weights={**TrainConfig().group_weights,
                                                       "boxes": 0.0})
    sampler = Sampler(srcs, cfg)
    assert sampler.weights(10 ** 6).get("boxes", 0.0) == 0.0


def test_train_plume_writes_its_own_model_and_card(tiny: Path, tmp_path: Path) -> None:
    """``firesight train plume`` is the detector's trainer with the plume recipe: its own file
    and card names (so both models' cards can sit in one folder), summary and command."""
    out = tmp_path / "plume"
    rc = main(["train", "plume", str(tiny), "--out", str(out), *TINY, "--val", "",
               "--exclude", ""])
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == ["plume.onnx", "plume_model_card.json",
                                                    "plume_model_card.md"]
    card = json.loads((out / "plume_model_card.json").read_text())
    assert card["model_file"] == "plume.onnx" and "learned-plume" in card["summary"]
    assert card["config"]["width"] == 2.0
    assert card["config"]["group_weights"]["video-masks"] == 0.0
    assert "plume.onnx" in (out / "plume_model_card.md").read_text()
    assert SegmentationModel(out / "plume.onnx").classes == ("fire", "smoke")


def test_ensemble_ships_the_mean_of_its_members_logits(tiny: Path, tmp_path: Path) -> None:
    """--ensemble 2: two networks (seeds 0, 1) in one file whose logits are their mean; each
    member equals the network that seed trains alone (side by side or not)."""
    val = ["--val", "visible-fire-video/clip-b,image-labels/*"]
    assert main(["train", "detector", str(tiny), "--out", str(tmp_path / "ens"), *TINY, *val,
                 "--ensemble", "2"]) == 0  # the later --ensemble wins
    for s in (0, 1):
        assert main(["train", "detector", str(tiny), "--out", str(tmp_path / f"s{s}"), *TINY,
                     *val, "--seed", str(s)]) == 0
    card = json.loads((tmp_path / "ens" / "model_card.json").read_text())
    assert card["ensemble"]["seeds"] == [0, 1]
    assert [m["seed"] for m in card["validation"]["members"]] == [0, 1]
    assert card["export_max_abs_error"] <= 1e-4
    ens = SegmentationModel(tmp_path / "ens" / "fire_smoke.onnx")
    assert ens.info.thresholds == card["thresholds"] and ens.info.meta["ensemble_seeds"] == [0, 1]
    x = np.random.default_rng(0).integers(0, 255, (64, 96, 3), dtype=np.uint8)
    members = [SegmentationModel(tmp_path / f"s{s}" / "fire_smoke.onnx").logits(x) for s in (0, 1)]
    assert not np.allclose(members[0], members[1])
    np.testing.assert_allclose(ens.logits(x), (members[0] + members[1]) / 2, atol=1e-5)
    assert "an ensemble of 2 networks" in (tmp_path / "ens" / "model_card.md").read_text()
    assert sorted(p.name for p in (tmp_path / "ens").glob("*.onnx")) == ["fire_smoke.onnx"]


def test_a_worker_exits_when_its_training_is_stopped(tmp_path: Path) -> None:
    """A stopped `firesight train` (parent killed) leaves no training running in its worker
    processes: each worker watches its parent and exits when it is gone."""
    import os
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(
        "import multiprocessing as mp, sys, time\n"
        "from firesight.train import detector\n"
        "def work(path):\n"
        "    detector._exit_with_parent(0.1)\n"
        "    import os; open(path, 'w').write(str(os.getpid()))\n"
        "    time.sleep(60)\n"
        "if __name__ == '__main__':\n"
        "    p = mp.get_context('spawn').Process(target=work, args=(sys.argv[1],))\n"
        "    p.start(); time.sleep(60)\n")
    pid_file = tmp_path / "worker.pid"
    parent = subprocess.Popen([sys.executable, str(script), str(pid_file)])
    try:
        for _ in range(300):
            if pid_file.exists() and pid_file.read_text():
                break
            time.sleep(0.1)
        worker = int(pid_file.read_text())
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        for _ in range(100):
            try:
                os.kill(worker, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            os.kill(worker, signal.SIGKILL)
            raise AssertionError("the worker outlived its parent by 10 s")
    finally:
        if parent.poll() is None:
            parent.kill()


def test_preset_verifier_auto_runs_without_it_on_another_network(
        trained: Path, caplog: pytest.LogCaptureFixture) -> None:
    """The `learned` preset's `fire_verifier = "auto"`: the shipped verifier only on the shipped
    network; a user's own network runs without it (warned), and naming it explicitly fails."""
    from firesight.config import Config
    from firesight.config.presets import with_settings
    from firesight.errors import InputError
    from firesight.methods.learned import learned

    own = with_settings(Config(), {"learned": {"model": str(trained / "fire_smoke.onnx")}})
    assert learned(Config()).verifier is not None
    with caplog.at_level("WARNING"):
        assert learned(own).verifier is None
    assert "running without a verifier" in caplog.text
    with pytest.raises(InputError, match="trained on the network"):
        learned(with_settings(own, {"learned": {"fire_verifier": "shipped"}}))


def test_ensemble_and_jobs_below_one_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    for opt in ("--ensemble", "--jobs"):
        with pytest.raises(SystemExit) as exc:
            main(["train", "detector", "data", "--out", "x", opt, "0"])
        assert exc.value.code == 2
        assert f"{opt}: must be ≥ 1, got 0" in capsys.readouterr().err


def test_min_fill_lets_the_scale_range_shrink_an_item_inside_a_padded_crop() -> None:
    """An item shrunk below ``min_fill`` × crop is kept near the crop's size by default; with a
    lower ``min_fill`` it stays small, the rest of the crop ignored (distant-fire sizes)."""
    from firesight.train.loop import _augment

    img = np.full((100, 100, 3), 200, np.uint8)
    tgt = np.full((2, 100, 100), POS, np.uint8)
    sizes = {}
    for fill in (0.75, 0.2):
        _, t = _augment(img, tgt, 64, np.random.default_rng(0), (0.25, 0.25), None, fill)
        sizes[fill] = int((t[0] == POS).sum())
    assert sizes[0.75] >= 0.85 * 57 * 57  # rescaled to 0.9 × 64 = 58 px a side
    assert 20 * 20 <= sizes[0.2] <= 26 * 26  # 100 px × 0.25 = 25 px a side
    _, t = _augment(img, tgt, 64, np.random.default_rng(0), (0.25, 0.25), None, 0.2)
    assert ((t[0] == POS) | (t[0] == IGNORE)).all()  # the padding is ignored, not background


def test_scale_range_and_min_fill_options_are_checked(capsys: pytest.CaptureFixture[str]) -> None:
    for opt, bad, msg in (("--scale-range", "1.5,0.5", "need 0 < LO ≤ HI"),
                          ("--scale-range", "0.5", "expected LO,HI"),
                          ("--min-fill", "0", "must be in (0, 1]"),
                          ("--min-fill", "1.5", "must be in (0, 1]")):
        with pytest.raises(SystemExit) as exc:
            main(["train", "detector", "data", "--out", "x", opt, bad])
        assert exc.value.code == 2
        assert msg in capsys.readouterr().err
