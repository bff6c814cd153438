"""``registration-cv``: DLT errors on corner pairs, synthetic and real."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from firesight.cli import main
from firesight.eval.protocols.registration import evaluate_registration
from firesight.register.homography import apply_homography
from tests.conftest import require_data

H_TRUE = np.array([[0.09, -0.006, -12.0], [0.003, 0.1, -11.0], [-7e-5, -8e-5, 1.0]])


def test_exact_pair_has_zero_error_and_cli_prints_it(tmp_path: Path, capsys) -> None:
    xs, ys = np.meshgrid(np.linspace(800, 1500, 9), np.linspace(200, 600, 6))
    vis = np.stack([xs.ravel(), ys.ravel()], 1)
    pair = tmp_path / "pair"
    pair.mkdir()
    (pair / "correspondences.json").write_text(json.dumps(
        {"visible_px": vis.tolist(), "thermal_px": apply_homography(H_TRUE, vis).tolist()}))
    for split in ("random", "rows"):
        r = evaluate_registration(pair, split=split)
        assert r["points"] == 54
        assert r["all_max_ir_px"] < 1e-6 and r["cv_max_ir_px"] < 1e-6
    assert main(["eval", "--protocol", "registration-cv", str(pair)]) == 0
    last = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert last["pairs"] == 1 and last["split"] == "random"


@pytest.mark.realdata
def test_real_checkerboard_pairs():
    root = require_data("registration")
    pairs = sorted(p for p in root.iterdir() if (p / "correspondences.json").is_file())
    assert pairs
    for pair in pairs:
        r = evaluate_registration(pair)
        # README: a good fit leaves ≈ 3–6 px visible-plane error (the lens has distortion)
        assert r["all_mean_vis_px"] < 7.0, pair.name
        assert r["all_mean_ir_px"] < 1.0, pair.name
        assert r["cv_ratio"] < 1.5, pair.name  # the target
