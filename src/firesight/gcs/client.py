"""UAV side: a durable outbox (a local SQLite queue) that delivers alarms and their evidence images
to the ground station, retrying with exponential back-off until the server acknowledges them.

- :meth:`GcsClient.send` (also the object itself, as an alarm sink ``client(alarm)``) encodes
  the evidence images as JPEG and commits alarm + images to the outbox in one transaction before
  returning: a dropped link, a crashed server or a restart of the UAV process loses nothing.
- A background thread uploads each queued alarm: images first (``PUT /api/v1/images/<sha256>``,
  idempotent), then the alarm (``POST /api/v1/alarms``, idempotent by ``alarm_id``), and removes
  it from the outbox only after the server's 2xx. Delivery is at-least-once on the wire and
  exactly-once in the ground station's database.
- Link errors, 5xx, 429 and 401/403 (a token being fixed) are retried with back-off (doubling from
  ``backoff_min`` to ``backoff_max``, with jitter); a request the server refuses for its content
  (413, 422, 409) is moved to the ``dead`` table and logged, so it cannot block the queue.
- Any payload is survivable: one that cannot be sent at all (NaN/Infinity, which JSON cannot
  carry, or anything else that fails before the request) is dead-lettered with the reason, when
  queued or when found in an outbox written by an older version; the sender thread never dies.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import random
import sqlite3
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..types import Alarm
from .images import encode_jpeg
from .link import Link, LinkError

__all__ = ["Outbox", "GcsClient", "alarm_payload", "ClientStats", "wire_alarm_id",
           "payload_problem"]

log = logging.getLogger(__name__)

_SCHEMA = """
CREATE TABLE IF NOT EXISTS items (
    seq INTEGER PRIMARY KEY AUTOINCREMENT, alarm_id TEXT NOT NULL, payload TEXT NOT NULL,
    created REAL NOT NULL, attempts INTEGER NOT NULL DEFAULT 0, next_try REAL NOT NULL,
    last_error TEXT);
CREATE TABLE IF NOT EXISTS blobs (sha256 TEXT PRIMARY KEY, data BLOB NOT NULL);
CREATE TABLE IF NOT EXISTS item_blobs (seq INTEGER NOT NULL, sha256 TEXT NOT NULL,
    PRIMARY KEY (seq, sha256));
CREATE TABLE IF NOT EXISTS dead (seq INTEGER PRIMARY KEY, alarm_id TEXT NOT NULL,
    payload TEXT NOT NULL, error TEXT NOT NULL, at REAL NOT NULL);
"""


@dataclass
class QueuedItem:
    seq: int
    alarm_id: str
    payload: dict[str, Any]
    created: float
    attempts: int
    body: bytes | None = None
    """The payload as stored (strict JSON), sent as it is; ``None``: not strict JSON (an outbox
    of an older version may hold NaN), encoded again at delivery and refused there."""


class _NonStrict:
    """``json.loads(parse_constant=…)`` hook noting NaN/Infinity (and returning them)."""

    def __init__(self) -> None:
        self.seen = False

    def __call__(self, name: str) -> float:
        self.seen = True
        return float(name)


class Outbox:
    """The SQLite queue file: ``put`` (one transaction), ``due``, ``done``, ``retry``, ``dead``."""

    def __init__(self, path: str | Path, synchronous: str = "NORMAL"):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, check_same_thread=False, timeout=30,
                                   isolation_level=None)
        self._lock = threading.Lock()
        self._db.execute("PRAGMA journal_mode=WAL")
        # WAL + NORMAL survives a crash of this process (not a power cut mid-commit); FULL
        # also survives power loss at one fsync per alarm.
        self._db.execute(f"PRAGMA synchronous={synchronous}")
        self._db.executescript(_SCHEMA)

    def put(self, payload: dict[str, Any], blobs: dict[str, bytes],
            text: str | None = None) -> int:
        """Queue one alarm with its images (``text``: ``payload`` already as JSON); returns its
        sequence number."""
        text = json.dumps(payload) if text is None else text
        with self._lock:
            cur = self._db.cursor()
            cur.execute("BEGIN IMMEDIATE")
            try:
                now = time.time()
                cur.execute("INSERT INTO items (alarm_id, payload, created, next_try) "
                            "VALUES (?, ?, ?, ?)",
                            (payload["alarm_id"], text, now, now))
                seq = int(cur.lastrowid or 0)
                for sha, data in blobs.items():
                    cur.execute("INSERT OR IGNORE INTO blobs VALUES (?, ?)", (sha, data))
                    cur.execute("INSERT OR IGNORE INTO item_blobs VALUES (?, ?)", (seq, sha))
                cur.execute("COMMIT")
            except BaseException:
                cur.execute("ROLLBACK")
                raise
        return seq

    def due(self, now: float | None = None, limit: int = 50) -> list[QueuedItem]:
        """Queued items whose retry time has come, oldest first."""
        now = time.time() if now is None else now
        with self._lock:
            rows = self._db.execute(
                "SELECT seq, alarm_id, payload, created, attempts FROM items WHERE next_try <= ? "
                "ORDER BY seq LIMIT ?", (now, limit)).fetchall()
        out = []
        for r in rows:
            nonstrict = _NonStrict()
            try:
                payload = json.loads(r[2], parse_constant=nonstrict)
            except ValueError as exc:  # a corrupt row must not block the queue
                item = QueuedItem(r[0], r[1], {"raw": str(r[2])[:1000]}, r[3], r[4])
                self.dead(item, f"corrupt outbox entry: {exc}")
                continue
            body = None if nonstrict.seen else str(r[2]).encode("utf-8")
            out.append(QueuedItem(r[0], r[1], payload, r[3], r[4], body))
        return out

    def next_due_time(self) -> float | None:
        with self._lock:
            r = self._db.execute("SELECT MIN(next_try) FROM items").fetchone()
        return None if r[0] is None else float(r[0])

    def blob(self, sha: str) -> bytes:
        with self._lock:
            r = self._db.execute("SELECT data FROM blobs WHERE sha256 = ?", (sha,)).fetchone()
        if r is None:
            raise KeyError(sha)
        return bytes(r[0])

    def _drop(self, cur: sqlite3.Cursor, seq: int) -> None:
        shas = [r[0] for r in cur.execute("SELECT sha256 FROM item_blobs WHERE seq = ?", (seq,))]
        cur.execute("DELETE FROM item_blobs WHERE seq = ?", (seq,))
        cur.execute("DELETE FROM items WHERE seq = ?", (seq,))
        for sha in shas:
            if cur.execute("SELECT 1 FROM item_blobs WHERE sha256 = ? LIMIT 1", (sha,)).fetchone() \
                    is None:
                cur.execute("DELETE FROM blobs WHERE sha256 = ?", (sha,))

    def done(self, seq: int) -> None:
        """The server acknowledged item ``seq``: remove it and its now-unused images."""
        with self._lock:
            cur = self._db.cursor()
            cur.execute("BEGIN IMMEDIATE")
            self._drop(cur, seq)
            cur.execute("COMMIT")

    def retry(self, seq: int, delay: float, error: str) -> None:
        """Try item ``seq`` again after ``delay`` seconds."""
        with self._lock:
            self._db.execute("UPDATE items SET attempts = attempts + 1, next_try = ?, "
                             "last_error = ? WHERE seq = ?", (time.time() + delay, error, seq))

    def dead(self, item: QueuedItem, error: str) -> None:
        """The server refused item ``seq`` for its content: keep it aside, off the queue."""
        with self._lock:
            cur = self._db.cursor()
            cur.execute("BEGIN IMMEDIATE")
            cur.execute("INSERT OR REPLACE INTO dead VALUES (?, ?, ?, ?, ?)",
                        (item.seq, item.alarm_id, json.dumps(item.payload), error, time.time()))
            self._drop(cur, item.seq)
            cur.execute("COMMIT")

    def put_dead(self, payload: dict[str, Any], error: str) -> int:
        """Record an alarm that cannot be sent at all, with the reason (never queued)."""
        text_ = json.dumps(payload, default=repr)  # NaN allowed here: it is a record
        with self._lock:
            cur = self._db.cursor()
            cur.execute("BEGIN IMMEDIATE")
            seq = int(cur.execute("SELECT COALESCE(MAX(seq), 0) + 1 FROM (SELECT seq FROM items "
                                  "UNION ALL SELECT seq FROM dead)").fetchone()[0])
            cur.execute("INSERT INTO dead VALUES (?, ?, ?, ?, ?)",
                        (seq, str(payload.get("alarm_id", "?")), text_, error, time.time()))
            cur.execute("COMMIT")
        return seq

    def pending(self) -> int:
        with self._lock:
            return int(self._db.execute("SELECT COUNT(*) FROM items").fetchone()[0])

    def dead_items(self) -> list[tuple[str, str]]:
        with self._lock:
            return [(r[0], r[1]) for r in self._db.execute("SELECT alarm_id, error FROM dead")]

    def close(self) -> None:
        with self._lock:
            self._db.close()


def wire_alarm_id(alarm_id: str, uav_id: str) -> str:
    """The alarm id as sent: in the vehicle's namespace ``<uav_id>-…`` (the station accepts only
    those from a ``uav`` token). An id already in it is kept; another (e.g. a UUID from the
    simulator) is prefixed, or hashed when the result would exceed 128 characters."""
    if alarm_id.startswith(f"{uav_id}-"):
        return alarm_id
    out = f"{uav_id}-{alarm_id}"
    if len(out) > 128:
        out = f"{uav_id}-{hashlib.sha256(alarm_id.encode()).hexdigest()[:32]}"
    return out


def alarm_payload(alarm: Alarm, uav_position: tuple[float, ...] | None = None,
                  jpeg_quality: int = 90) -> tuple[dict[str, Any], dict[str, bytes]]:
    """The JSON body of ``POST /api/v1/alarms`` and the encoded images ``{sha256: jpeg}``."""
    blobs: dict[str, bytes] = {}
    shas: list[str] = []
    for img in alarm.evidence:
        data = encode_jpeg(img, jpeg_quality)
        sha = hashlib.sha256(data).hexdigest()
        blobs[sha] = data
        shas.append(sha)
    per_image = len(alarm.detections) == len(alarm.evidence) and len(alarm.evidence) > 1
    dets = []
    for k, d in enumerate(alarm.detections[:64]):
        j = d.to_json()
        j["centroid"] = [float(d.centroid[0]), float(d.centroid[1])]
        j["image_index"] = k if per_image else 0
        if j.get("score") is None:
            j.pop("score", None)
        # the server refuses non-finite numbers: a NaN feature must not cost the whole alarm
        feats = {str(n)[:64]: v for n, v in j.get("features", {}).items() if math.isfinite(v)}
        j["features"] = dict(list(feats.items())[:32])
        if j.get("position") is not None and not all(map(math.isfinite, j["position"])):
            j.pop("position")
            j.pop("position_sigma", None)
        if j.get("position_sigma") is not None and not math.isfinite(j["position_sigma"]):
            j["position_sigma"] = None
        if not all(map(math.isfinite, j["centroid"])):
            j.pop("centroid")
        dets.append(j)
    state = "confirmed" if alarm.state == "confirmed" else "candidate"
    pos = alarm.position
    if pos is not None and not all(math.isfinite(float(v)) for v in pos):
        pos = None
    sigma = alarm.position_sigma
    if sigma is not None and not math.isfinite(float(sigma)):
        sigma = None
    payload: dict[str, Any] = {
        "alarm_id": wire_alarm_id(alarm.alarm_id, alarm.uav_id), "uav_id": alarm.uav_id,
        "t": float(alarm.t),
        "kind": alarm.kind, "state": state, "track_id": alarm.track_id,
        "position": None if pos is None else [float(v) for v in pos],
        "position_sigma": None if sigma is None else float(sigma), "geo": bool(alarm.geo),
        "detections": dets,
        "images": shas, "message": alarm.message[:500],
    }
    if uav_position is not None:
        up = [float(v) for v in uav_position]
        if all(map(math.isfinite, up)):  # a GNSS dropout loses the UAV position, not the alarm
            payload["uav_position"] = up
    return payload, blobs


def payload_problem(payload: Any) -> str | None:
    """Why ``payload`` cannot be sent as an alarm body, or ``None`` when it can: it must be a
    JSON object with an ``alarm_id`` and only finite numbers (strict JSON has no NaN)."""
    return _strict_json(payload)[1]


def _strict_json(payload: Any) -> tuple[str | None, str | None]:
    """``(the payload as strict JSON, None)``, or ``(None, why it cannot be sent)``."""
    if not isinstance(payload, dict) or not isinstance(payload.get("alarm_id"), str):
        return None, "not an alarm object with an alarm_id"
    try:
        return json.dumps(payload, allow_nan=False), None
    except ValueError as exc:
        return None, f"not strict JSON: {exc} (a NaN or Infinity, e.g. from a GNSS dropout)"
    except TypeError as exc:
        return None, f"not JSON: {exc}"


@dataclass
class ClientStats:
    """What the sender has done (for load tests and logs)."""

    delivered: int = 0
    retries: int = 0
    dead: int = 0
    request_latency: list[float] = field(default_factory=list)  # images + alarm upload, s
    delivery_latency: list[float] = field(default_factory=list)  # queued → acknowledged


class _Permanent(Exception):
    pass


class GcsClient:
    """Durable alarm uploader; call it with a :class:`~firesight.types.Alarm` to queue one.

    Parameters
    ----------
    url:
        Ground station base URL, e.g. ``http://127.0.0.1:8600``.
    token:
        A ``uav`` (or stronger) token.
    outbox:
        Path of the SQLite outbox file (reopened after a restart: its queue is sent).
    start:
        Start the sender thread now (else call :meth:`start`).
    """

    def __init__(self, url: str, token: str, outbox: str | Path, *, timeout: float = 10.0,
                 backoff_min: float = 0.2, backoff_max: float = 30.0, start: bool = True,
                 on_delivered: Callable[[str, dict[str, Any]], None] | None = None):
        self.url = url.rstrip("/")
        self.outbox = Outbox(outbox)
        self.backoff_min = backoff_min
        self.backoff_max = backoff_max
        self.stats = ClientStats()
        self.on_delivered = on_delivered
        self._link = Link(self.url, token, timeout=timeout)
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._idle = threading.Event()
        self._thread: threading.Thread | None = None
        self._link_failures = 0
        if start:
            self.start()

    # --- queueing --------------------------------------------------------------------------

    def send(self, alarm: Alarm, uav_position: tuple[float, ...] | None = None) -> int:
        """Queue ``alarm`` durably (returns once it is on disk) and wake the sender."""
        payload, blobs = alarm_payload(alarm, uav_position)
        return self.send_payload(payload, blobs)

    __call__ = send

    def send_payload(self, payload: dict[str, Any], blobs: dict[str, bytes]) -> int:
        """Queue an already-encoded alarm (``payload`` as in :func:`alarm_payload`); one that
        cannot be sent (not strict JSON: NaN, Infinity, other objects) goes straight to the dead
        table with the reason, and the queue keeps moving."""
        text, problem = _strict_json(payload)
        if problem is not None:
            log.error("alarm %s not sendable: %s (kept in the dead table)",
                      payload.get("alarm_id"), problem)
            self.stats.dead += 1
            return self.outbox.put_dead(payload, problem)
        seq = self.outbox.put(payload, blobs, text)
        self._idle.clear()
        self._wake.set()
        return seq

    def pending(self) -> int:
        """Alarms queued and not yet acknowledged."""
        return self.outbox.pending()

    # --- sending ---------------------------------------------------------------------------

    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="gcs-outbox", daemon=True)
            self._thread.start()

    def flush(self, timeout: float = 30.0) -> bool:
        """Wait until the outbox is empty (True) or ``timeout`` seconds pass (False)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.outbox.pending() == 0:
                return True
            self._wake.set()
            self._idle.wait(min(0.05, max(0.0, end - time.monotonic())))
        return self.outbox.pending() == 0

    def close(self, flush_timeout: float = 0.0) -> None:
        """Stop the sender (after trying to flush for ``flush_timeout`` s); the queue stays on
        disk for the next start."""
        if flush_timeout > 0:
            self.flush(flush_timeout)
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        self._link.close()
        self.outbox.close()

    def _backoff(self, attempts: int) -> float:
        d = min(self.backoff_max, self.backoff_min * (2 ** min(attempts, 20)))
        return d * (0.5 + random.random() / 2)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._step()
            except Exception:  # never let the sender die: log, pause, go on
                log.exception("outbox sender error; continuing")
                self._stop.wait(1.0)

    def _step(self) -> None:
        items = self.outbox.due()
        if not items:
            self._idle.set()
            nxt = self.outbox.next_due_time()
            wait = 1.0 if nxt is None else max(0.0, min(1.0, nxt - time.time()))
            self._wake.wait(wait)
            self._wake.clear()
            return
        for item in items:
            if self._stop.is_set():
                return
            if not self._deliver(item):
                # the link (or server) is down: back off as a whole, not item by item
                self._stop.wait(self._backoff(self._link_failures - 1))
                break
            self._link_failures = 0

    def _deliver(self, item: QueuedItem) -> bool:
        """Try one item; False when the link (not the item) failed."""
        t0 = time.perf_counter()
        try:
            for sha in dict.fromkeys(item.payload.get("images", [])):
                self._check(*self._link.request("PUT", f"/api/v1/images/{sha}",
                                                self.outbox.blob(sha), "image/jpeg"))
            body = item.body if item.body is not None else \
                json.dumps(item.payload, allow_nan=False).encode("utf-8")
            answer = self._check(*self._link.request("POST", "/api/v1/alarms", body,
                                                     "application/json"))
            self.stats.request_latency.append(time.perf_counter() - t0)
        except _Permanent as exc:
            log.error("ground station refused alarm %s: %s (kept in the dead table)",
                      item.alarm_id, exc)
            self.outbox.dead(item, str(exc))
            self.stats.dead += 1
            return True
        except (LinkError, _Retry, OSError) as exc:
            self._link_failures += 1
            delay = self._backoff(item.attempts)
            if item.attempts == 0 or item.attempts % 10 == 0:
                log.warning("alarm %s not delivered (%s); retrying in %.1f s", item.alarm_id,
                            exc, delay)
            self.outbox.retry(item.seq, delay, str(exc)[:500])
            self.stats.retries += 1
            return False
        except Exception as exc:  # the item itself cannot be sent (e.g. NaN, a missing blob)
            reason = f"not sendable: {type(exc).__name__}: {exc}"[:500]
            log.error("alarm %s %s (kept in the dead table)", item.alarm_id, reason)
            self.outbox.dead(item, reason)
            self.stats.dead += 1
            return True
        self.outbox.done(item.seq)
        self.stats.delivered += 1
        self.stats.delivery_latency.append(time.time() - item.created)
        if self.on_delivered is not None:
            self.on_delivered(item.alarm_id, json.loads(answer))
        return True

    @staticmethod
    def _check(status: int, body: bytes) -> bytes:
        """``body`` of a 2xx; otherwise :class:`_Permanent` (refused for its content) or
        :class:`_Retry`."""
        if status < 300:
            return body
        detail = body[:300].decode("utf-8", "replace")
        if status in (409, 413, 422) or (status == 400):
            raise _Permanent(f"HTTP {status}: {detail}")
        raise _Retry(f"HTTP {status}: {detail}")


class _Retry(Exception):
    pass
