"""``scripts/learned_box_sweep.py`` scores boxes as the method does: on real roboflow smoke boxes,
its line for a setting equals ``learned-smoke`` run with that setting through ``match_boxes``."""

from __future__ import annotations

import re

from firesight.config import config_from_dict
from firesight.eval.metrics import match_boxes
from firesight.methods.registry import make_detector
from firesight.types import Frame
from tests.conftest import load_script, require_data


def test_sweep_lines_equal_the_method_on_real_smoke_boxes(capsys) -> None:
    folder = require_data("visible-fire-boxes", "roboflow-fire8")
    step = 40
    sweep = load_script("learned_box_sweep")
    assert sweep.main([str(folder), "--kind", "smoke", "--step", str(step),
                       "--gaps", "0,0.33", "--areas", "0,0.002"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("t=")]
    assert len(lines) == 4
    for gap, area in ((0.0, 0.0), (0.33, 0.002)):
        det = make_detector("learned-smoke", config_from_dict({"learned": {
            "smoke_merge_gap_fraction": gap, "smoke_min_area_fraction": area}}))
        labels = hits = false = n = 0
        for _, s in sweep.box_samples([folder], "smoke", step):
            det.reset()
            r = det.process(Frame(s.image, 0, 0.0, s.name))
            bm = match_boxes([d.bbox for d in r.detections], s.label.boxes)
            labels, hits, false, n = labels + bm.labels, hits + bm.hits, \
                false + bm.false_boxes, n + 1
        want = f"roboflow-fire8 {hits / max(labels, 1):.3f} ({false / n:.2f})"
        line = next(ln for ln in lines if re.search(rf"gap={gap:g} area={area:g} ", ln))
        assert want in line, (want, line)
