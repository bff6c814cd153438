"""Opening (25), the blob counter, the tracker and the alarm logic (spec §4) on synthetic discs."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from firesight.config import Config
from firesight.errors import InputError
from firesight.pipeline.blobs import count_blobs
from firesight.pipeline.detector import MaskTracker, Stopwatch
from firesight.pipeline.morphology import opening, structuring_element
from firesight.pipeline.tracking import AlarmLogic, Tracker, bbox_iou
from firesight.types import Frame


def disc(h: int, w: int, cx: float, cy: float, r: float) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    return (xx - cx) ** 2 + (yy - cy) ** 2 <= r * r


def test_opening_removes_specks_keeps_discs():
    m = disc(60, 60, 30, 30, 10)
    m[5, 5] = m[50, 7] = True
    out = opening(m, 3)
    assert not out[5, 5] and not out[50, 7]
    assert out[30, 30] and out.sum() > 0.9 * disc(60, 60, 30, 30, 10).sum()
    assert opening(m, 1).sum() == m.sum()


def test_structuring_element_validation():
    assert structuring_element(5, "rect").sum() == 25
    with pytest.raises(InputError):
        structuring_element(0)
    with pytest.raises(InputError):
        structuring_element(3, "hexagon")  # type: ignore[arg-type]


def test_blob_counter_counts_area_bbox_centroid():
    m = disc(50, 80, 20, 20, 5) | disc(50, 80, 60, 30, 8)
    m[45:48, 2:5] = True  # 9-pixel square
    blobs = count_blobs(m)
    assert len(blobs) == 3
    big = blobs[0]
    assert big.area == disc(50, 80, 60, 30, 8).sum()
    assert big.bbox == (52, 22, 17, 17)
    assert big.centroid == pytest.approx((60, 30), abs=1e-6)
    sq = [b for b in blobs if b.area == 9][0]
    assert sq.bbox == (2, 45, 3, 3)
    assert len(count_blobs(m, min_area=10)) == 2
    assert count_blobs(np.zeros((5, 5), bool)) == []


def test_bbox_iou():
    assert bbox_iou((0, 0, 10, 10), (0, 0, 10, 10)) == 1.0
    assert bbox_iou((0, 0, 10, 10), (20, 20, 5, 5)) == 0.0
    assert bbox_iou((0, 0, 10, 10), (5, 0, 10, 10)) == pytest.approx(50 / 150)


def test_tracker_keeps_ids_of_two_moving_discs():
    tr = Tracker(max_distance=30)
    ids_a, ids_b = set(), set()
    for k in range(30):
        m = disc(120, 200, 20 + 3 * k, 40, 8) | disc(120, 200, 180 - 2 * k, 90, 10)
        pairs = tr.update(count_blobs(m), k)
        assert len(pairs) == 2
        for blob, track in pairs:
            (ids_a if blob.centroid[1] < 60 else ids_b).add(track.id)
    assert len(ids_a) == 1 and len(ids_b) == 1 and ids_a != ids_b


def test_tracker_survives_short_gap_and_drops_old_tracks():
    tr = Tracker(max_missed=3)
    m = disc(60, 60, 30, 30, 6)
    first = tr.update(count_blobs(m), 0)[0][1].id
    tr.update([], 1)
    tr.update([], 2)
    assert tr.update(count_blobs(m), 3)[0][1].id == first
    for k in range(4, 9):
        tr.update([], k)
    assert tr.update(count_blobs(m), 9)[0][1].id != first


def test_alarm_after_n_frames_not_before():
    cfg = Config()
    tail = MaskTracker(cfg)
    n = cfg.alarm.n
    img = np.zeros((80, 80, 3), np.uint8)
    alarms = []
    for k in range(12):
        m = disc(80, 80, 40 + k, 40, 6)
        res = tail(Frame(img, k, k / 25, f"{k}"), m, Stopwatch())
        alarms.append(res.alarm)
        assert len(res.detections) == 1 and res.detections[0].track_id == 1
    assert alarms.index(True) == n - 1
    assert all(alarms[n - 1:])


def test_alarm_needs_min_area():
    logic = AlarmLogic(n=2, m=3, min_area=1000)
    tr = Tracker(window=3)
    m = disc(80, 80, 40, 40, 6)
    for k in range(5):
        (_, track), = tr.update(count_blobs(m), k)
    assert track.hits == 3 and not logic.check(track)
    assert AlarmLogic(n=2, m=3, min_area=10).check(track)


def test_alarm_n_of_m_tolerates_dropouts():
    logic = AlarmLogic(n=3, m=5, min_area=0)
    tr = Tracker(window=5)
    m = disc(40, 40, 20, 20, 5)
    seen = [True, False, True, False, True]
    result = []
    for k, s in enumerate(seen):
        pairs = tr.update(count_blobs(m) if s else [], k)
        result.append(bool(pairs) and logic.check(pairs[0][1]))
    assert result == [False, False, False, False, True]


def test_alarm_logic_validation():
    with pytest.raises(InputError):
        AlarmLogic(n=5, m=3)


def test_reset_forgets_tracks_but_never_reuses_ids():
    tr = Tracker()
    m = disc(60, 60, 30, 30, 6)
    first = tr.update(count_blobs(m), 0)[0][1].id
    tr.reset()
    assert not tr.tracks
    assert tr.update(count_blobs(m), 0)[0][1].id == first + 1


def test_fragments_of_one_fire_share_a_track_separate_fires_do_not():
    # two fragments 4 px apart (one fire) and a third blob 60 px away (another fire)
    m = np.zeros((80, 160), bool)
    m[20:40, 20:30] = True
    m[20:40, 34:44] = True
    m[20:40, 104:114] = True
    grouped = Tracker(group_gap=8).update(count_blobs(m), 0)
    ids = {b.bbox[0]: t.id for b, t in grouped}
    assert ids[20] == ids[34] != ids[104]
    fire = next(t for b, t in grouped if b.bbox[0] == 20)
    assert fire.blob.area == 400 and fire.blob.bbox == (20, 20, 24, 20)  # union of the fragments
    separate = Tracker(group_gap=-1).update(count_blobs(m), 0)
    assert len({t.id for _, t in separate}) == 3


def test_grouped_track_keeps_its_id_while_fragments_flicker():
    tr = Tracker(group_gap=8)
    ids = set()
    for k in range(12):
        m = np.zeros((80, 80), bool)
        m[30:50, 30:40] = True
        if k % 2:  # a fragment that comes and goes next to the fire
            m[30:50, 43:48] = True
        ids |= {t.id for _, t in tr.update(count_blobs(m), k)}
    assert ids == {1}


def test_group_blobs_is_transitive():
    from firesight.pipeline.tracking import group_blobs
    from firesight.types import Blob

    blobs = [Blob(1, 4, (0, 0, 2, 2), (1, 1)), Blob(2, 4, (5, 0, 2, 2), (6, 1)),
             Blob(3, 4, (10, 0, 2, 2), (11, 1)), Blob(4, 4, (50, 0, 2, 2), (51, 1))]
    assert group_blobs(blobs, 3) == [[0, 1, 2], [3]]
    assert group_blobs(blobs, 2) == [[0], [1], [2], [3]]


@pytest.mark.parametrize("shape", [(1, 1), (5, 7), (58, 75)])
def test_blob_labels_empty_mask_same_as_opencv(shape):
    """The empty-mask shortcut returns exactly what connectedComponentsWithStats does."""
    from firesight.pipeline.blobs import blob_labels

    m = np.zeros(shape, bool)
    got = blob_labels(m)
    ref = cv2.connectedComponentsWithStats(m.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    assert got[0] == ref[0]
    for a, b in zip(got[1:], ref[1:], strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)


def test_frame_relative_grouping_changes_detections_not_the_mask():
    """``merge_gap_fraction``: pieces ≤ fraction × long side apart are one detection;
    ``min_area_fraction``: smaller blobs are no detection; the mask is the same."""
    h, w = 100, 200
    m = disc(h, w, 40, 50, 8) | disc(h, w, 100, 50, 8) | disc(h, w, 180, 90, 2)
    img = np.zeros((h, w, 3), np.uint8)
    frame = Frame(img, 0, 0.0, "0")
    plain = MaskTracker(Config())(frame, m, Stopwatch())
    assert len(plain.detections) == 3  # two discs 44 px apart and a speck of 13 px
    # 0.25 × 200 = 50 px ≥ the 44-px gap: the two discs are one detection
    merged = MaskTracker(Config(), merge_gap_fraction=0.25)(frame, m, Stopwatch())
    assert sorted(d.area for d in merged.detections) == sorted(
        [int(disc(h, w, 180, 90, 2).sum()),
         int((disc(h, w, 40, 50, 8) | disc(h, w, 100, 50, 8)).sum())])
    # 0.2 × 200 = 40 px < 44: still two
    assert len(MaskTracker(Config(), merge_gap_fraction=0.2)(frame, m, Stopwatch()).detections) == 3
    # area ≥ 0.001 × 20 000 = 20 px: the speck (13 px) is no detection, the discs are
    big = MaskTracker(Config(), min_area_fraction=0.001)(frame, m, Stopwatch())
    assert len(big.detections) == 2 and min(d.area for d in big.detections) > 20
    for r in (merged, big):
        assert np.array_equal(r.mask, plain.mask)
    with pytest.raises(ValueError, match="fraction"):
        MaskTracker(Config(), merge_gap_fraction=1.5)


def test_detected_mask_keeps_only_the_pixels_of_detections():
    h, w = 60, 80
    m = disc(h, w, 20, 30, 6) | disc(h, w, 65, 10, 1.5)  # a disc and a speck of < 10 px
    frame = Frame(np.zeros((h, w, 3), np.uint8), 0, 0.0, "0")
    cfg = Config()
    plain = MaskTracker(cfg)(frame, m, Stopwatch())
    only = MaskTracker(cfg, detected_mask=True)(frame, m, Stopwatch())
    assert len(plain.detections) == len(only.detections) == 1
    assert plain.mask[10, 65] and not only.mask[10, 65]
    assert np.array_equal(only.mask, plain.mask & disc(h, w, 20, 30, 7))
    speck = MaskTracker(cfg, detected_mask=True)(frame, disc(h, w, 65, 10, 1.5), Stopwatch())
    assert not speck.detections and not speck.mask.any()
    # nothing dropped: the same mask
    whole = disc(h, w, 20, 30, 6)
    assert np.array_equal(MaskTracker(cfg, detected_mask=True)(frame, whole, Stopwatch()).mask,
                          MaskTracker(cfg)(frame, whole, Stopwatch()).mask)
