"""Group commit (:mod:`firesight.gcs.groupcommit`): concurrent alarm uploads are committed
together, and each is answered only after its batch is committed; a failed batch stores none of
its alarms and answers each of them 503; one member's error stays its own."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import sqlite3
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import event

from firesight.gcs.groupcommit import GroupWriter
from firesight.gcs.store import AlarmUpload, Conflict, Store, StoreError

from .conftest import jpeg, make_api


def _up(k: int, uav: str = "uav-1", **kw: Any) -> AlarmUpload:
    return AlarmUpload(f"{uav}-g{k:03d}", uav, float(k), position=(10.0 * k, 0.0),
                       position_sigma=2.0, **kw)


def _committed(db: Path, sql: str) -> int:
    """A count seen by an independent connection: only committed rows."""
    con = sqlite3.connect(db)
    try:
        return int(con.execute(sql).fetchone()[0])
    finally:
        con.close()


@contextmanager
def _first_commit_held(store: Store) -> Iterator[tuple[threading.Event, threading.Event]]:
    """Hold the store's next commit (just before the database commits) until ``release``."""
    entered, release = threading.Event(), threading.Event()
    held = [False]

    def hook(_conn: Any) -> None:
        if not held[0]:
            held[0] = True
            entered.set()
            assert release.wait(30)

    event.listen(store.engine, "commit", hook)
    try:
        yield entered, release
    finally:
        release.set()
        event.remove(store.engine, "commit", hook)


def _queued(store: Store, n: int) -> None:
    assert store._writer is not None
    end = time.monotonic() + 30
    while store._writer._q.qsize() < n:
        assert time.monotonic() < end, "uploads never reached the writer"
        time.sleep(0.005)


def _in_one_batch(store: Store, uploads: list[AlarmUpload]) -> list[Any]:
    """Run ``uploads`` concurrently so that they form one batch (behind a held first commit);
    returns each one's result or exception."""
    with _first_commit_held(store) as (entered, release), \
            cf.ThreadPoolExecutor(len(uploads) + 1) as ex:
        blocker = ex.submit(store.upsert_alarm, AlarmUpload("blocker", "uav-0", 0.0))
        assert entered.wait(30)
        futs = [ex.submit(store.upsert_alarm, u) for u in uploads]
        _queued(store, len(uploads))
        release.set()
        with contextlib.suppress(StoreError):  # the blocker's own batch may fail too
            blocker.result(30)
        out: list[Any] = []
        for f in futs:
            try:
                out.append(f.result(30))
            except Exception as exc:  # noqa: BLE001 - the test looks at each outcome
                out.append(exc)
    return out


def test_sqlite_store_commits_in_groups(store: Store) -> None:
    assert store._writer is not None  # on by default for SQLite
    plain = Store(store._db_path, group_commit=False)  # type: ignore[arg-type]
    assert plain._writer is None
    assert plain.upsert_alarm(_up(1)) == (True, True) and store.count_alarms() == 1
    plain.close()


def test_no_answer_before_the_batch_commits(store: Store) -> None:
    db = store._db_path
    assert db is not None
    n = 12
    with _first_commit_held(store) as (entered, release), cf.ThreadPoolExecutor(n + 1) as ex:
        first = ex.submit(store.upsert_alarm, _up(0))
        assert entered.wait(30)  # the first batch is about to commit, and is held there
        rest = [ex.submit(store.upsert_alarm, _up(k)) for k in range(1, n + 1)]
        _queued(store, n)
        time.sleep(0.2)
        # nobody is answered while nothing is committed (the independent reader sees nothing)
        assert not first.done() and not any(f.done() for f in rest)
        assert _committed(db, "SELECT COUNT(*) FROM alarms") == 0
        release.set()
        assert first.result(30) == (True, True)
        assert [f.result(30) for f in rest] == [(True, True)] * n
    assert _committed(db, "SELECT COUNT(*) FROM alarms") == n + 1
    assert store._writer is not None and store._writer.stats.largest == n  # one group of n
    assert store._writer.stats.batches == 2


def test_failed_batch_answers_every_member_and_stores_none(store: Store,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    db = store._db_path
    assert db is not None
    shas = [store.put_image(jpeg(k))[0] for k in range(8)]
    ups = [_up(k, images=[shas[k]], uav_position=(1.0, 2.0, 50.0)) for k in range(8)]
    real = store.engine.dialect.do_commit

    def disk_error(dbapi_conn: Any) -> None:
        raise sqlite3.OperationalError("disk I/O error")

    monkeypatch.setattr(store.engine.dialect, "do_commit", disk_error)
    out = _in_one_batch(store, ups)
    assert all(isinstance(r, StoreError) for r in out), out
    assert all("could not be committed" in str(r) for r in out)
    assert len({id(r) for r in out}) == len(out)  # each caller raises its own exception
    assert store._writer is not None and store._writer.stats.failed_batches == 2
    for table in ("alarms", "images", "alarm_images", "alarm_positions", "uav_positions",
                  "incidents", "incident_history"):
        assert _committed(db, f"SELECT COUNT(*) FROM {table}") == 0, table
    # the writer survives: the same uploads, retried, are stored (as new: nothing was left)
    monkeypatch.setattr(store.engine.dialect, "do_commit", real)
    assert [store.upsert_alarm(u) for u in ups] == [(True, True)] * 8
    assert _committed(db, "SELECT COUNT(*) FROM alarm_images") == 8


def test_failed_commit_is_a_503_over_http(store: Store, monkeypatch: pytest.MonkeyPatch) -> None:
    client, api = make_api(store)
    body = {"alarm_id": "uav-1-h1", "uav_id": "uav-1", "t": 1.0}
    real = store.engine.dialect.do_commit

    def disk_error(dbapi_conn: Any) -> None:
        raise sqlite3.OperationalError("disk I/O error")

    with client:  # type: ignore[attr-defined]
        monkeypatch.setattr(store.engine.dialect, "do_commit", disk_error)
        r = client.post("/api/v1/alarms", json=body, headers=api.h(api.uav))  # type: ignore[attr-defined]
        assert r.status_code == 503 and r.headers["retry-after"] == "1", r.text
        monkeypatch.setattr(store.engine.dialect, "do_commit", real)
        assert store.get_alarm("uav-1-h1") is None
        r = client.post("/api/v1/alarms", json=body, headers=api.h(api.uav))  # type: ignore[attr-defined]
        assert r.status_code == 201 and r.json()["created"] is True


def test_a_members_error_stays_its_own(store: Store) -> None:
    db = store._db_path
    assert db is not None
    store.upsert_alarm(_up(1))  # uav-1-g001 belongs to uav-1
    sha = store.put_image(jpeg(5))[0]
    thief = AlarmUpload("uav-1-g001", "uav-2", 5.0, images=[sha], uav_position=(0, 0, 9.0))
    out = _in_one_batch(store, [_up(2), thief, _up(3), _up(3), _up(4)])
    assert out[0] == (True, True) and out[2:] == [(True, True), (False, False), (True, True)]
    assert isinstance(out[1], Conflict)
    # the refused member left nothing (its image row and UAV position were rolled back)
    assert _committed(db, "SELECT COUNT(*) FROM images") == 0
    assert _committed(db, "SELECT COUNT(*) FROM uav_positions WHERE uav_id = 'uav-2'") == 0
    assert sorted(store.all_alarm_ids()) == ["blocker", "uav-1-g001", "uav-1-g002",
                                             "uav-1-g003", "uav-1-g004"]
    assert store.get_alarm("uav-1-g001")["uav_id"] == "uav-1"  # type: ignore[index]


def test_events_after_commit_as_before(store: Store) -> None:
    seen: list[dict[str, Any]] = []
    store.subscribe(seen.append)
    out = _in_one_batch(store, [_up(1), _up(2), _up(2)])
    assert out == [(True, True), (True, True), (False, False)]
    alarms = sorted(e["alarm_id"] for e in seen if e["type"] == "alarm")
    assert alarms == ["blocker", "uav-1-g001", "uav-1-g002"]  # the unchanged retry: no event
    assert {e["type"] for e in seen} == {"alarm", "incident"}


def test_closed_store_refuses_writes(tmp_path: Path) -> None:
    s = Store(tmp_path / "c.db")
    s.upsert_alarm(_up(1))
    s.close()
    with pytest.raises(StoreError, match="closed"):
        s.upsert_alarm(_up(2))


def test_writer_validates_batch_size(store: Store) -> None:
    with pytest.raises(ValueError):
        GroupWriter(store.engine, max_batch=0)
