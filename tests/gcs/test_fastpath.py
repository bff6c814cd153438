"""The upload fast path: the token cache (revocation still takes effect: at once in the serving
process, within ``TOKEN_CACHE_S`` from another one), the ``async`` alarm route awaiting the group
commit on the event loop (answered only after the commit, errors its own), the image header
cache, and the incident ``sources`` parsed once per value."""

from __future__ import annotations

import asyncio
import sqlite3
from pathlib import Path
from typing import Any

import pytest

from firesight.gcs import incidents
from firesight.gcs.store import AlarmUpload, Conflict, NotFound, Store, StoreError
from firesight.gcs.tokens import TOKEN_CACHE_S, TokenCache, TokenInfo

from .conftest import jpeg, make_api
from .test_groupcommit import _committed, _first_commit_held, _up


class _Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def _count_lookups(store: Store, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    calls: list[str] = []
    real = store._lookup_token

    def counted(digest: str) -> TokenInfo | None:
        calls.append(digest)
        return real(digest)

    monkeypatch.setattr(store, "_lookup_token", counted)
    return calls


# --- the token cache ---------------------------------------------------------------------


def test_known_token_is_answered_from_the_cache(store: Store,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    tok = store.create_token("op", "operator")
    calls = _count_lookups(store, monkeypatch)
    for _ in range(5):
        assert store.check_token(tok) == TokenInfo("op", "operator")
    assert len(calls) == 1  # one query, four cache hits
    assert store.cached_token(tok) == (True, TokenInfo("op", "operator"))
    assert store.cached_token("") == (True, None) and store.cached_token("x" * 201) == (True, None)


def test_unknown_tokens_are_never_cached(store: Store, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = _count_lookups(store, monkeypatch)
    for _ in range(3):
        assert store.check_token("fs_not-a-token") is None
    assert len(calls) == 3 and len(store.token_cache) == 0
    assert store.cached_token("fs_not-a-token") == (False, None)
    # a token created meanwhile by another process works at once (no negative caching)
    other = Store(store._db_path)  # type: ignore[arg-type]
    tok = other.create_token("late", "uav")
    other.close()
    assert store.check_token(tok) == TokenInfo("late", "uav", "late")


def test_revocation_in_the_serving_process_takes_effect_at_once(store: Store) -> None:
    client, api = make_api(store)
    with client:  # type: ignore[attr-defined]
        for _ in range(3):  # warm the cache
            r = client.get("/api/v1/whoami", headers=api.h(api.uav))  # type: ignore[attr-defined]
            assert r.status_code == 200
        r = client.put(f"/api/v1/images/{'0' * 64}", content=b"x",  # type: ignore[attr-defined]
                       headers=api.h(api.uav))
        assert r.status_code == 422  # authenticated (from the cache), then refused as no image
        assert len(store.token_cache) >= 1
        assert store.revoke_token("uav1")
        body = {"alarm_id": "uav-1-r1", "uav_id": "uav-1", "t": 1.0}
        r = client.post("/api/v1/alarms", json=body, headers=api.h(api.uav))  # type: ignore[attr-defined]
        assert r.status_code == 401, r.text
        r = client.get("/api/v1/whoami", headers=api.h(api.uav))  # type: ignore[attr-defined]
        assert r.status_code == 401
    assert store.get_alarm("uav-1-r1") is None


def test_revocation_by_another_process_takes_effect_within_the_cache_time(
        store: Store) -> None:
    clock = _Clock()
    store.token_cache = TokenCache(TOKEN_CACHE_S, clock=clock)
    client, api = make_api(store)
    body = {"alarm_id": "uav-1-r2", "uav_id": "uav-1", "t": 1.0}
    with client:  # type: ignore[attr-defined]
        assert client.get("/api/v1/whoami",  # type: ignore[attr-defined]
                          headers=api.h(api.uav)).status_code == 200
        other = Store(store._db_path)  # type: ignore[arg-type]  # e.g. `gcs token revoke`
        assert other.revoke_token("uav1")
        other.close()
        clock.t += TOKEN_CACHE_S - 0.5  # still cached here: the documented bound, not more
        assert client.get("/api/v1/whoami",  # type: ignore[attr-defined]
                          headers=api.h(api.uav)).status_code == 200
        clock.t += 0.5  # TOKEN_CACHE_S after the token was read from the database
        r = client.post("/api/v1/alarms", json=body, headers=api.h(api.uav))  # type: ignore[attr-defined]
        assert r.status_code == 401, r.text
    assert store.get_alarm("uav-1-r2") is None


def test_a_lookup_racing_a_revocation_is_not_cached() -> None:
    cache = TokenCache(5.0, clock=_Clock())
    info = TokenInfo("u", "uav", "u")
    stamp = cache.stamp()  # a query starts and reads the token ...
    cache.forget("u")  # ... while it is revoked
    cache.put("d" * 64, info, stamp)
    assert cache.get("d" * 64) is None and len(cache) == 0
    cache.put("d" * 64, info, cache.stamp())  # a query after the revocation may cache
    assert cache.get("d" * 64) == info


def test_cache_expiry_bound_and_off() -> None:
    clock = _Clock()
    cache = TokenCache(2.0, max_entries=3, clock=clock)
    for k in range(5):
        cache.put(f"{k:064d}", TokenInfo(f"t{k}", "viewer"), cache.stamp())
    assert len(cache) == 3  # least recently used dropped
    assert cache.get(f"{0:064d}") is None and cache.get(f"{4:064d}") == TokenInfo("t4", "viewer")
    clock.t += 1.99
    assert cache.get(f"{4:064d}") is not None
    clock.t += 0.01
    assert cache.get(f"{4:064d}") is None  # expired exactly ttl after the read
    off = TokenCache(0.0)
    off.put("a" * 64, TokenInfo("a", "admin"), off.stamp())
    assert off.get("a" * 64) is None and len(off) == 0


def test_no_cache_store_queries_every_time(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    s = Store(tmp_path / "g.db", token_cache_s=0)
    try:
        tok = s.create_token("op", "operator")
        calls = _count_lookups(s, monkeypatch)
        assert s.check_token(tok) is not None and s.check_token(tok) is not None
        assert len(calls) == 2
    finally:
        s.close()


# --- the async alarm route and the group commit --------------------------------------------


def test_async_upload_is_answered_only_after_its_commit(store: Store) -> None:
    db = store._db_path
    assert db is not None

    async def main() -> None:
        with _first_commit_held(store) as (entered, release):
            task = asyncio.create_task(store.upsert_alarm_async(_up(1)))
            assert await asyncio.to_thread(entered.wait, 30)
            more = [asyncio.create_task(store.upsert_alarm_async(_up(k))) for k in (2, 3)]
            await asyncio.sleep(0.2)  # the loop keeps running; nobody is answered
            assert not task.done() and not any(t.done() for t in more)
            assert _committed(db, "SELECT COUNT(*) FROM alarms") == 0
            release.set()
            assert await asyncio.wait_for(task, 30) == (True, True)
            assert await asyncio.wait_for(asyncio.gather(*more), 30) == [(True, True)] * 2
        assert _committed(db, "SELECT COUNT(*) FROM alarms") == 3

    asyncio.run(main())
    assert store._writer is not None and store._writer.stats.jobs == 3


def test_async_upload_errors_are_its_own(store: Store, monkeypatch: pytest.MonkeyPatch) -> None:
    store.upsert_alarm(_up(1))

    async def main() -> list[Any]:
        thief = AlarmUpload("uav-1-g001", "uav-2", 5.0)
        return await asyncio.gather(store.upsert_alarm_async(thief),
                                    store.upsert_alarm_async(_up(2)), return_exceptions=True)

    out = asyncio.run(main())
    assert isinstance(out[0], Conflict) and out[1] == (True, True)

    def disk_error(_c: Any) -> None:
        raise sqlite3.OperationalError("disk I/O error")

    monkeypatch.setattr(store.engine.dialect, "do_commit", disk_error)
    with pytest.raises(StoreError, match="could not be committed"):
        asyncio.run(store.upsert_alarm_async(_up(3)))
    monkeypatch.undo()
    assert store.get_alarm("uav-1-g003") is None
    assert asyncio.run(store.upsert_alarm_async(_up(3))) == (True, True)


def test_async_upload_of_images_known_and_unknown(store: Store,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    sha = store.put_image(jpeg(1))[0]  # uploaded to this process: its header is known

    def no_read(_sha: str) -> None:
        raise AssertionError("the image file was read again")

    with monkeypatch.context() as m:
        m.setattr(store, "_file_info", no_read)
        assert asyncio.run(store.upsert_alarm_async(_up(1, images=[sha]))) == (True, True)
    assert store.get_alarm("uav-1-g001")["images"][0]["sha256"] == sha  # type: ignore[index]
    # an image stored by another process (not in this one's cache) takes the thread path
    other = Store(store._db_path)  # type: ignore[arg-type]
    sha2 = other.put_image(jpeg(2))[0]
    other.close()
    assert store._known_file(sha2) is None
    assert asyncio.run(store.upsert_alarm_async(_up(2, images=[sha2]))) == (True, True)
    # a known image whose file vanished is not trusted from the cache: no row, no file → 404
    sha3 = store.put_image(jpeg(3))[0]
    store.image_path(sha3).unlink()
    assert store._known_file(sha3) is None
    with pytest.raises(NotFound):
        asyncio.run(store.upsert_alarm_async(_up(3, images=[sha3])))
    with pytest.raises(NotFound):  # never uploaded
        asyncio.run(store.upsert_alarm_async(_up(4, images=["f" * 64])))


def test_alarm_route_over_http_through_the_async_path(store: Store) -> None:
    client, api = make_api(store)
    sha = store.put_image(jpeg(7))[0]
    with client:  # type: ignore[attr-defined]
        for k in range(20):
            body = {"alarm_id": f"uav-1-h{k}", "uav_id": "uav-1", "t": float(k),
                    "images": [sha], "position": [float(k), 0.0], "position_sigma": 3.0}
            r = client.post("/api/v1/alarms", json=body, headers=api.h(api.uav))  # type: ignore[attr-defined]
            assert r.status_code == 201 and r.json() == {"alarm_id": f"uav-1-h{k}",
                                                         "created": True, "changed": True}
        r = client.post("/api/v1/alarms", json=body, headers=api.h(api.uav))  # type: ignore[attr-defined]
        assert r.status_code == 200 and r.json()["changed"] is False  # a retry
    assert len(store.all_alarm_ids()) == 20
    assert store._writer is not None and store._writer.stats.jobs == 21


# --- incident sources ----------------------------------------------------------------------


def test_incident_source_lists() -> None:
    assert incidents._names('["a", "b"]') == frozenset({"a", "b"})
    raw = '["uav-1", "uav-2"]'
    assert incidents._with(raw, "uav-2") is raw  # unchanged: the stored value itself
    assert incidents._with(raw, "uav-0") == '["uav-0", "uav-1", "uav-2"]'
    assert incidents._with("[]", "x") == '["x"]'


# --- the writer's direct SQLite statements ---------------------------------------------------


_TIMES = {"received_at", "updated_at", "status_at", "opened_at", "at", "changed_at"}


def _untimed(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _untimed(x) for k, x in v.items() if k not in _TIMES}
    if isinstance(v, list):
        return [_untimed(x) for x in v]
    return v


def _history(store: Store) -> Any:
    alarms = [store.get_alarm(i) for i in sorted(store.all_alarm_ids())]
    incs = [store.get_incident(i["incident_id"], with_alarms=False)
            for i in store.list_incidents(limit=1000)]
    return _untimed({"alarms": alarms, "incidents": sorted(incs, key=lambda d: d["incident_id"]),
                     "tracks": store.uav_tracks()})


def test_direct_sqlite_statements_store_what_sqlalchemy_stores(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from firesight.gcs import store as store_mod

    def scenario(s: Store) -> list[Any]:
        shas = [s.put_image(jpeg(k))[0] for k in range(4)]
        out: list[Any] = []
        ups = [
            _up(1, images=[shas[0]], uav_position=(1.0, 2.0, 50.0)),
            _up(2, images=[shas[1], shas[0]]),
            AlarmUpload("uav-1-g001", "uav-1", 7.0, uav_state="confirmed", position=(12.0, 1.0),
                        position_sigma=1.0, images=[shas[2]], message="later",
                        evidence_urls=["https://example.org/a"]),
            AlarmUpload("uav-1-g001", "uav-1", 3.0, message="older"),  # older: no rollback
            _up(1, images=[shas[0]], uav_position=(1.0, 2.0, 50.0)),  # a retry
            AlarmUpload("uav-1-g001", "uav-2", 9.0),  # another UAV's id
            AlarmUpload("uav-2-r1-T1", "uav-2", 5.0),  # no position: source family
            AlarmUpload("uav-2-r1-T2", "uav-2", 6.0, images=[shas[3]]),
            AlarmUpload("uav-3-x", "uav-3", 8.0, position=(5000.0, 0.0), position_sigma=2.0),
            AlarmUpload("uav-3-y", "uav-3", 8.0, images=["e" * 64]),  # image never uploaded
        ]
        for u in ups:
            try:
                out.append(s.upsert_alarm(u))
            except (Conflict, NotFound) as exc:
                out.append(type(exc).__name__)
        s.set_status("uav-1-g002", "confirmed", "alice")
        out.append(s.upsert_alarm(AlarmUpload("uav-1-g009", "uav-1", 9.0,
                                              position=(11.0, 0.0), position_sigma=2.0)))
        return out

    from firesight.gcs.store_base import _FastSqlite, fast_sqlite

    wrapped: list[Any] = []

    def counted(c: Any) -> Any:
        wrapped.append(fast_sqlite(c))
        return wrapped[-1]

    fast = Store(tmp_path / "fast.db")
    slow_db = tmp_path / "slow.db"
    try:
        with monkeypatch.context() as m:
            m.setattr(store_mod, "fast_sqlite", counted)
            fast_out = scenario(fast)
        assert wrapped and all(isinstance(w, _FastSqlite) for w in wrapped)
        with monkeypatch.context() as m:  # the same through SQLAlchemy only
            m.setattr(store_mod, "fast_sqlite", lambda c: c)
            slow = Store(slow_db)
            slow_out = scenario(slow)
            slow_hist = _history(slow)
            slow.close()
        assert fast_out == slow_out
        assert "Conflict" in fast_out and "NotFound" in fast_out and (False, False) in fast_out
        assert _history(fast) == slow_hist
    finally:
        fast.close()
