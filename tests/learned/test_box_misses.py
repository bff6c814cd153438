"""``scripts/learned_box_misses.py``: every labelled box lands in exactly one category, the stage
that lost it — known answers on a built frame result, and on real roboflow boxes the hit line
equals the method's own box hits."""

from __future__ import annotations

import re

import numpy as np

from firesight.eval.metrics import match_boxes
from firesight.methods.registry import make_detector
from firesight.types import Detection, Frame, FrameResult
from tests.conftest import load_script, require_data


def _result(mask, stages, dets=()) -> FrameResult:
    frame = Frame(np.zeros((100, 200, 3), np.uint8), 0, 0.0, "f")
    return FrameResult(frame, mask, tuple(dets), stages=stages)


def test_each_box_is_put_at_the_stage_that_lost_it() -> None:
    m = load_script("learned_box_misses")
    z = np.zeros((100, 200), bool)
    p = np.zeros((100, 200), np.float32)
    cand, opened, verified, mask = z.copy(), z.copy(), z.copy(), z.copy()
    # box A (hit): a detection inside it
    mask[10:20, 10:20] = verified[10:20, 10:20] = opened[10:20, 10:20] = cand[10:20, 10:20] = True
    p[10:20, 10:20] = 0.9
    # box B: mask pixels inside, but the only detection covering them is far larger
    mask[10:14, 60:64] = True
    # box C: verified, left the mask; D: opened, declined; E: candidate, opened away
    verified[50:52, 10:12] = opened[50:52, 10:12] = cand[50:52, 10:12] = True
    opened[50:55, 60:65] = cand[50:55, 60:65] = True
    cand[50, 110] = True
    # boxes F, G, H: no candidate, network p in the three bands
    p[80, 10], p[80, 60], p[80, 110] = 0.2, 0.1, 0.01
    boxes = [(8, 8, 14, 14), (58, 8, 8, 8), (8, 48, 6, 6), (58, 48, 9, 9), (108, 48, 5, 5),
             (8, 78, 5, 5), (58, 78, 5, 5), (108, 78, 5, 5)]
    dets = [Detection("fire", 1, (10, 10, 10, 10), 100), Detection("fire", 2, (0, 0, 200, 40), 16)]
    r = _result(mask, {"fire": cand, "opening": opened, "fire/verified": verified, "score": p},
                dets)
    got = m.classify(r, boxes, "fire", 0.3)
    # the big detection's centre (100, 20) is in no box and its IoU with B is tiny
    assert got == ["hit", "mask in box, not hit", "verified, no detection",
                   "declined by the verifier", "opened away", "network p in [0.15, 0.3)",
                   "network p in [0.05, 0.15)", "network p in [0, 0.05)"]
    assert got[1:] == m.categories(0.3)[1:]


def test_without_a_verifier_a_candidate_box_is_opened_away_not_declined() -> None:
    m = load_script("learned_box_misses")
    z = np.zeros((100, 200), bool)
    cand = z.copy()
    cand[50:55, 60:65] = True  # survives nothing: the method's mask is empty
    r = _result(z, {"fire": cand, "score": np.zeros((100, 200), np.float32)})
    assert m.classify(r, [(58, 48, 9, 9)], "fire", 0.5) == ["opened away"]


def test_on_real_boxes_the_hit_line_is_the_methods_hit_rate(capsys) -> None:
    folder = require_data("visible-fire-boxes", "roboflow-fire8")
    m = load_script("learned_box_misses")
    step = 40
    assert m.main([str(folder), "--step", str(step)]) == 0
    out = capsys.readouterr().out
    total = int(re.search(r"fire: (\d+) labelled boxes", out).group(1))
    rows = dict(re.findall(r"^\| ([^|]+?) \| (\d+) \|", out, re.M))
    assert sum(int(v) for v in rows.values()) == total > 0
    det = make_detector("learned")
    labels = hits = 0
    from firesight.eval.datasets import open_dataset

    for clip in open_dataset(folder).clips:
        if clip.target != "fire":
            continue
        for i, s in enumerate(clip.samples("visible")):
            if i % step or s.label is None or not s.label.boxes:
                continue
            det.reset()
            r = det.process(Frame(s.image, s.index, s.t, s.name, clip.name, s.ir))
            bm = match_boxes([d.bbox for d in r.detections if d.kind == "fire"], s.label.boxes)
            labels, hits = labels + bm.labels, hits + bm.hits
    assert (labels, hits) == (total, int(rows["hit"]))
