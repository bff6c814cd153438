"""Splitting one source by recording event (the real smoke-mask set: half its fires validate)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.train.data import SourceData, TrainItem, event_of, load_sources, split_by_event


def test_event_of_hpwren_names() -> None:
    assert event_of("20200829_inside-Mexico_cp-s-mobo-c__1598724896_+01080") == \
        "20200829_inside-Mexico"
    assert event_of("20200829_inside-Mexico_pi-s-mobo-c__1598724667_+01860") == \
        "20200829_inside-Mexico"
    assert event_of("20180614_Hope_wc-e-mobo-c__1529001380_+00420") == "20180614_Hope"
    # a name without the <event>_<camera>__<time> form is its own event
    assert event_of("image_00001") == "image_00001"
    assert event_of("plain") == "plain"


def _item(name: str) -> TrainItem:
    return TrainItem(np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2, 2), np.uint8), name)


names = st.lists(st.tuples(st.sampled_from(["20170722_FIRE", "20180614_Hope", "20180614_Bridle",
                                             "20200829_inside-Mexico", "x_y"]),
                           st.sampled_from(["cp-s-mobo-c", "pi-s-mobo-c", "hp-n"]),
                           st.integers(0, 10**6)), min_size=1, max_size=30)


@settings(max_examples=60, deadline=None)
@given(names)
def test_split_is_a_partition_by_event(parts: list[tuple[str, str, int]]) -> None:
    items = [_item(f"{e}_{c}__{t}_+00900") for e, c, t in parts]
    src = SourceData("smoke-masks/s", "image-masks", Path("."), items)
    a, b = split_by_event(src)
    assert (a.name, b.name) == ("smoke-masks/s:events-1", "smoke-masks/s:events-2")
    assert sorted(map(id, a.items + b.items)) == sorted(map(id, items))  # nothing lost or doubled
    ea = {event_of(i.name) for i in a.items}
    eb = {event_of(i.name) for i in b.items}
    assert not ea & eb  # one fire never on both sides
    # events alternate in name order: the halves differ by at most one event
    assert abs(len(ea) - len(eb)) <= 1 and len(ea) >= len(eb)


def _smoke_folder(root: Path) -> Path:
    f = root / "smoke-masks" / "cams"
    (f / "images").mkdir(parents=True)
    (f / "masks").mkdir()
    stems = ["20170722_FIRE_hp-e__1_+1", "20180614_Hope_wc-e__2_+1", "20180614_Hope_wc-n__3_+1",
             "20200829_inside-Mexico_cp-s__4_+1"]
    for k, s in enumerate(stems):
        img = np.full((32, 32, 3), 40 * k, np.uint8)
        m = np.zeros((32, 32), np.uint8)
        m[4:10, 4:12] = 255
        cv2.imwrite(str(f / "images" / f"{s}.jpg"), img)
        cv2.imwrite(str(f / "masks" / f"{s}.png"), m)
    return root


def test_load_sources_selects_event_parts(tmp_path: Path) -> None:
    root = _smoke_folder(tmp_path)
    split = ["smoke-masks/cams"]
    whole = list(load_sources(root, max_side=64))
    assert [s.name for s in whole] == ["smoke-masks/cams"] and len(whole[0].items) == 4
    parts = {s.name: s for s in load_sources(root, max_side=64, split_events=split)}
    assert sorted(parts) == ["smoke-masks/cams:events-1", "smoke-masks/cams:events-2"]
    # events in name order: 20170722_FIRE → 1, 20180614_Hope → 2 (both its cameras), Mexico → 1
    assert [i.name for i in parts["smoke-masks/cams:events-2"].items] == [
        "20180614_Hope_wc-e__2_+1", "20180614_Hope_wc-n__3_+1"]
    val = list(load_sources(root, max_side=64, split_events=split,
                            include=["smoke-masks/cams:events-1"]))
    train = list(load_sources(root, max_side=64, split_events=split,
                              exclude=["smoke-masks/cams:events-1"]))
    assert [s.name for s in val] == ["smoke-masks/cams:events-1"]
    assert [s.name for s in train] == ["smoke-masks/cams:events-2"]
    # the unsplit name selects nothing once the source is split
    assert list(load_sources(root, max_side=64, split_events=split,
                             include=["smoke-masks/cams"])) == []
