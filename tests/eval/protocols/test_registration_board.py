"""``registration-board``: board found automatically and its H scored on clicked corners —
on a rendered pair whose "clicks" are the true corners stored the way the source's annotation
tool stores them (thermal + 7/16 px)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from firesight.cli import main
from firesight.eval.protocols.registration_board import evaluate_board_pair
from tests.register.test_lattice import H_IR, H_VIS, render, true_corners


def make_pair(folder: Path, offset: float = 0.4375) -> None:
    folder.mkdir()
    cv2.imwrite(str(folder / "visible.png"), render(H_VIS, (1280, 720), "visible"))
    cv2.imwrite(str(folder / "thermal.png"), render(H_IR, (160, 120), "thermal", warm_parity=1))
    (folder / "correspondences.json").write_text(json.dumps({
        "visible_px": true_corners(H_VIS).tolist(),
        "thermal_px": (true_corners(H_IR) + offset).tolist()}))


def test_rendered_pair_known_answer(tmp_path: Path, capsys) -> None:
    make_pair(tmp_path / "pair")
    r = evaluate_board_pair(tmp_path / "pair", opencv=False)
    assert r["lattice_visible"] == 35 and r["lattice_thermal"] == 35
    assert r["warm_squares"] == "light"
    # in pixel-centre coordinates the clicks are exact: only the detector's error is left
    assert r["vis_mean_px_centre"] < 1.0 and r["corners_ir_px_centre"] < 0.3
    assert r["corners_vis_px"] < 0.2
    # as stored, the clicks are 7/16 thermal px off: ≈ 7/16·√2 px in the thermal plane
    assert r["vis_mean_px"] > 3 * r["vis_mean_px_centre"]
    assert main(["eval", "--protocol", "registration-board", str(tmp_path / "pair"),
                 "--no-opencv"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert json.loads(lines[0])["pair"] == "pair"
    assert json.loads(lines[-1])["lattice_both"] == 1


def test_pair_without_a_board_is_reported_not_raised(tmp_path: Path) -> None:
    make_pair(tmp_path / "pair")
    cv2.imwrite(str(tmp_path / "pair" / "thermal.png"), np.full((120, 160), 9, np.uint8))
    r = evaluate_board_pair(tmp_path / "pair")
    assert r["lattice_thermal"] is None and "thermal.png" in str(r["error"])
    assert r["opencv_thermal"] is False
