"""``scripts/compare_metrics.py``: equal documents pass, any changed number is reported."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from firesight.cli import main
from tests.conftest import load_script
from tests.eval import fixtures as fx


def _load():  # noqa: ANN202
    return load_script("compare_metrics")


@pytest.fixture(scope="module")
def doc(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("d")
    fx.visible_fire_video(root, clips=2, n=6)
    out = root / "out"
    assert main(["eval", str(root / "visible-fire-video"), "--methods", "colour", "--out",
                 str(out), "--scheduler", "serial", "--no-progress"]) == 0
    return out / "metrics.json"


def test_equal_runs_compare_equal_whatever_the_timing(doc: Path, tmp_path: Path, capsys) -> None:
    cm = _load()
    other = json.loads(doc.read_text())
    for e in other["entries"]:
        e["speed"] = {"seconds": 99.0, "fps": 1.0}
    other["run"] = {"workers": 7}
    p = tmp_path / "b.json"
    p.write_text(json.dumps(other))
    assert cm.main([str(doc), str(p)]) == 0
    assert "equal: 2 entries" in capsys.readouterr().out


def test_a_changed_number_is_a_readable_diff(doc: Path, tmp_path: Path, capsys) -> None:
    cm = _load()
    base = json.loads(doc.read_text())
    new = copy.deepcopy(base)
    new["entries"][1]["pixel"]["pooled"]["f1"] = 0.123
    del new["summary"][0]["frame"]["tp"]
    new["issues"].append({"path": "x", "problem": "y"})
    p = tmp_path / "b.json"
    p.write_text(json.dumps(new))
    assert cm.main([str(doc), str(p)]) == 1
    out = capsys.readouterr().out
    assert "entries[colour/visible-fire-video/clip-02].pixel.pooled.f1: BASE" in out
    assert "!= NEW 0.123" in out
    assert "summary[colour/visible-fire-video].frame.tp: only in BASE" in out
    assert 'issues: only in NEW {"path": "x", "problem": "y"}' in out
    assert cm.compare(cm._load(doc), cm._load(p), tol=1.0) != []  # a missing key is not a tol
    p.write_text("[]")
    assert cm.main([str(doc), str(p)]) == 2
