"""Incidents: the merge rules as a pure function (known answers and properties, no database),
the store and API grouping alarms of one fire, operator decisions flowing to the alarms."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.gcs.merge import (
    AlarmFacts,
    IncidentFacts,
    MergeRules,
    assign_incident,
    distance_m,
    source_of,
)
from firesight.gcs.store import AlarmUpload, Store

from .conftest import Api

R = MergeRules(radius_m=150.0, n_sigma=3.0, window_s=900.0)


def _inc(iid: str = "i1", pos: tuple[float, float] | None = (0.0, 0.0), t: float = 100.0,
         sources: tuple[str, ...] = ("uav-1-run1",), sigma: float | None = 5.0,
         geo: bool = False, kind: str = "fire") -> IncidentFacts:
    return IncidentFacts(iid, kind, t, frozenset(sources), pos, sigma, geo)


def test_source_of() -> None:
    assert source_of("uav-1-3f9a2c1d-T12", "uav-1") == "uav-1-3f9a2c1d"
    assert source_of("mav-7-191-T3", "mav-7") == "mav-7-191"
    assert source_of("uav-1-a1", "uav-1") == "uav-1"


@pytest.mark.parametrize("alarm,expected", [
    # near in space and time, another UAV: joins
    (AlarmFacts("fire", 200.0, "uav-2-x", (100.0, 0.0), 5.0), "i1"),
    # too far (300 m > max(150, 3·√50)): new incident
    (AlarmFacts("fire", 200.0, "uav-2-x", (300.0, 0.0), 5.0), None),
    # far but uncertain (σ 80 → reach 3·√(80²+5²) ≈ 240 m): joins
    (AlarmFacts("fire", 200.0, "uav-2-x", (230.0, 0.0), 80.0), "i1"),
    # near but 20 min later: new
    (AlarmFacts("fire", 1300.0, "uav-2-x", (10.0, 0.0), 5.0), None),
    # smoke is not fire
    (AlarmFacts("smoke", 200.0, "uav-2-x", (10.0, 0.0), 5.0), None),
    # no position, same source (track fragment): joins
    (AlarmFacts("fire", 200.0, "uav-1-run1", None, None), "i1"),
    # no position, another source: new
    (AlarmFacts("fire", 200.0, "uav-1-run2", None, None), None),
    # same source but positively 5 km away: a second fire, new
    (AlarmFacts("fire", 200.0, "uav-1-run1", (5000.0, 0.0), 5.0), None),
    # WGS84 alarm vs local incident: distance unknown, other source: new
    (AlarmFacts("fire", 200.0, "uav-2-x", (-8.0, 42.0), 5.0, geo=True), None),
])
def test_merge_known_answers(alarm: AlarmFacts, expected: str | None) -> None:
    assert assign_incident(alarm, [_inc()], R) == expected


def test_nearest_incident_wins_and_geo_distance() -> None:
    a = AlarmFacts("fire", 200.0, "s", (-8.0, 42.0005), 5.0, geo=True)
    incs = [_inc("far", (-8.0, 42.0012), geo=True, sources=()),
            _inc("near", (-8.0, 42.0), geo=True, sources=())]
    assert assign_incident(a, incs, R) == "near"
    d = distance_m((-8.0, 42.0), True, (-8.0, 42.001), True)
    assert d == pytest.approx(111.2, abs=0.5)  # 0.001° of latitude
    assert distance_m((0.0, 0.0), False, (3.0, 4.0), False) == 5.0
    assert distance_m((0.0, 0.0), True, (3.0, 4.0), False) is None


coord = st.floats(-2000, 2000)


@given(x=coord, y=coord, s=st.floats(0, 100), dt=st.floats(-2000, 2000))
@settings(max_examples=200, deadline=None)
def test_merge_properties(x: float, y: float, s: float, dt: float) -> None:
    """Joining happens exactly when the alarm is within reach and within the window."""
    inc = _inc(sources=(), sigma=s)
    a = AlarmFacts("fire", 100.0 + dt, "other", (x, y), s)
    reach = max(R.radius_m, R.n_sigma * math.hypot(s, s))
    expect = abs(dt) <= R.window_s and math.hypot(x, y) <= reach
    assert (assign_incident(a, [inc], R) == "i1") == expect
    assert assign_incident(a, [], R) is None


def test_store_groups_track_fragments_and_fires(store: Store) -> None:
    # one clip, 13 tracker ids, no positions: one incident
    for k in range(13):
        store.upsert_alarm(AlarmUpload(f"uav-1-run1-T{k}", "uav-1", 1000.0 + k, track_id=k))
    # a second UAV sees a fire 2 km away (with position): a second incident
    store.upsert_alarm(AlarmUpload("uav-2-r-T1", "uav-2", 1005.0, track_id=1,
                                   position=(2000.0, 0.0), position_sigma=5.0))
    store.upsert_alarm(AlarmUpload("uav-3-r-T4", "uav-3", 1006.0, track_id=4,
                                   position=(2030.0, 10.0), position_sigma=8.0))
    assert store.count_incidents() == 2
    incs = {i["n_alarms"]: i for i in store.list_incidents()}
    assert set(incs) == {13, 2}
    assert incs[2]["position"] == [2000.0, 0.0] and incs[2]["uav_ids"] == ["uav-2", "uav-3"]
    # a re-post does not count twice; closing makes the next alarm open a new incident
    store.upsert_alarm(AlarmUpload("uav-1-run1-T0", "uav-1", 1001.0, track_id=0))
    big = incs[13]["incident_id"]
    assert store.get_incident(big)["n_alarms"] == 13  # type: ignore[index]
    store.set_incident_status(big, "closed", "op1")
    store.upsert_alarm(AlarmUpload("uav-1-run1-T99", "uav-1", 1020.0, track_id=99))
    assert store.count_incidents() == 3


def test_incident_api_confirm_flows_to_alarms(api: Api) -> None:
    c = api.client
    for k in range(3):
        r = c.post("/api/v1/alarms", json={"alarm_id": f"uav-1-run9-T{k}", "uav_id": "uav-1",  # type: ignore[attr-defined]
                                           "t": 50.0 + k, "track_id": k}, headers=api.h(api.uav))
        assert r.status_code == 201
    page = c.get("/api/v1/incidents").json()  # type: ignore[attr-defined]
    assert page["total"] == 1
    iid = page["incidents"][0]["incident_id"]
    assert c.post(f"/api/v1/incidents/{iid}/status", json={"status": "confirmed"},  # type: ignore[attr-defined]
                  headers=api.h(api.uav)).status_code == 403
    r = c.post(f"/api/v1/incidents/{iid}/status", json={"status": "confirmed", "note": "seen"},  # type: ignore[attr-defined]
               headers=api.h(api.operator))
    assert r.status_code == 200 and r.json()["status"] == "confirmed"
    inc = c.get(f"/api/v1/incidents/{iid}").json()  # type: ignore[attr-defined]
    assert [a["status"] for a in inc["alarms"]] == ["confirmed"] * 3
    assert [h["event"] for h in inc["history"]] == ["opened", "confirmed"]
    assert c.get("/api/v1/incidents/nope").status_code == 404  # type: ignore[attr-defined]


def test_alarm_joining_a_decided_incident_takes_its_status(store: Store) -> None:
    store.upsert_alarm(AlarmUpload("uav-1-r-T1", "uav-1", 10.0, track_id=1))
    inc = store.get_alarm("uav-1-r-T1")["incident_id"]  # type: ignore[index]
    store.set_incident_status(inc, "dismissed", "op1", "sun glint")
    store.upsert_alarm(AlarmUpload("uav-1-r-T2", "uav-1", 20.0, track_id=2))
    a = store.get_alarm("uav-1-r-T2")
    assert a is not None and a["incident_id"] == inc and a["status"] == "dismissed"
    assert a["status_changes"][-1]["by"] == "op1"
