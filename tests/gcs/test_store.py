"""The SQL store on SQLite (WAL) and on a real PostgreSQL server the suite starts."""

from __future__ import annotations

import concurrent.futures as cf
import sqlite3
from pathlib import Path

import pytest

from firesight.errors import InputError
from firesight.gcs.store import MIGRATIONS, AlarmUpload, Conflict, NotFound, Store, StoreFull

from .conftest import jpeg


@pytest.fixture(params=["sqlite", "postgresql"])
def any_store(request: pytest.FixtureRequest, tmp_path: Path) -> Store:
    if request.param == "sqlite":
        s = Store(tmp_path / "gcs.db")
        yield s
        s.close()
    else:
        yield request.getfixturevalue("pg_store")


def test_sqlite_is_wal(store: Store) -> None:
    with store.engine.connect() as c:
        assert c.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"


def test_alarm_idempotent_and_updates(any_store: Store) -> None:
    s = any_store
    sha, info, created = s.put_image(jpeg(1))
    assert created and info.width == 64 and info.height == 48
    assert s.put_image(jpeg(1))[2] is False  # content-addressed: stored once
    a = AlarmUpload("a-1", "uav-1", 10.0, track_id=3, position=(5.0, 6.0), position_sigma=2.0,
                    images=[sha], detections=[{"bbox": [1, 2, 3, 4], "area": 12}])
    assert s.upsert_alarm(a) == (True, True)
    assert s.upsert_alarm(a) == (False, False)  # a retry is not a duplicate
    assert s.count_alarms() == 1
    b = AlarmUpload("a-1", "uav-1", 12.0, uav_state="confirmed", track_id=3,
                    position=(5.5, 6.5), position_sigma=1.5, images=[sha, s.put_image(jpeg(2))[0]])
    assert s.upsert_alarm(b) == (False, True)
    got = s.get_alarm("a-1")
    assert got is not None
    assert got["uav_state"] == "confirmed" and got["position"] == [5.5, 6.5]
    assert [h["position"] for h in got["history"]] == [[5.0, 6.0], [5.5, 6.5]]
    assert len(got["images"]) == 2 and got["images"][0]["sha256"] == sha
    # an older re-upload neither rolls back the state nor the position
    assert s.upsert_alarm(a) == (False, False)
    assert s.get_alarm("a-1")["uav_state"] == "confirmed"  # type: ignore[index]


def test_status_change_who_and_when(any_store: Store) -> None:
    s = any_store
    s.upsert_alarm(AlarmUpload("a-2", "uav-1", 1.0))
    out = s.set_status("a-2", "confirmed", "alice", "seen from tower")
    assert out["status"] == "confirmed" and out["status_by"] == "alice" and out["status_at"] > 0
    s.set_status("a-2", "dismissed", "bob")
    assert [c["by"] for c in s.get_alarm("a-2")["status_changes"]] == ["alice", "bob"]
    with pytest.raises(NotFound):
        s.set_status("nope", "confirmed", "alice")
    with pytest.raises(InputError):
        s.set_status("a-2", "burnt", "alice")


def test_conflicts_and_missing_images(any_store: Store) -> None:
    s = any_store
    s.upsert_alarm(AlarmUpload("a-3", "uav-1", 1.0))
    with pytest.raises(Conflict):
        s.upsert_alarm(AlarmUpload("a-3", "uav-2", 1.0))
    with pytest.raises(NotFound):
        s.upsert_alarm(AlarmUpload("a-4", "uav-1", 1.0, images=["0" * 64]))
    assert s.get_alarm("a-4") is None


def test_tokens_hashed(any_store: Store) -> None:
    s = any_store
    tok = s.create_token("op", "operator")
    assert s.check_token(tok).role == "operator"  # type: ignore[union-attr]
    assert s.check_token(tok + "x") is None and s.check_token("") is None
    from sqlalchemy import text

    with s.engine.connect() as c:
        stored = [r[0] for r in c.execute(text("SELECT token_hash FROM tokens"))]
    assert tok not in stored and all(len(h) == 64 for h in stored)
    with pytest.raises(Conflict):
        s.create_token("op", "uav")
    assert s.revoke_token("op") and s.check_token(tok) is None


def test_sql_injection_is_inert(any_store: Store) -> None:
    s = any_store
    for evil in ["x'; DROP TABLE alarms; --", "1 OR 1=1", "a\" OR \"\"=\""]:
        with pytest.raises(InputError):
            AlarmUpload(evil, "uav-1", 1.0)
        with pytest.raises(InputError):
            s.get_alarm(evil)
    # free-text fields are stored verbatim through bound parameters
    evil_msg = "'); DELETE FROM alarms; --"
    s.upsert_alarm(AlarmUpload("a-5", "uav-1", 1.0, message=evil_msg))
    assert s.get_alarm("a-5")["message"] == evil_msg  # type: ignore[index]
    assert s.check_token("' OR '1'='1") is None
    assert s.count_alarms() == 1


def test_concurrent_upserts_no_duplicates(any_store: Store) -> None:
    s = any_store
    ups = [AlarmUpload(f"c-{k % 20}", "uav-1", float(k), position=(k, k)) for k in range(200)]
    with cf.ThreadPoolExecutor(8) as ex:
        results = list(ex.map(s.upsert_alarm, ups))
    assert sum(c for c, _ in results) == 20
    assert s.count_alarms() == 20


def test_uav_tracks(any_store: Store) -> None:
    s = any_store
    s.record_uav_positions("uav-1", [(1.0, 0, 0, 50), (2.0, 10, 0, 50)])
    s.record_uav_positions("uav-1", [(2.0, 10, 0, 50)])  # retry: no duplicate point
    assert s.uav_tracks()["uav-1"] == [[1.0, 0, 0, 50, 0.0], [2.0, 10, 0, 50, 0.0]]


def test_image_checks_nothing_half_written(store: Store, monkeypatch: pytest.MonkeyPatch) -> None:
    files = lambda: sorted(p for p in store.image_dir.rglob("*") if p.is_file())  # noqa: E731
    with pytest.raises(InputError, match="not a PNG or JPEG"):
        store.put_image(b"GIF89a" + b"\x00" * 100)
    with pytest.raises(InputError, match="does not decode"):
        store.put_image(jpeg(3)[:200])
    small = Store(store.image_dir.parent / "small.db", max_image_bytes=1000)
    with pytest.raises(InputError, match="byte limit"):
        small.put_image(jpeg(4, 200, 200))
    assert files() == [] and list(small.image_dir.rglob("*.tmp")) == []
    # decompression bomb: a valid PNG header declaring 100000 × 100000 pixels
    import struct
    import zlib

    ihdr = struct.pack(">IIBBBBB", 100_000, 100_000, 8, 2, 0, 0, 0)
    bomb = (b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + ihdr +
            struct.pack(">I", zlib.crc32(b"IHDR" + ihdr)))
    with pytest.raises(InputError, match="pixel limit"):
        store.put_image(bomb)
    # a full disk: the write fails, the temporary file is removed, no row is added

    def full(*_a: object, **_k: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("os.fsync", full)
    with pytest.raises(StoreFull, match="full"):
        store.put_image(jpeg(5))
    assert files() == []
    with store.engine.connect() as c:
        assert c.exec_driver_sql("SELECT COUNT(*) FROM images").scalar() == 0


def test_migration_from_v1(tmp_path: Path) -> None:
    db = tmp_path / "old.db"
    old = Store(db, upto=1)
    assert old.schema_version() == 1
    old.close()
    con = sqlite3.connect(db)
    con.execute("INSERT INTO alarms (alarm_id, uav_id, t, kind, uav_state, message, detections, "
                "received_at, updated_at) VALUES ('old-1', 'u', 1, 'fire', 'candidate', '', "
                "'[]', 1, 1)")
    con.commit()
    con.close()
    new = Store(db)
    assert new.schema_version() == len(MIGRATIONS)
    assert new.get_alarm("old-1")["evidence_urls"] == []  # type: ignore[index]
    assert new.migrate() == []  # idempotent
    new.close()


def test_small_jpeg_is_its_own_thumbnail(store: Store) -> None:
    small = jpeg(7, 48, 64)  # a UAV's evidence crop: no second file, no re-encode
    sha, _, created = store.put_image(small)
    assert created and not store.thumb_path(sha).exists()
    assert store.thumbnail(sha) == store.image_path(sha)
    assert store.thumbnail(sha).read_bytes() == small
    wide = jpeg(8, 120, 400)  # wider than 160 px: a cached 160-px thumbnail
    sha2, _, _ = store.put_image(wide)
    assert store.thumbnail(sha2) == store.thumb_path(sha2) and store.thumb_path(sha2).is_file()
    with pytest.raises(NotFound):
        store.thumbnail("0" * 64)


def test_stored_image_folder_is_synced_after_the_rename(store: Store, monkeypatch) -> None:
    """An acknowledged image must survive a power cut: its shard folder (and the image folder,
    when the shard is new) is fsynced after the rename; a thumbnail (a cache) is not."""
    from firesight.gcs import imagestore

    synced: list[Path] = []
    real = imagestore.fsync_dir
    monkeypatch.setattr(imagestore, "fsync_dir", lambda d: (synced.append(Path(d)), real(d)))
    sha, _, created = store.put_image(jpeg(7))
    assert created
    shard = store.image_path(sha).parent
    assert synced == [shard, store.image_dir]  # new shard: both folders
    synced.clear()
    store.put_image(jpeg(7))  # already stored: nothing written, nothing synced
    assert synced == []
