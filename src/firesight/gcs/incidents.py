"""The store's incident tables: assigning an alarm to an incident (inside the alarm's own
transaction, with the pure rules of :mod:`.merge`), the incident summary (best position, time
span, sources), operator decisions with their history, and reads.

Incident statuses: ``open`` (new) → ``confirmed`` / ``dismissed`` by an operator → ``closed``.
Open, confirmed and dismissed incidents take new alarms of the same fire (a dismissed false alarm
stays quiet instead of re-alerting); a closed one does not — the next alarm opens a new incident.
"""

from __future__ import annotations

import hashlib
import json
import time
from functools import lru_cache
from typing import Any

from sqlalchemy import text
from sqlalchemy.engine import Connection

from .merge import AlarmFacts, IncidentFacts, MergeRules, assign_incident, source_of
from .store_base import sql

__all__ = ["INCIDENT_STATUSES", "migration", "assign", "set_status", "get", "listing", "count",
           "incident_id_for"]

INCIDENT_STATUSES = ("open", "confirmed", "dismissed", "closed")
_ALARM_STATUS = {"open": "new", "confirmed": "confirmed", "dismissed": "dismissed"}


def migration(dialect: str) -> list[str]:
    """Migration 4: incidents, their history, and each alarm's incident. The incidents table has
    no secondary index: it is small (one row per fire) and every alarm updates its row, so an
    index on ``last_t``/``updated_at`` would cost a page write (and fsync bytes) per alarm for
    scans of a few thousand rows at most."""
    autoid = "INTEGER PRIMARY KEY AUTOINCREMENT" if dialect == "sqlite" else "BIGSERIAL PRIMARY KEY"
    return [
        """CREATE TABLE incidents (
            incident_id VARCHAR(128) PRIMARY KEY, kind VARCHAR(8) NOT NULL,
            status VARCHAR(16) NOT NULL DEFAULT 'open', status_by VARCHAR(128),
            status_at DOUBLE PRECISION, opened_at DOUBLE PRECISION NOT NULL,
            updated_at DOUBLE PRECISION NOT NULL, first_t DOUBLE PRECISION NOT NULL,
            last_t DOUBLE PRECISION NOT NULL, x DOUBLE PRECISION, y DOUBLE PRECISION,
            sigma DOUBLE PRECISION, geo INTEGER NOT NULL DEFAULT 0,
            n_alarms INTEGER NOT NULL DEFAULT 0, sources TEXT NOT NULL, uav_ids TEXT NOT NULL)""",
        "ALTER TABLE alarms ADD COLUMN incident_id VARCHAR(128)",
        "CREATE INDEX alarms_incident ON alarms (incident_id)",
        f"""CREATE TABLE incident_history (
            id {autoid}, incident_id VARCHAR(128) NOT NULL REFERENCES incidents (incident_id),
            event VARCHAR(32) NOT NULL, by_whom VARCHAR(128) NOT NULL,
            at DOUBLE PRECISION NOT NULL, note TEXT NOT NULL)""",
    ]


def incident_id_for(alarm_id: str) -> str:
    """The id of the incident an alarm opens (deterministic: the same on every station)."""
    return "inc-" + hashlib.sha256(alarm_id.encode()).hexdigest()[:16]


@lru_cache(maxsize=4096)
def _names(raw: str) -> frozenset[str]:
    """An incident's ``sources``/``uav_ids`` column (a JSON list) as a set, parsed once per
    distinct value: every alarm reads all open incidents' sources, which rarely change."""
    return frozenset(json.loads(raw))


def _with(raw: str, name: str) -> str:
    """The JSON list ``raw`` with ``name`` added (sorted); ``raw`` itself when already in it."""
    names = _names(raw)
    return raw if name in names else json.dumps(sorted(names | {name}))


def _better(sigma: float | None, than: float | None) -> bool:
    return (sigma if sigma is not None else float("inf")) < \
        (than if than is not None else float("inf"))


def assign(c: Connection, dialect: str, rules: MergeRules, alarm_id: str, uav_id: str,
           kind: str, t: float, position: tuple[float, float] | None, sigma: float | None,
           geo: bool, now: float, created: bool = False) -> tuple[str, str]:
    """Put the alarm into an incident (joining or opening one); returns ``(incident_id, event)``
    with event ``opened``, ``joined`` or ``updated`` (already in it)."""
    row = None if created else c.execute(
        sql("SELECT incident_id FROM alarms WHERE alarm_id = :a"), {"a": alarm_id}).first()
    if row is not None and row[0] is not None:
        _refresh(c, row[0], t, position, sigma, geo, now, uav_id, source_of(alarm_id, uav_id),
                 joined=False)
        return row[0], "updated"
    if dialect == "postgresql":  # one assignment at a time across stations
        c.execute(sql("SELECT pg_advisory_xact_lock(1504)"))
    src = source_of(alarm_id, uav_id)
    cands = [
        IncidentFacts(r[0], r[1], r[2], _names(r[3]),
                      None if r[4] is None else (r[4], r[5]), r[6], bool(r[7]))
        for r in c.execute(sql(
            "SELECT incident_id, kind, last_t, sources, x, y, sigma, geo FROM incidents "
            "WHERE status <> 'closed' AND kind = :k AND last_t >= :t0 AND first_t <= :t1"),
            {"k": kind, "t0": t - rules.window_s, "t1": t + rules.window_s})]
    facts = AlarmFacts(kind, t, src, position, sigma, geo)
    inc = assign_incident(facts, cands, rules)
    if inc is None:
        inc = incident_id_for(alarm_id)
        c.execute(sql(
            "INSERT INTO incidents (incident_id, kind, status, opened_at, updated_at, first_t, "
            "last_t, x, y, sigma, geo, n_alarms, sources, uav_ids) VALUES (:i, :k, 'open', :now, "
            ":now, :t, :t, :x, :y, :s, :g, 1, :src, :u)"),
            {"i": inc, "k": kind, "now": now, "t": t,
             "x": None if position is None else position[0],
             "y": None if position is None else position[1], "s": sigma, "g": int(geo),
             "src": json.dumps([src]), "u": json.dumps([uav_id])})
        _history(c, inc, "opened", uav_id, now, f"by alarm {alarm_id}")
        event = "opened"
    else:
        st = _refresh(c, inc, t, position, sigma, geo, now, uav_id, src, joined=True)
        event = "joined"
    c.execute(sql("UPDATE alarms SET incident_id = :i WHERE alarm_id = :a"),
              {"i": inc, "a": alarm_id})
    if event == "joined":  # a decided incident decides its new alarms too (no re-alerting)
        if st is not None and st[0] in ("confirmed", "dismissed"):
            c.execute(sql("UPDATE alarms SET status = :s, status_by = :b, status_at = :t "
                          "WHERE alarm_id = :a"),
                      {"s": st[0], "b": st[1] or "incident", "t": now, "a": alarm_id})
            c.execute(sql("INSERT INTO state_changes (alarm_id, status, changed_by, changed_at, "
                          "note) VALUES (:a, :s, :b, :t, :n)"),
                      {"a": alarm_id, "s": st[0], "b": st[1] or "incident", "t": now,
                       "n": f"joined {st[0]} incident {inc}"})
    return inc, event


def _refresh(c: Connection, inc: str, t: float, position: tuple[float, float] | None,
             sigma: float | None, geo: bool, now: float, uav_id: str, src: str,
             joined: bool) -> tuple[str, str | None] | None:
    """Update the incident's summary with one of its alarms; returns the incident's
    ``(status, status_by)`` (from the UPDATE itself: RETURNING, no second query)."""
    r = c.execute(sql("SELECT first_t, last_t, x, sigma, sources, uav_ids, n_alarms FROM "
                      "incidents WHERE incident_id = :i"), {"i": inc}).first()
    if r is None:  # pragma: no cover - the id came from this transaction
        return None
    upd: dict[str, Any] = {
        "i": inc, "now": now, "f": min(r[0], t), "l": max(r[1], t),
        "src": _with(r[4], src), "u": _with(r[5], uav_id),
        "n": r[6] + (1 if joined else 0)}
    take = position is not None and (r[2] is None or _better(sigma, r[3]))
    q = ("UPDATE incidents SET first_t = :f, last_t = :l, sources = :src, uav_ids = :u, "
         "n_alarms = :n, updated_at = :now")
    if take:
        assert position is not None
        q += ", x = :x, y = :y, sigma = :s, geo = :g"
        upd.update(x=position[0], y=position[1], s=sigma, g=int(geo))
    st = c.execute(sql(q + " WHERE incident_id = :i RETURNING status, status_by"), upd).first()
    return None if st is None else (st[0], st[1])


def _history(c: Connection, inc: str, event: str, by: str, at: float, note: str) -> None:
    c.execute(sql("INSERT INTO incident_history (incident_id, event, by_whom, at, note) "
                  "VALUES (:i, :e, :b, :t, :n)"),
              {"i": inc, "e": event, "b": by, "t": at, "n": note})


def set_status(c: Connection, inc: str, status: str, by: str, note: str) -> bool:
    """Operator decision on an incident; its alarms follow (open → new, confirmed, dismissed;
    closing leaves them as they are). False when there is no such incident."""
    now = time.time()
    r = c.execute(text("UPDATE incidents SET status = :s, status_by = :b, status_at = :t, "
                       "updated_at = :t WHERE incident_id = :i"),
                  {"s": status, "b": by, "t": now, "i": inc})
    if r.rowcount == 0:
        return False
    _history(c, inc, status, by, now, note)
    if status in _ALARM_STATUS:
        ids = [x[0] for x in c.execute(text("SELECT alarm_id FROM alarms WHERE incident_id = :i"),
                                       {"i": inc})]
        c.execute(text("UPDATE alarms SET status = :s, status_by = :b, status_at = :t, "
                       "updated_at = :t WHERE incident_id = :i"),
                  {"s": _ALARM_STATUS[status], "b": by, "t": now, "i": inc})
        for aid in ids:
            c.execute(text("INSERT INTO state_changes (alarm_id, status, changed_by, changed_at, "
                           "note) VALUES (:a, :s, :b, :t, :n)"),
                      {"a": aid, "s": _ALARM_STATUS[status], "b": by, "t": now,
                       "n": f"incident {inc}: {note}" if note else f"incident {inc}"})
    return True


_COLS = ("incident_id, kind, status, status_by, status_at, opened_at, updated_at, first_t, "
         "last_t, x, y, sigma, geo, n_alarms, sources, uav_ids")


def _row(r: Any) -> dict[str, Any]:
    d = dict(r._mapping)
    d["position"] = None if d["x"] is None else [d["x"], d["y"]]
    d.pop("x")
    d.pop("y")
    d["position_sigma"] = d.pop("sigma")
    d["geo"] = bool(d["geo"])
    d["sources"] = json.loads(d["sources"])
    d["uav_ids"] = json.loads(d["uav_ids"])
    return d


def listing(c: Connection, status: str | None, limit: int, offset: int) -> list[dict[str, Any]]:
    where = "WHERE status = :st" if status else ""
    rows = c.execute(text(
        f"SELECT {_COLS}, (SELECT ai.sha256 FROM alarm_images ai JOIN alarms a ON "
        "a.alarm_id = ai.alarm_id WHERE a.incident_id = incidents.incident_id ORDER BY "
        f"a.received_at, ai.idx LIMIT 1) AS thumb FROM incidents {where} "
        "ORDER BY updated_at DESC, incident_id LIMIT :lim OFFSET :off"),
        {"st": status, "lim": int(limit), "off": int(offset)})
    return [_row(r) for r in rows]


def count(c: Connection, status: str | None = None) -> int:
    if status is None:
        return int(c.execute(text("SELECT COUNT(*) FROM incidents")).scalar() or 0)
    return int(c.execute(text("SELECT COUNT(*) FROM incidents WHERE status = :s"),
                         {"s": status}).scalar() or 0)


def get(c: Connection, inc: str) -> dict[str, Any] | None:
    r = c.execute(text(f"SELECT {_COLS} FROM incidents WHERE incident_id = :i"),
                  {"i": inc}).first()
    if r is None:
        return None
    d = _row(r)
    d["alarm_ids"] = [x[0] for x in c.execute(text(
        "SELECT alarm_id FROM alarms WHERE incident_id = :i ORDER BY t, alarm_id"), {"i": inc})]
    d["history"] = [
        {"event": h[0], "by": h[1], "at": h[2], "note": h[3]}
        for h in c.execute(text("SELECT event, by_whom, at, note FROM incident_history WHERE "
                                "incident_id = :i ORDER BY at, id"), {"i": inc})]
    return d
