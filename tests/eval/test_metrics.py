"""Metrics against hand-computed answers, including the degenerate cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.errors import InputError
from firesight.eval import metrics as M


def masks(pred_rows: list[str]) -> np.ndarray:
    return np.array([[c == "1" for c in r] for r in pred_rows])


def test_pixel_counts_known_answer() -> None:
    label = masks(["1100", "1100", "0000"])
    pred = masks(["1000", "1110", "0001"])
    c = M.pixel_counts(pred, label)
    assert (c.tp, c.fp, c.fn, c.tn) == (3, 2, 1, 6)
    assert M.precision(c) == pytest.approx(3 / 5)
    assert M.recall(c) == pytest.approx(3 / 4)
    assert M.f1_score(c) == pytest.approx(2 * 3 / (2 * 3 + 2 + 1))
    assert M.iou(c) == pytest.approx(3 / 6)
    assert M.fpr(c) == pytest.approx(2 / 8)
    assert M.mcc(c) == pytest.approx((3 * 6 - 2 * 1) / math.sqrt(5 * 4 * 8 * 7))


def test_empty_prediction() -> None:
    label = masks(["0110", "0000"])
    c = M.pixel_counts(np.zeros_like(label), label)
    assert (c.tp, c.fp, c.fn, c.tn) == (0, 0, 2, 6)
    assert M.precision(c) is None          # nothing predicted: undefined, not 0 or 1
    assert M.recall(c) == 0.0
    assert M.f1_score(c) == 0.0
    assert M.iou(c) == 0.0
    assert M.mcc(c) is None
    assert M.fpr(c) == 0.0


def test_empty_label() -> None:
    pred = masks(["1000", "0000"])
    c = M.pixel_counts(pred, np.zeros_like(pred))
    assert M.recall(c) is None
    assert M.precision(c) == 0.0
    assert M.f1_score(c) == 0.0
    assert M.fpr(c) == pytest.approx(1 / 8)
    both = M.pixel_counts(np.zeros_like(pred), np.zeros_like(pred))
    assert M.f1_score(both) is None and M.iou(both) is None and M.precision(both) is None


def test_all_positive() -> None:
    ones = np.ones((3, 3), bool)
    c = M.pixel_counts(ones, ones)
    assert (c.tp, c.fp, c.fn, c.tn) == (9, 0, 0, 0)
    assert M.f1_score(c) == 1.0 and M.iou(c) == 1.0 and M.precision(c) == 1.0
    assert M.fpr(c) is None and M.mcc(c) is None
    half = masks(["111", "000", "000"])
    c2 = M.pixel_counts(ones, half)          # predict everything: recall 1, precision = prevalence
    assert M.recall(c2) == 1.0 and M.precision(c2) == pytest.approx(3 / 9)
    assert M.fpr(c2) == 1.0


def test_perfect_and_inverted_mcc() -> None:
    g = masks(["1100", "0011"])
    assert M.mcc(M.pixel_counts(g, g)) == pytest.approx(1.0)
    assert M.mcc(M.pixel_counts(~g, g)) == pytest.approx(-1.0)


def test_shape_mismatch_is_named() -> None:
    with pytest.raises(InputError, match="prediction"):
        M.pixel_counts(np.zeros((2, 2), bool), np.zeros((2, 3), bool))


def test_counts_add_and_mean_defined() -> None:
    a, b = M.Counts(1, 2, 3, 4), M.Counts(10, 0, 0, 5)
    assert a + b == M.Counts(11, 2, 3, 9)
    assert M.mean_defined([0.5, None, 1.0]) == (0.75, 2)
    assert M.mean_defined([None]) == (None, 0)


def test_box_iou_and_centre() -> None:
    assert M.box_iou((0, 0, 10, 10), (0, 0, 10, 10)) == 1.0
    assert M.box_iou((0, 0, 10, 10), (5, 0, 10, 10)) == pytest.approx(50 / 150)
    assert M.box_iou((0, 0, 10, 10), (20, 20, 5, 5)) == 0.0
    assert M.box_centre_inside((2, 2, 2, 2), (0, 0, 10, 10))
    assert not M.box_centre_inside((9, 9, 10, 10), (0, 0, 10, 10))


def test_match_boxes_known_answer() -> None:
    labels = [(0, 0, 10, 10), (50, 50, 10, 10), (100, 0, 20, 20)]
    dets = [
        (1, 1, 10, 10),      # IoU 81/119 ≥ 0.1 → hits label 0
        (52, 52, 60, 60),    # IoU 64/3636 < 0.1 but centre (82, 82) outside → false
        (105, 5, 4, 4),      # tiny, IoU 16/400 < 0.1, centre inside label 2 → hit
        (300, 300, 5, 5),    # nowhere → false
    ]
    m = M.match_boxes(dets, labels)
    assert m == M.BoxMatch(labels=3, hits=2, detections=4, false_boxes=2)
    assert M.match_boxes([], labels) == M.BoxMatch(3, 0, 0, 0)
    assert M.match_boxes(dets, []) == M.BoxMatch(0, 0, 4, 4)


def test_two_detections_on_one_box_count_one_hit() -> None:
    m = M.match_boxes([(0, 0, 5, 5), (5, 5, 5, 5)], [(0, 0, 10, 10)])
    assert m.hits == 1 and m.false_boxes == 0


def test_frames_to_first_alarm() -> None:
    label = [False, False, True, True, True, True]
    assert M.frames_to_first_alarm(label, [False, False, False, False, True, True]) == 2
    assert M.frames_to_first_alarm(label, [False, False, True, True, True, True]) == 0
    # an alarm before the fire is a false alarm, not a detection of it
    assert M.frames_to_first_alarm(label, [True, False, False, True, False, False]) == 1
    assert M.frames_to_first_alarm(label, [False] * 6) is None
    assert M.frames_to_first_alarm([False] * 3, [True] * 3) is None
    assert M.frames_to_first_alarm([None, True], [False, True]) == 0


def test_false_alarms_per_1000() -> None:
    label = [False] * 10 + [True] * 5
    alarm = [False, True, True, False, True, False, False, False, False, False] + [True] * 5
    rate, onsets, free = M.false_alarms_per_1000(label, alarm)
    assert (onsets, free) == (2, 10) and rate == pytest.approx(200.0)
    assert M.false_alarms_per_1000([True, True], [True, True]) == (None, 0, 0)
    # unlabelled frames (None) are not fire-free
    assert M.false_alarms_per_1000([None, False], [True, True]) == (0.0, 0, 1)


def test_frames_per_second() -> None:
    assert M.frames_per_second(100, 4.0) == 25.0
    assert M.frames_per_second(10, 0.0) is None


def test_pr_curve_known_answer() -> None:
    thr, p, r = M.pr_curve([0.9, 0.8, None, 0.3, 0.8], [True, False, True, True, True])
    assert thr == [0.9, 0.8, 0.3]
    assert p == pytest.approx([1.0, 2 / 3, 3 / 4])
    assert r == pytest.approx([1 / 4, 2 / 4, 3 / 4])
    assert M.pr_curve([0.5], [False]) == ([], [], [])


# ------------------------------------------------------------- the empty-denominator rule


EMPTY = M.Counts(0, 0, 0, 0)


@pytest.mark.parametrize(("fn", "counts"), [
    (M.precision, M.Counts(0, 0, 3, 5)),      # nothing predicted
    (M.recall, M.Counts(0, 2, 0, 5)),         # nothing labelled
    (M.f1_score, M.Counts(0, 0, 0, 9)),       # both empty
    (M.iou, M.Counts(0, 0, 0, 9)),
    (M.fpr, M.Counts(4, 0, 1, 0)),            # no negatives
    (M.mcc, M.Counts(0, 0, 3, 5)),            # a zero factor in the denominator
])
def test_every_ratio_with_an_empty_denominator_is_none(fn, counts) -> None:
    assert fn(counts) is None
    assert fn(EMPTY) is None


def test_none_is_never_zero_nan_or_one() -> None:
    assert M.ratio(0, 0) is None and M.ratio(0, 5) == 0.0
    assert M.rounded(None, 3) is None and M.rounded(2 / 3, 3) == 0.667
    assert M.mean_defined([None, None]) == (None, 0)
    assert M.mean_defined([None, 1.0, 0.0]) == (0.5, 2)
    assert all(v is None for v in M.counts_metrics(EMPTY).values())
    assert M.false_alarms_per_1000([True, None], [True, True]) == (None, 0, 0)
    assert M.frames_per_second(10, 0.0) is None
    assert M.pr_curve([0.5], [False]) == ([], [], [])  # no positives: no curve, not a 0 line


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 20), st.integers(0, 20), st.integers(0, 20), st.integers(0, 20))
def test_ratios_are_none_exactly_when_their_denominator_is_zero(tp, fp, fn, tn) -> None:
    c = M.Counts(tp, fp, fn, tn)
    for value, den in ((M.precision(c), tp + fp), (M.recall(c), tp + fn),
                       (M.f1_score(c), 2 * tp + fp + fn), (M.iou(c), tp + fp + fn),
                       (M.fpr(c), fp + tn)):
        assert (value is None) == (den == 0)
        assert value is None or (0.0 <= value <= 1.0 and not math.isnan(value))


# ------------------------------------------------------------------- the distractor category


def test_hits_on_distractors_are_their_own_category() -> None:
    fire = [(10, 10, 6, 6)]
    hot = [(50, 50, 10, 10), (80, 0, 10, 10)]
    dets = [(11, 11, 4, 4),      # on the fire
            (52, 52, 5, 5),      # on hot object 0: a false box, on a distractor
            (100, 100, 5, 5),    # on nothing
            (8, 8, 60, 60)]      # covers the fire, IoU 36/3600, centre (38, 38) outside
    m = M.match_boxes(dets, fire, distractors=hot)
    assert (m.labels, m.hits, m.detections) == (1, 1, 4)
    assert m.false_boxes == 3                       # everything not on the fire box
    assert m.distractors == 2 and m.distractor_hits == 1
    assert m.on_distractors == 1 and m.other_false == 2   # 52,52 is on hot object 0
    touch = M.match_boxes(dets, fire, distractors=hot, rule="overlap")
    assert touch.hits == 1 and touch.false_boxes == 2    # the big box touches the fire now
    assert touch.on_distractors == 1 and touch.other_false == 1
    # target and distractor counts do not mix: without distractors nothing else changes
    plain = M.match_boxes(dets, fire)
    assert (plain.hits, plain.false_boxes, plain.on_distractors) == (1, 3, 0)


def test_a_detection_on_target_and_distractor_is_a_hit_not_a_false_box() -> None:
    m = M.match_boxes([(0, 0, 20, 20)], [(0, 0, 10, 10)], distractors=[(10, 10, 10, 10)])
    assert m.hits == 1 and m.false_boxes == 0 and m.on_distractors == 0
    assert m.distractor_hits == 1           # the distractor was hit all the same


def test_hit_rules() -> None:
    fire = [(10, 10, 6, 6)]
    big = [(0, 0, 80, 80)]     # touches the fire, IoU 36/6400, centre (40, 40) outside
    assert M.match_boxes(big, fire, rule="overlap").hits == 1
    assert M.match_boxes(big, fire, rule="iou").hits == 0
    assert M.match_boxes(big, fire).hits == 0
    edge = [(16, 10, 5, 5)]    # shares only an edge: no area
    assert M.match_boxes(edge, fire, rule="overlap").hits == 0
    with pytest.raises(InputError, match="hit rule"):
        M.match_boxes(big, fire, rule="touch")


def test_track_alarm_replay_n_of_m() -> None:
    r = M.TrackAlarmReplay(n=2, m=3, min_area=10)
    assert not r.update(0, 7, 50)
    assert not r.update(1, 7, 5)        # too small: not counted
    assert r.update(2, 7, 50)           # frames 0 and 2 within the last 3
    assert not r.update(3, 7, 5)        # frames 1..3: only frame 2 counts
    assert r.born(7) == 0
