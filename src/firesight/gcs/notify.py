"""Phone notifications of incidents through Apprise URLs (``ntfy://``, ``tgram://``,
``mailto://``, ``json://`` …): a title, the fire's coordinates and the first evidence image
attached.

- One notification per incident state change — when an incident **opens**, is **confirmed** and
  is **closed** — never per alarm: the 13 track fragments of one fire make one message.

- Rate-limited per fire (alarm id): at most one notification per ``min_interval_s``, except that
  an escalation (UAV or operator confirmation) is always sent once.
- Sent from a background thread; a failed send is retried with back-off (``retries`` times,
  doubling from ``backoff_s``) and every failure is logged; the final give-up is logged as an
  error.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import quote

from .exports import lonlat
from .geo import GeoRef
from .store import Store

__all__ = ["Notifier", "Notification", "compose", "compose_incident", "NOTIFY_STATES"]

NOTIFY_STATES = ("opened", "confirmed", "closed")
"""Incident events that are notified."""

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Notification:
    """One message to send."""

    key: str
    title: str
    body: str
    attachment: str | None = None


@dataclass
class _Sent:
    at: float
    level: int


def compose(alarm: dict[str, Any], georef: GeoRef | None, image_url: str | None) -> Notification:
    """Title, body (coordinates, uncertainty, state) and attachment of an alarm."""
    ll = lonlat(alarm, georef)
    confirmed = alarm["status"] == "confirmed" or alarm["uav_state"] == "confirmed"
    what = "FIRE" if alarm["kind"] == "fire" else "SMOKE"
    title = f"{what} {'confirmed' if confirmed else 'candidate'} — UAV {alarm['uav_id']}"
    if ll is not None:
        where = f"{ll[1]:.5f}, {ll[0]:.5f} (lat, lon)"
    elif alarm.get("position") is not None:
        where = "local E {:.1f} m, N {:.1f} m".format(*alarm["position"])
    else:
        where = "position unknown"
    sigma = alarm.get("position_sigma")
    body = (f"{where}" + (f" ± {sigma:.0f} m" if sigma is not None else "") +
            f"\nalarm {alarm['alarm_id']}, track {alarm.get('track_id')}, operator status "
            f"{alarm['status']}" + (f"\n{alarm['message']}" if alarm.get("message") else ""))
    return Notification(alarm["alarm_id"], title, body, image_url)


def compose_incident(inc: dict[str, Any], state: str, georef: GeoRef | None,
                     image_url: str | None) -> Notification:
    """Title and body of an incident state change (``opened``, ``confirmed``, ``closed``)."""
    what = "FIRE" if inc["kind"] == "fire" else "SMOKE"
    title = f"{what} incident {state} — {', '.join(inc['uav_ids'][:3])}"
    pos = inc.get("position")
    ll = None
    if pos is not None:
        ll = tuple(pos) if inc["geo"] else (georef.to_lonlat(*pos) if georef else None)
    if ll is not None:
        where = f"{ll[1]:.5f}, {ll[0]:.5f} (lat, lon)"
    elif pos is not None:
        where = "local E {:.1f} m, N {:.1f} m".format(*pos)
    else:
        where = "position unknown"
    sigma = inc.get("position_sigma")
    by = f" by {inc['status_by']}" if state != "opened" and inc.get("status_by") else ""
    body = (where + (f" ± {sigma:.0f} m" if sigma is not None else "") +
            f"\nincident {inc['incident_id']}{by}: {inc['n_alarms']} alarm"
            f"{'s' if inc['n_alarms'] != 1 else ''}, status {inc['status']}")
    return Notification(f"{inc['incident_id']}:{state}", title, body, image_url)


@dataclass
class Notifier:
    """Send alarm notifications for ``store`` events to Apprise ``urls``."""

    urls: Sequence[str]
    store: Store
    georef: GeoRef | None = None
    min_interval_s: float = 300.0
    retries: int = 4
    backoff_s: float = 1.0
    sent: list[Notification] = field(default_factory=list)
    failures: int = 0

    def __post_init__(self) -> None:
        import apprise

        self._apprise = apprise.Apprise()
        for u in self.urls:
            if not self._apprise.add(u):
                log.error("notification URL not understood by Apprise: %s", u.split(":")[0])
        self._q: queue.Queue[Notification | None] = queue.Queue()
        self._last: dict[str, _Sent] = {}
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def start(self) -> None:
        self.store.subscribe(self.on_event)
        self._thread = threading.Thread(target=self._run, name="notifier", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        self._q.put(None)
        if self._thread is not None:
            self._thread.join(timeout)

    def on_event(self, ev: dict[str, Any]) -> None:
        """Store listener: queue a notification when an incident opens, is confirmed or closed."""
        if ev.get("type") != "incident" or ev.get("state") not in NOTIFY_STATES:
            return
        inc = self.store.get_incident(ev["incident_id"])
        if inc is None:
            return
        attach = None
        for a in inc.get("alarms", []):
            if a["images"]:
                img = a["images"][0]
                ext = "png" if img["mime"] == "image/png" else "jpg"
                path = self.store.image_path(img["sha256"])
                attach = (f"file://{quote(str(path))}?name=evidence.{ext}"
                          f"&mime={quote(img['mime'])}")
                break
        self._q.put(compose_incident(inc, ev["state"], self.georef, attach))

    def on_alarm_event(self, ev: dict[str, Any]) -> None:
        """Per-alarm notifications (the behaviour before incidents; not subscribed by default):
        queue one when the rate limit allows."""
        if ev.get("type") not in ("alarm", "status"):
            return
        if ev.get("type") == "status" and ev.get("status") != "confirmed":
            return
        alarm = self.store.get_alarm(ev["alarm_id"])
        if alarm is None:
            return
        level = 1 if (alarm["status"] == "confirmed" or alarm["uav_state"] == "confirmed") else 0
        now = time.monotonic()
        with self._lock:
            last = self._last.get(alarm["alarm_id"])
            if last is not None and level <= last.level and now - last.at < self.min_interval_s:
                return
            self._last[alarm["alarm_id"]] = _Sent(now, max(level, last.level if last else 0))
        attach = None
        if alarm["images"]:
            img = alarm["images"][0]
            ext = "png" if img["mime"] == "image/png" else "jpg"
            path = self.store.image_path(img["sha256"])
            attach = (f"file://{quote(str(path))}?name=evidence.{ext}"
                      f"&mime={quote(img['mime'])}")
        self._q.put(compose(alarm, self.georef, attach))

    def _run(self) -> None:
        while not self._stop.is_set():
            n = self._q.get()
            if n is None:
                return
            self._send(n)

    def _send(self, n: Notification) -> bool:
        delay = self.backoff_s
        for attempt in range(self.retries + 1):
            try:
                ok = bool(self._apprise.notify(title=n.title, body=n.body, attach=n.attachment))
            except Exception as exc:  # a plugin bug must not kill the notifier
                log.warning("notification %s raised %s", n.key, exc)
                ok = False
            if ok:
                self.sent.append(n)
                return True
            self.failures += 1
            if attempt < self.retries:
                log.warning("notification for alarm %s failed (attempt %d); retrying in %.1f s",
                            n.key, attempt + 1, delay)
                if self._stop.wait(delay):
                    break
                delay *= 2
        log.error("notification for alarm %s not delivered after %d attempts", n.key,
                  self.retries + 1)
        return False
