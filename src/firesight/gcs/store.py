"""The ground station's SQL store: alarms, their incidents, track history and operator decisions
— split by concern: tokens (:mod:`.tokens`), images (:mod:`.imagestore`), incidents
(:mod:`.incidents`, rules in :mod:`.merge`), migrations (:mod:`.migrations`), errors and
validators (:mod:`.store_base`); :class:`Store` puts them together and keeps the alarms.

- SQLite in WAL mode by default (one file next to an ``<name>.images/`` folder); PostgreSQL by
  URL (``postgresql://…``) when several ground stations share one store.
- Every query is parametrised (SQLAlchemy ``text()`` with bound values); ids are validated by
  :func:`valid_id` before they reach SQL or the file system.
- Schema migrations: :data:`MIGRATIONS`, applied in order and recorded in ``schema_migrations``.
- On SQLite, alarm uploads are group-committed (:mod:`.groupcommit`): one writer thread commits
  the concurrent uploads together, one fsync per batch, and each is answered only after that.
- Alarms are idempotent by the UAV-assigned ``alarm_id``: a retried upload changes nothing, a
  later upload of the same alarm (e.g. candidate → confirmed) updates it and appends to its
  track history.
- Evidence images live on disk content-addressed by SHA-256 (``ab/cdef….jpg``), written to a
  temporary file, fsynced and renamed, so a failed write (full disk, oversized image) leaves
  nothing half-written.
- Tokens are random 256-bit secrets; only their SHA-256 is stored.
"""

from __future__ import annotations

import asyncio
import json
import os
import secrets
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sqlalchemy import create_engine, event, text
from sqlalchemy.engine import Connection, Engine
from sqlalchemy.exc import SQLAlchemyError

from ..errors import InputError
from . import incidents as _incidents
from .groupcommit import GroupWriter
from .images import MAX_DECODED_BYTES, MAX_PIXELS, ByteBudget
from .imagestore import FileCache, ImageStore
from .merge import MergeRules
from .migrations import MIGRATIONS
from .store_base import (
    MAX_IMAGE_BYTES,
    ROLES,
    STATUSES,
    Conflict,
    NotFound,
    StoreError,
    StoreFull,
    fast_sqlite,
    one_line,
    sql,
    valid_evidence_url,
    valid_id,
    valid_sha256,
)
from .tokens import TOKEN_CACHE_S, TokenCache, TokenInfo, TokenStore

__all__ = [
    "Store", "AlarmUpload", "TokenInfo", "StoreError", "StoreFull", "NotFound", "Conflict",
    "MIGRATIONS", "ROLES", "STATUSES", "valid_id", "valid_sha256", "valid_evidence_url",
    "MAX_IMAGE_BYTES",
]


@dataclass(frozen=True)
class AlarmUpload:
    """One alarm as a UAV uploads it (validated by the server's schema)."""

    alarm_id: str
    uav_id: str
    t: float
    kind: str = "fire"
    uav_state: str = "candidate"
    track_id: int | None = None
    position: tuple[float, float] | None = None
    position_sigma: float | None = None
    geo: bool = False
    detections: list[dict[str, Any]] = field(default_factory=list)
    images: list[str] = field(default_factory=list)
    message: str = ""
    uav_position: tuple[float, float, float] | None = None
    evidence_urls: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        valid_id("alarm_id", self.alarm_id)
        valid_id("uav_id", self.uav_id)
        for sha in self.images:
            valid_sha256(sha)
        for u in self.evidence_urls:
            valid_evidence_url(u)
        if self.kind not in ("fire", "smoke"):
            raise InputError("kind", f"must be fire or smoke, got {self.kind!r}")
        if self.uav_state not in ("candidate", "confirmed"):
            raise InputError("uav_state", f"must be candidate or confirmed, got {self.uav_state!r}")


def _url_of(db: str | os.PathLike[str]) -> tuple[str, Path | None]:
    s = str(db)
    if "://" in s:
        if s.startswith("postgresql://"):
            s = "postgresql+psycopg://" + s[len("postgresql://"):]
        return s, None
    path = Path(s).expanduser().resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{path}", path


class Store(TokenStore, ImageStore):
    """The ground station's database and image folder.

    Parameters
    ----------
    db:
        A file path (SQLite, WAL mode) or an SQLAlchemy URL (``postgresql://user@host/db``).
    image_dir:
        Folder of evidence images; default ``<db file>.images/`` for SQLite, required for
        PostgreSQL when stations do not share a working folder (default ``./gcs-images``).
    max_image_bytes, max_pixels:
        Upload limits of one image.
    migrate:
        Apply pending migrations on open (default); ``upto`` stops at a version (tests).
    group_commit:
        Commit concurrent alarm uploads together, in batches of at most ``max_batch``, by one
        writer thread (:mod:`.groupcommit`): one fsync per batch, each upload answered after its
        batch is committed. Default: on for SQLite (one writer, an fsync per commit), off for
        PostgreSQL (concurrent transactions; the server groups WAL flushes itself).
    token_cache_s:
        Seconds a checked token is remembered (:class:`~.tokens.TokenCache`): the longest a
        token revoked by *another* process keeps working here (``0``: query every time).
    """

    def __init__(self, db: str | os.PathLike[str], image_dir: str | os.PathLike[str] | None = None,
                 max_image_bytes: int = MAX_IMAGE_BYTES, max_pixels: int = MAX_PIXELS,
                 migrate: bool = True, upto: int | None = None, synchronous: str = "FULL",
                 max_decoded_bytes: int = MAX_DECODED_BYTES,
                 merge_rules: MergeRules | None = None, group_commit: bool | None = None,
                 max_batch: int = 64, token_cache_s: float = TOKEN_CACHE_S):
        self.merge_rules = merge_rules or MergeRules()
        self.token_cache = TokenCache(token_cache_s)
        self._writer: GroupWriter | None = None
        try:
            self._open(db, image_dir, max_image_bytes, max_pixels, migrate, upto, synchronous,
                       max_decoded_bytes)
        except (OSError, SQLAlchemyError) as exc:
            raise StoreError(f"cannot open the ground-station store {db}: "
                             f"{one_line(exc)}") from exc
        if group_commit is None:
            group_commit = self.dialect == "sqlite"
        if group_commit:
            self._writer = GroupWriter(
                self.engine, lock=self._write_lock, before_batch=self._check_db_file,
                begin_sql="BEGIN IMMEDIATE" if self.dialect == "sqlite" else None,
                max_batch=max_batch)

    def _open(self, db: str | os.PathLike[str], image_dir: str | os.PathLike[str] | None,
              max_image_bytes: int, max_pixels: int, migrate: bool, upto: int | None,
              synchronous: str, max_decoded_bytes: int) -> None:
        url, path = _url_of(db)
        self.max_decoded_bytes = int(max_decoded_bytes)
        self._db_path = path
        self._db_ino: int | None = None
        self.url = url
        self.max_image_bytes = int(max_image_bytes)
        self.max_pixels = int(max_pixels)
        if image_dir is None:
            image_dir = path.with_name(path.name + ".images") if path else Path("gcs-images")
        self.image_dir = Path(image_dir).resolve()
        self.image_dir.mkdir(parents=True, exist_ok=True)
        if url.startswith("sqlite"):
            self.engine: Engine = create_engine(
                url, connect_args={"check_same_thread": False, "timeout": 30},
                pool_size=8, max_overflow=32)
            sync = synchronous.upper()
            if sync not in ("OFF", "NORMAL", "FULL"):
                raise InputError("synchronous", f"must be OFF, NORMAL or FULL, got {synchronous}")

            @event.listens_for(self.engine, "connect")
            def _pragmas(dbapi_conn: Any, _rec: Any) -> None:
                cur = dbapi_conn.cursor()
                cur.execute("PRAGMA journal_mode=WAL")
                cur.execute(f"PRAGMA synchronous={sync}")
                cur.execute("PRAGMA foreign_keys=ON")
                cur.close()

            self.dialect = "sqlite"
            # SQLite has one writer: serialise this process's writers instead of spinning on
            # SQLITE_BUSY (several processes still work, waiting on the busy timeout).
            self._write_lock: threading.Lock | None = threading.Lock()
        else:
            self.engine = create_engine(url, pool_size=8, max_overflow=32, pool_pre_ping=True)
            self.dialect = self.engine.dialect.name
            self._write_lock = None
        self._listeners: list[Callable[[dict[str, Any]], None]] = []
        self._thumb_lock = threading.Lock()
        self._files = FileCache()
        # decoded bytes in flight at once: one largest image, or many small ones (memory bound)
        self._decode = ByteBudget(self.max_decoded_bytes)
        if migrate:
            self.migrate(upto)
        self._db_ino = self._db_path.stat().st_ino if self._db_path is not None else None

    # --- plumbing --------------------------------------------------------------------------

    def close(self) -> None:
        """Commit queued writes, stop the group-commit writer, release all connections."""
        if self._writer is not None:
            self._writer.close()
        self.engine.dispose()

    def _write(self) -> _WriteTx:
        return _WriteTx(self)

    def _check_db_file(self) -> None:
        """Refuse writes when the SQLite file was deleted or replaced under us: the open
        connection would keep writing to an unlinked file, acknowledging alarms that are lost
        at the next start."""
        if self._db_path is None or self._db_ino is None:
            return
        try:
            ino = self._db_path.stat().st_ino
        except OSError as exc:
            raise StoreError(f"database file {self._db_path} is gone ({exc.strerror}); "
                             "writes are refused") from exc
        if ino != self._db_ino:
            raise StoreError(f"database file {self._db_path} was replaced; writes are refused "
                             "until the station restarts")

    def check_writable(self, station: str = "firesight-gcs") -> None:
        """Prove that a write works: a row in ``health_probe`` committed and a file written
        and removed in the image folder. Raises :class:`StoreError` otherwise (``/health``)."""
        try:
            with self._write() as c:
                c.execute(text("INSERT INTO health_probe VALUES (:s, :t) ON CONFLICT (station) "
                               "DO UPDATE SET at = excluded.at"),
                          {"s": station[:128], "t": time.time()})
        except SQLAlchemyError as exc:
            raise StoreError(f"database not writable: {one_line(exc)}") from exc
        probe = self.image_dir / f".health-{os.getpid()}-{secrets.token_hex(4)}"
        try:
            with open(probe, "wb") as fh:
                fh.write(b"ok")
                fh.flush()
                os.fsync(fh.fileno())
            probe.unlink()
        except OSError as exc:
            raise StoreError(f"image folder {self.image_dir} not writable: {exc.strerror}") \
                from exc

    def subscribe(self, listener: Callable[[dict[str, Any]], None]) -> None:
        """Call ``listener(event)`` after each committed change (alarm, status, position)."""
        self._listeners.append(listener)

    def _emit(self, ev: dict[str, Any]) -> None:
        for fn in list(self._listeners):
            try:
                fn(ev)
            except Exception:  # a broken listener must not fail the write that was committed
                import logging

                logging.getLogger(__name__).exception("event listener failed")

    def schema_version(self) -> int:
        """The highest applied migration (0 for an empty database)."""
        with self.engine.connect() as c:
            if not self._has_table(c, "schema_migrations"):
                return 0
            v = c.execute(text("SELECT MAX(version) FROM schema_migrations")).scalar()
            return int(v or 0)

    def _has_table(self, c: Connection, name: str) -> bool:
        from sqlalchemy import inspect

        return inspect(c).has_table(name)

    def migrate(self, upto: int | None = None) -> list[int]:
        """Apply pending migrations (up to ``upto``); returns the versions applied."""
        applied: list[int] = []
        with self._write() as c:
            if not self._has_table(c, "schema_migrations"):
                c.execute(text("CREATE TABLE schema_migrations (version INTEGER PRIMARY KEY, "
                               "description TEXT NOT NULL, applied_at DOUBLE PRECISION NOT NULL)"))
            if self.dialect == "postgresql":  # one migrating station at a time
                c.execute(text("LOCK TABLE schema_migrations IN EXCLUSIVE MODE"))
            done = {int(r[0]) for r in c.execute(text("SELECT version FROM schema_migrations"))}
            for version, desc, statements in MIGRATIONS:
                if version in done or (upto is not None and version > upto):
                    continue
                for stmt in statements(self.dialect):
                    c.execute(text(stmt))
                c.execute(text("INSERT INTO schema_migrations VALUES (:v, :d, :t)"),
                          {"v": version, "d": desc, "t": time.time()})
                applied.append(version)
        return applied

    # --- alarms ----------------------------------------------------------------------------

    def upsert_alarm(self, a: AlarmUpload) -> tuple[bool, bool]:
        """Store an uploaded alarm; returns ``(created, changed)``.

        A retry of the same upload is ``(False, False)``. A later upload of the same alarm id by
        the same UAV updates it (UAV state only escalates candidate → confirmed; position and
        detections from the newest ``t``; new images appended; position appended to the track
        history). Another UAV's id raises :class:`Conflict`; unknown images :class:`NotFound`.
        """
        # image metadata and JSON made here, outside the (serialised) write transaction
        files = {sha: self._file_info(sha) for sha in dict.fromkeys(a.images)}
        enc = _encoded(a)
        if self._writer is not None:  # committed with the other uploads of its batch
            res = self._writer.submit(lambda c: self._upsert_tx(c, a, files, enc))
        else:
            with self._write() as c:
                res = self._upsert_tx(c, a, files, enc)
        return self._upserted(a, res)

    async def upsert_alarm_async(self, a: AlarmUpload) -> tuple[bool, bool]:
        """:meth:`upsert_alarm` for an ``async`` route: with group commit and every image known
        to this process (uploaded to it, still on disk), the write is queued to the group writer
        from the event loop and awaited there (no worker thread); otherwise it runs in a worker
        thread. Answers only after the commit, as :meth:`upsert_alarm`."""
        files = {sha: self._known_file(sha) for sha in dict.fromkeys(a.images)}
        # SQLite only: its listeners (the in-memory event hub) are safe to call on the loop;
        # PostgreSQL's NOTIFY listener queries the database
        if self._writer is None or self.dialect != "sqlite" or \
                any(v is None for v in files.values()):
            return await asyncio.to_thread(self.upsert_alarm, a)
        enc = _encoded(a)
        res = await self._writer.submit_async(lambda c: self._upsert_tx(c, a, files, enc))
        return self._upserted(a, res)

    def _upserted(self, a: AlarmUpload, res: tuple[bool, bool, Any]) -> tuple[bool, bool]:
        """Events of a committed upsert; returns ``(created, changed)``."""
        created, changed, inc_event = res
        if changed:
            self._emit({"type": "alarm", "alarm_id": a.alarm_id, "created": created,
                        "incident_id": inc_event[0] if inc_event else None})
        if inc_event is not None:
            self._emit({"type": "incident", "incident_id": inc_event[0], "state": inc_event[1],
                        "alarm_id": a.alarm_id})
        return created, changed

    def _upsert_tx(self, c: Connection, a: AlarmUpload,
                   files: dict[str, dict[str, Any] | None],
                   enc: dict[str, str] | None = None) -> tuple[bool, bool, Any]:
        """The writes of :meth:`upsert_alarm` in the open transaction ``c``; ``files``: the
        header metadata of the alarm's image files (``None``: not uploaded); ``enc``: the
        alarm's JSON columns (:func:`_encoded`, made before the transaction). Returns
        ``(created, changed, (incident_id, event) or None)``."""
        enc = enc or _encoded(a)
        c = fast_sqlite(c)
        now = time.time()
        pos = a.position
        if a.images:
            shas = sorted(set(a.images))
            missing = [sha for sha in shas if files[sha] is None]  # no file: known rows only
            known = {r[0] for r in c.execute(sql(
                "SELECT sha256 FROM images WHERE sha256 IN :shas").bindparams(
                _expanding("shas")), {"shas": missing})} if missing else set()
            if set(missing) - known:
                raise NotFound("an evidence image of this alarm was not uploaded first")
            for sha in shas:
                info = files[sha]
                if info is not None:  # a row from the file's header unless one exists
                    c.execute(_INSERT_IMAGE,
                              {"s": sha, "m": info["mime"], "w": info["width"],
                               "h": info["height"], "n": info["size"], "t": now})
        params = {
            "id": a.alarm_id, "u": a.uav_id, "t": a.t, "k": a.kind, "s": a.uav_state,
            "tr": a.track_id, "x": pos[0] if pos else None, "y": pos[1] if pos else None,
            "sg": a.position_sigma, "g": int(a.geo), "m": a.message,
            "d": enc["d"], "eu": enc["eu"], "now": now,
        }
        res = c.execute(sql(
            "INSERT INTO alarms (alarm_id, uav_id, t, kind, uav_state, track_id, x, y, sigma, "
            "geo, message, detections, evidence_urls, received_at, updated_at) VALUES "
            "(:id, :u, :t, :k, :s, :tr, :x, :y, :sg, :g, :m, :d, :eu, :now, :now) "
            "ON CONFLICT (alarm_id) DO NOTHING"), params)
        created = res.rowcount == 1
        changed = created
        if not created:
            lock = " FOR UPDATE" if self.dialect == "postgresql" else ""
            row = c.execute(sql(
                "SELECT uav_id, t, uav_state, x, y, sigma, message, detections, evidence_urls, "
                f"geo FROM alarms WHERE alarm_id = :id{lock}"), {"id": a.alarm_id}).first()
            if row is None:  # pragma: no cover - the insert just conflicted
                raise StoreError("alarm vanished during update")
            if row[0] != a.uav_id:
                raise Conflict(f"alarm id {a.alarm_id!r} belongs to another UAV")
            state = "confirmed" if "confirmed" in (row[2], a.uav_state) else "candidate"
            newer = a.t >= row[1]
            take = pos is not None and (newer or row[3] is None)  # position from upload
            upd = {
                "t": max(a.t, row[1]), "s": state,
                "x": params["x"] if take else row[3],
                "y": params["y"] if take else row[4],
                "sg": a.position_sigma if take else row[5],
                "g": int(a.geo) if take else row[9],
                "m": a.message if newer and a.message else row[6],
                "d": params["d"] if newer and a.detections else row[7],
                "eu": json.dumps(sorted(set(json.loads(row[8])) | set(a.evidence_urls))),
            }
            old = {"t": row[1], "s": row[2], "x": row[3], "y": row[4], "sg": row[5],
                   "g": row[9], "m": row[6], "d": row[7],
                   "eu": json.dumps(sorted(json.loads(row[8])))}
            if upd != old:
                changed = True
                c.execute(sql(
                    "UPDATE alarms SET t = :t, uav_state = :s, x = :x, y = :y, sigma = :sg, "
                    "geo = :g, message = :m, detections = :d, evidence_urls = :eu, "
                    "updated_at = :now WHERE alarm_id = :id"),
                    {**upd, "now": now, "id": a.alarm_id})
        if pos is not None:
            r = c.execute(sql("INSERT INTO alarm_positions VALUES (:id, :t, :x, :y, :sg) "
                              "ON CONFLICT (alarm_id, t) DO NOTHING"),
                          {"id": a.alarm_id, "t": a.t, "x": pos[0], "y": pos[1],
                           "sg": a.position_sigma})
            changed = changed or r.rowcount == 1
        if a.images:  # a new alarm has no images yet
            base = 0 if created else int(c.execute(sql(
                "SELECT COUNT(*) FROM alarm_images WHERE alarm_id = :id"),
                {"id": a.alarm_id}).scalar() or 0)
            for k, sha in enumerate(dict.fromkeys(a.images)):
                r = c.execute(sql("INSERT INTO alarm_images VALUES (:id, :s, :i) "
                                  "ON CONFLICT (alarm_id, sha256) DO NOTHING"),
                              {"id": a.alarm_id, "s": sha, "i": base + k})
                changed = changed or r.rowcount == 1
        if a.uav_position is not None:
            self._insert_uav_position(c, a.uav_id, a.t, *a.uav_position, a.geo)
        if changed and not created:
            c.execute(sql("UPDATE alarms SET updated_at = :now WHERE alarm_id = :id"),
                      {"now": now, "id": a.alarm_id})
        inc_event = None
        if changed:
            r = (a.t, params["x"], params["y"], a.position_sigma, a.geo) if created else \
                c.execute(sql("SELECT t, x, y, sigma, geo FROM alarms WHERE alarm_id = :id"),
                          {"id": a.alarm_id}).first()
            inc_event = _incidents.assign(
                c, self.dialect, self.merge_rules, a.alarm_id, a.uav_id, a.kind, r[0],
                None if r[1] is None else (r[1], r[2]), r[3], bool(r[4]), now,
                created=created)
        return created, changed, inc_event

    # --- incidents -------------------------------------------------------------------------

    def set_incident_status(self, incident_id: str, status: str, by: str,
                            note: str = "") -> dict[str, Any]:
        """Operator decision on an incident (open/confirmed/dismissed/closed); its alarms
        follow. Raises :class:`NotFound` for an unknown id."""
        valid_id("incident_id", incident_id)
        if status not in _incidents.INCIDENT_STATUSES:
            raise InputError("status", f"must be one of {', '.join(_incidents.INCIDENT_STATUSES)}")
        with self._write() as c:
            if not _incidents.set_status(c, incident_id, status, by, note):
                raise NotFound(f"no incident {incident_id!r}")
        self._emit({"type": "incident", "incident_id": incident_id, "state": status, "by": by})
        inc = self.get_incident(incident_id)
        assert inc is not None
        return inc

    def get_incident(self, incident_id: str, with_alarms: bool = True) -> dict[str, Any] | None:
        """One incident with its history and (``with_alarms``) its alarms in full."""
        valid_id("incident_id", incident_id)
        with self.engine.connect() as c:
            d = _incidents.get(c, incident_id)
        if d is not None and with_alarms:
            d["alarms"] = [a for a in (self.get_alarm(i) for i in d["alarm_ids"]) if a]
        return d

    def list_incidents(self, status: str | None = None, limit: int = 200,
                       offset: int = 0) -> list[dict[str, Any]]:
        """Incidents, most recently updated first, each with its first image as ``thumb``."""
        if status is not None and status not in _incidents.INCIDENT_STATUSES:
            raise InputError("status", f"must be one of {', '.join(_incidents.INCIDENT_STATUSES)}")
        with self.engine.connect() as c:
            return _incidents.listing(c, status, limit, offset)

    def count_incidents(self, status: str | None = None) -> int:
        with self.engine.connect() as c:
            return _incidents.count(c, status)

    def set_status(self, alarm_id: str, status: str, by: str, note: str = "") -> dict[str, Any]:
        """Operator decision: set ``status`` (new/confirmed/dismissed), recording who and when."""
        valid_id("alarm_id", alarm_id)
        if status not in STATUSES:
            raise InputError("status", f"must be one of {', '.join(STATUSES)}, got {status!r}")
        now = time.time()
        with self._write() as c:
            r = c.execute(text("UPDATE alarms SET status = :s, status_by = :b, status_at = :t, "
                               "updated_at = :t WHERE alarm_id = :id"),
                          {"s": status, "b": by, "t": now, "id": alarm_id})
            if r.rowcount == 0:
                raise NotFound(f"no alarm {alarm_id!r}")
            c.execute(text("INSERT INTO state_changes (alarm_id, status, changed_by, changed_at, "
                           "note) VALUES (:id, :s, :b, :t, :n)"),
                      {"id": alarm_id, "s": status, "b": by, "t": now, "n": note})
        self._emit({"type": "status", "alarm_id": alarm_id, "status": status, "by": by})
        alarm = self.get_alarm(alarm_id)
        assert alarm is not None
        return alarm

    _COLS = ("alarm_id, uav_id, t, kind, uav_state, status, status_by, status_at, track_id, x, y, "
             "sigma, geo, message, detections, received_at, updated_at, evidence_urls, "
             "incident_id")

    @staticmethod
    def _row(r: Any) -> dict[str, Any]:
        d = dict(r._mapping)
        d["position"] = None if d["x"] is None else [d.pop("x"), d.pop("y")]
        d.pop("x", None)
        d.pop("y", None)
        d["position_sigma"] = d.pop("sigma")
        d["geo"] = bool(d["geo"])
        d["detections"] = json.loads(d["detections"])
        d["evidence_urls"] = json.loads(d["evidence_urls"])
        return d

    def get_alarm(self, alarm_id: str) -> dict[str, Any] | None:
        """One alarm with its images, track history and status changes, or ``None``."""
        valid_id("alarm_id", alarm_id)
        with self.engine.connect() as c:
            r = c.execute(text(f"SELECT {self._COLS} FROM alarms WHERE alarm_id = :id"),
                          {"id": alarm_id}).first()
            if r is None:
                return None
            d = self._row(r)
            d["images"] = [
                {"sha256": i[0], "width": i[1], "height": i[2], "mime": i[3]}
                for i in c.execute(text(
                    "SELECT ai.sha256, im.width, im.height, im.mime FROM alarm_images ai JOIN "
                    "images im ON im.sha256 = ai.sha256 WHERE ai.alarm_id = :id ORDER BY ai.idx"),
                    {"id": alarm_id})]
            d["history"] = [
                {"t": h[0], "position": [h[1], h[2]], "position_sigma": h[3]}
                for h in c.execute(text("SELECT t, x, y, sigma FROM alarm_positions WHERE "
                                        "alarm_id = :id ORDER BY t"), {"id": alarm_id})]
            d["status_changes"] = [
                {"status": s[0], "by": s[1], "at": s[2], "note": s[3]}
                for s in c.execute(text("SELECT status, changed_by, changed_at, note FROM "
                                        "state_changes WHERE alarm_id = :id ORDER BY changed_at"),
                                   {"id": alarm_id})]
        return d

    def list_alarms(self, status: str | None = None, limit: int = 200, offset: int = 0,
                    since: float | None = None, uav_id: str | None = None) -> list[dict[str, Any]]:
        """Alarms, most recently updated first, each with its first image id as ``thumb``."""
        where, p = [], {"lim": int(limit), "off": int(offset)}
        if status is not None:
            if status not in STATUSES:
                raise InputError("status", f"must be one of {', '.join(STATUSES)}")
            where.append("status = :st")
            p["st"] = status
        if since is not None:
            where.append("updated_at > :since")
            p["since"] = float(since)
        if uav_id is not None:
            where.append("uav_id = :uav")
            p["uav"] = valid_id("uav_id", uav_id)
        clause = ("WHERE " + " AND ".join(where)) if where else ""
        with self.engine.connect() as c:
            rows = c.execute(text(
                f"SELECT {self._COLS}, (SELECT sha256 FROM alarm_images ai WHERE ai.alarm_id = "
                f"alarms.alarm_id ORDER BY idx LIMIT 1) AS thumb FROM alarms {clause} "
                "ORDER BY updated_at DESC, alarm_id LIMIT :lim OFFSET :off"), p)
            return [self._row(r) for r in rows]

    def count_alarms(self, status: str | None = None) -> int:
        """Number of stored alarms (with ``status`` when given)."""
        with self.engine.connect() as c:
            if status is None:
                return int(c.execute(text("SELECT COUNT(*) FROM alarms")).scalar() or 0)
            return int(c.execute(text("SELECT COUNT(*) FROM alarms WHERE status = :s"),
                                 {"s": status}).scalar() or 0)

    def all_alarm_ids(self) -> list[str]:
        """Every stored alarm id (tests and exports)."""
        with self.engine.connect() as c:
            return [r[0] for r in c.execute(text("SELECT alarm_id FROM alarms"))]

    # --- UAV tracks ------------------------------------------------------------------------

    def _insert_uav_position(self, c: Connection, uav_id: str, t: float, x: float, y: float,
                             alt: float | None, geo: bool) -> None:
        c.execute(sql("INSERT INTO uav_positions VALUES (:u, :t, :x, :y, :a, :g) "
                      "ON CONFLICT (uav_id, t) DO NOTHING"),
                  {"u": uav_id, "t": t, "x": x, "y": y, "a": alt, "g": int(geo)})

    def record_uav_positions(self, uav_id: str,
                             points: Iterable[tuple[float, float, float, float | None]],
                             geo: bool = False) -> int:
        """Append UAV telemetry ``(t, x, y, alt)`` points; returns how many were new."""
        valid_id("uav_id", uav_id)
        pts = list(points)
        with self._write() as c:
            for t, x, y, alt in pts:
                self._insert_uav_position(c, uav_id, t, x, y, alt, geo)
        if pts:
            self._emit({"type": "track", "uav_id": uav_id})
        return len(pts)

    def uav_tracks(self, per_uav: int = 2000) -> dict[str, list[list[float | None]]]:
        """The latest ``per_uav`` positions ``[t, x, y, alt, geo]`` of every UAV, oldest first."""
        out: dict[str, list[list[float | None]]] = {}
        with self.engine.connect() as c:
            uavs = [r[0] for r in c.execute(text("SELECT DISTINCT uav_id FROM uav_positions"))]
            for u in uavs:
                rows = c.execute(text("SELECT t, x, y, alt, geo FROM uav_positions WHERE "
                                      "uav_id = :u ORDER BY t DESC LIMIT :n"),
                                 {"u": u, "n": int(per_uav)}).all()
                out[u] = [[r[0], r[1], r[2], r[3], float(r[4])] for r in reversed(rows)]
        return out


def _encoded(a: AlarmUpload) -> dict[str, str]:
    """The alarm's JSON columns (detections, evidence links), serialised once per upload and
    outside the write transaction."""
    return {"d": json.dumps(a.detections, separators=(",", ":")),
            "eu": json.dumps(a.evidence_urls)}


_INSERT_IMAGE = text("INSERT INTO images VALUES (:s, :m, :w, :h, :n, :t) "
                     "ON CONFLICT (sha256) DO NOTHING")


def _expanding(name: str) -> Any:
    from sqlalchemy import bindparam

    return bindparam(name, expanding=True)


class _WriteTx:
    """``with store._write() as conn``: one transaction, serialised per process on SQLite."""

    def __init__(self, store: Store):
        self.store = store
        self._cm: Any = None

    def __enter__(self) -> Connection:
        self.store._check_db_file()
        if self.store._write_lock is not None:
            self.store._write_lock.acquire()
        try:
            self._cm = self.store.engine.begin()
            return self._cm.__enter__()
        except BaseException:
            if self.store._write_lock is not None:
                self.store._write_lock.release()
            raise

    def __exit__(self, *exc: Any) -> None:
        try:
            self._cm.__exit__(*exc)
        finally:
            if self.store._write_lock is not None:
                self.store._write_lock.release()
