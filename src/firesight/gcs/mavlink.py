"""MAVLink (pymavlink, MAVLink 2, ``common`` dialect) on both ends of the link.

UAV side, :class:`MavlinkEmitter` (component ``MAV_COMP_ID_ONBOARD_COMPUTER``), per alarm:

1. ``STATUSTEXT`` — severity ``ALERT`` for a confirmed fire, ``WARNING`` for a candidate; text
   ≤ 50 characters: ``"FIRE CONFIRMED T12 42.00123,-8.00456"``.
2. ``CAMERA_TRACKING_GEO_STATUS`` — the fire's position (lat/lon, degE7) and its horizontal
   accuracy ``h_acc`` = the position's 1-σ in metres.
3. ``CAMERA_IMAGE_CAPTURED`` — camera (UAV) position, ``image_index`` = track id, and
   ``file_url`` = where the evidence image can be fetched.

plus ``HEARTBEAT`` (``MAV_TYPE_ONBOARD_CONTROLLER``) from :meth:`MavlinkEmitter.heartbeat`.

Authentication: MAVLink 2 message signing (a shared 32-byte key, SHA-256 signatures with a
per-stream timestamp against replay). The emitter signs everything when given a key; the ingest
accepts **only** signed MAVLink 2 messages whose signature verifies with the station's key and
whose system id is configured — unsigned, MAVLink 1, badly signed, replayed (old timestamp) and
unknown-system messages are counted and dropped. The signature is checked *before* the stream's
timestamp is advanced (pymavlink's own check advances it first, so a forged message could
block a stream).

Ground side, :class:`MavlinkIngest` (``firesight gcs serve --mavlink udpin:…``) turns the same
stream into alarms ``mav-<sys>-<comp>-T<track>`` in the store (a candidate later confirmed updates
the same alarm; a STATUSTEXT alone already raises it, without a position), and
``GLOBAL_POSITION_INT`` from an autopilot into the UAV's track on the map.
Local ``(east, north)`` positions are converted to lat/lon with a :class:`~.geo.GeoRef` origin on
the UAV and back on the ground when the station has the same origin.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import re
import threading
import time
from dataclasses import dataclass
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav  # noqa: E402

from ..errors import InputError  # noqa: E402
from ..types import Alarm  # noqa: E402
from .geo import GeoRef  # noqa: E402
from .store import AlarmUpload, Store  # noqa: E402

__all__ = ["MavlinkEmitter", "MavlinkIngest", "status_text", "parse_status_text",
           "read_key", "signing_timestamp"]

log = logging.getLogger(__name__)

_TEXT = re.compile(r"^(FIRE|SMOKE) (CONFIRMED|CANDIDATE) T(-?\d+)")
NAN = float("nan")


def status_text(alarm: Alarm, lonlat: tuple[float, float] | None) -> str:
    """The ≤ 50-character STATUSTEXT of an alarm."""
    s = f"{alarm.kind.upper()} {'CONFIRMED' if alarm.state == 'confirmed' else 'CANDIDATE'} " \
        f"T{alarm.track_id if alarm.track_id is not None else 0}"
    if lonlat is not None:
        s += f" {lonlat[1]:.5f},{lonlat[0]:.5f}"
    return s[:50]


def parse_status_text(text: str) -> tuple[str, str, int] | None:
    """``(kind, state, track)`` from a firesight STATUSTEXT, ``None`` for other texts."""
    m = _TEXT.match(text)
    if m is None:
        return None
    return m.group(1).lower(), m.group(2).lower(), int(m.group(3))


_EPOCH_2015 = 1420070400


def signing_timestamp(now: float | None = None) -> int:
    """MAVLink 2 signing time: units of 10 µs since 2015-01-01 UTC."""
    return int(((time.time() if now is None else now) - _EPOCH_2015) * 100_000)


def read_key(path: str) -> bytes:
    """A 32-byte signing key from a file of 64 hex digits (e.g. ``openssl rand -hex 32``)."""
    try:
        text_ = open(path, encoding="ascii").read().strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("mavlink key", f"cannot read {path}: {exc}") from None
    try:
        key = bytes.fromhex(text_)
    except ValueError:
        key = b""
    if len(key) != 32:
        raise InputError("mavlink key", f"{path} must hold 64 hex digits (32 bytes)")
    return key


def _check_signature(self: Any, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """Signature first, then the per-stream timestamp (replay); see the module docstring."""
    h = hashlib.sha256()
    h.update(self.signing.secret_key)
    h.update(msgbuf[:-6])
    if h.digest()[:6] != bytes(msgbuf[-6:]):
        return False
    tlow, thigh = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
    timestamp = tlow + (thigh << 32)
    key = (msgbuf[-13], src_system, src_component)
    last = self.signing.stream_timestamps.get(key)
    if last is not None and timestamp <= last:
        return False  # replayed or reordered
    if last is None and timestamp + 6_000_000 < self.signing.timestamp:
        return False  # a "new" stream more than a minute old: a replay after our restart
    self.signing.stream_timestamps[key] = timestamp
    self.signing.timestamp = max(self.signing.timestamp, timestamp)
    return True


def _verifying(m: Any, key: bytes) -> Any:
    """Make MAVLink object ``m`` accept only messages signed with ``key``."""
    import types

    m.signing.secret_key = key
    m.signing.sign_outgoing = False
    m.signing.allow_unsigned_callback = None
    m.signing.timestamp = signing_timestamp()
    m.check_signature = types.MethodType(_check_signature, m)
    return m


def _connect(url: str, **kw: Any) -> Any:
    return mavutil.mavlink_connection(url, dialect="common", autoreconnect=True, **kw)


class MavlinkEmitter:
    """Send alarms as MAVLink messages (``url`` e.g. ``udpout:127.0.0.1:14550`` or a serial
    device ``/dev/ttyUSB0`` with ``baud``)."""

    def __init__(self, url: str = "udpout:127.0.0.1:14550", system_id: int = 1,
                 component_id: int = mav.MAV_COMP_ID_ONBOARD_COMPUTER,
                 georef: GeoRef | None = None, baud: int = 57600, key: bytes | None = None,
                 link_id: int = 0):
        self.conn = _connect(url, source_system=system_id, source_component=component_id,
                             baud=baud)
        if key is not None:  # sign every message (MAVLink 2 signing)
            self.conn.setup_signing(key, sign_outgoing=True, link_id=link_id,
                                    initial_timestamp=signing_timestamp())
        self.georef = georef
        self.t0 = time.monotonic()
        self._hb_stop = threading.Event()
        self._hb: threading.Thread | None = None

    def start_heartbeat(self, interval_s: float = 1.0) -> None:
        """Send HEARTBEAT every ``interval_s`` seconds from a background thread (MAVLink
        peers consider a component gone after a few missed heartbeats)."""
        def beat() -> None:
            while not self._hb_stop.is_set():
                self.heartbeat()
                self._hb_stop.wait(interval_s)

        self._hb = threading.Thread(target=beat, name="mavlink-heartbeat", daemon=True)
        self._hb.start()

    def _boot_ms(self) -> int:
        return int((time.monotonic() - self.t0) * 1000) & 0xFFFFFFFF

    def heartbeat(self) -> None:
        """HEARTBEAT of an onboard computer."""
        self.conn.mav.heartbeat_send(mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID,
                                     0, 0, mav.MAV_STATE_ACTIVE)

    def _lonlat(self, pos: tuple[float, float] | None, geo: bool) -> tuple[float, float] | None:
        if pos is None:
            return None
        if geo:
            return float(pos[0]), float(pos[1])
        if self.georef is None:
            raise InputError("mavlink", "a local (east, north) position needs a geo reference "
                             "(origin) to be sent as lat/lon")
        return self.georef.to_lonlat(float(pos[0]), float(pos[1]))

    def send(self, alarm: Alarm, evidence_url: str = "",
             uav_position: tuple[float, float, float] | None = None) -> None:
        """STATUSTEXT + CAMERA_TRACKING_GEO_STATUS + CAMERA_IMAGE_CAPTURED for one alarm.

        ``uav_position`` is ``(x, y, alt_m)`` in the alarm's frame (local or lon/lat).
        """
        ll = self._lonlat(alarm.position, alarm.geo)
        sev = mav.MAV_SEVERITY_ALERT if alarm.state == "confirmed" else mav.MAV_SEVERITY_WARNING
        self.conn.mav.statustext_send(sev, status_text(alarm, ll).encode("ascii"))
        if ll is not None:
            h_acc = float(alarm.position_sigma) if alarm.position_sigma is not None else NAN
            self.conn.mav.camera_tracking_geo_status_send(
                mav.CAMERA_TRACKING_STATUS_FLAGS_ACTIVE, round(ll[1] * 1e7), round(ll[0] * 1e7),
                NAN, h_acc, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN)
        cam = ll
        alt_mm = 0
        if uav_position is not None:
            cam = self._lonlat((uav_position[0], uav_position[1]), alarm.geo)
            alt_mm = round(float(uav_position[2]) * 1000)
        if cam is not None:
            track = alarm.track_id if alarm.track_id is not None else 0
            self.conn.mav.camera_image_captured_send(
                self._boot_ms(), int(time.time() * 1e6), 0, round(cam[1] * 1e7),
                round(cam[0] * 1e7), alt_mm, alt_mm, [1.0, 0.0, 0.0, 0.0], int(track), 1,
                evidence_url[:205].encode("ascii", "replace"))

    __call__ = send

    def close(self) -> None:
        self._hb_stop.set()
        if self._hb is not None:
            self._hb.join(timeout=5)
        self.conn.close()


@dataclass
class _Context:
    kind: str = "fire"
    state: str = "candidate"
    track: int = 0


class MavlinkIngest:
    """Background thread reading a MAVLink stream into the store (see the module docstring)."""

    def __init__(self, url: str, store: Store, georef: GeoRef | None = None,
                 key: bytes | None = None, systems: list[int] | tuple[int, ...] = ()):
        if key is None or len(key) != 32:
            raise InputError("mavlink key", "MAVLink ingest needs a 32-byte signing key: "
                             "unsigned MAVLink is not accepted")
        if not systems:
            raise InputError("mavlink systems", "MAVLink ingest needs the system ids to accept")
        self.key = key
        self.systems = frozenset(int(s) for s in systems)
        self.rejected = 0
        self._parser: Any = None
        self.url = url
        self.store = store
        self.georef = georef
        self.conn: Any = None
        self._sock: Any = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._ctx: dict[tuple[int, int], _Context] = {}
        self.alarms = 0
        self.messages = 0
        self.errors = 0
        self.heartbeats: dict[int, int] = {}
        self.last_seen: dict[int, float] = {}

    def start(self) -> None:
        if self.url.startswith("udpin:"):
            # UDP: parse each datagram on its own, so a corrupt datagram (e.g. a start byte
            # announcing 255 payload bytes) cannot swallow the next, valid ones.
            import socket

            host, port = self.url[len("udpin:"):].rsplit(":", 1)
            self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._sock.bind((host, int(port)))
            self._sock.settimeout(0.3)
            self._parser = _verifying(mav.MAVLink(None, srcSystem=255, srcComponent=190),
                                      self.key)
            self._parser.robust_parsing = True
        else:
            self.conn = _connect(self.url, source_system=255, source_component=190)
            self.conn.mav.robust_parsing = True  # bad bytes are skipped, not raised
            _verifying(self.conn.mav, self.key)
        self._thread = threading.Thread(target=self._run, name="mavlink-ingest", daemon=True)
        self._thread.start()
        log.warning("ingesting MAVLink from %s", self.url)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        if self.conn is not None:
            self.conn.close()
        if self._sock is not None:
            self._sock.close()

    def _datagrams(self) -> list[Any]:

        assert self._sock is not None
        try:
            data, _addr = self._sock.recvfrom(65535)
        except TimeoutError:
            return []
        parser = self._parser  # one parser: its signing state (stream timestamps) persists
        parser.buf, parser.buf_index = bytearray(), 0  # a datagram never continues another
        parser.expected_length = mav.HEADER_LEN_V1 + 2
        return [m for m in (parser.parse_buffer(data) or []) if m is not None]

    def _run(self) -> None:
        while not self._stop.is_set():
            if self._sock is not None:
                try:
                    msgs = self._datagrams()
                except Exception as exc:
                    log.warning("MAVLink read error: %s", exc)
                    self.errors += 1
                    continue
                for m in msgs:
                    if m.get_type() == "BAD_DATA":
                        self.errors += 1
                        continue
                    try:
                        self.handle(m)
                    except Exception:
                        log.exception("MAVLink message %s not ingested", m.get_type())
                continue
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.3)
            except Exception as exc:  # a bad datagram must not stop the ingest
                log.warning("MAVLink read error: %s", exc)
                self.errors += 1
                continue
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            try:
                self.handle(msg)
            except Exception:
                log.exception("MAVLink message %s not ingested", msg.get_type())

    def _position(self, lat_e7: int, lon_e7: int) -> tuple[tuple[float, float], bool]:
        lon, lat = lon_e7 / 1e7, lat_e7 / 1e7
        if self.georef is not None:
            return self.georef.to_local(lon, lat), False
        return (lon, lat), True

    def handle(self, msg: Any) -> None:
        """Ingest one decoded (signature-verified) message from a configured system."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src[0] not in self.systems or not msg.get_signed():
            self.rejected += 1
            return
        self.messages += 1
        typ = msg.get_type()
        uav = f"mav-{src[0]}"
        ctx = self._ctx.setdefault(src, _Context())
        if typ == "HEARTBEAT":
            self.heartbeats[src[0]] = self.heartbeats.get(src[0], 0) + 1
            self.last_seen[src[0]] = time.time()
        elif typ == "STATUSTEXT":
            parsed = parse_status_text(msg.text)
            if parsed is not None:
                ctx.kind, ctx.state, ctx.track = parsed
                if msg.severity <= mav.MAV_SEVERITY_ALERT:
                    ctx.state = "confirmed"
                self._upsert(src, uav, ctx)  # an alarm even before (or without) a position
        elif typ == "CAMERA_TRACKING_GEO_STATUS":
            if not msg.tracking_status & mav.CAMERA_TRACKING_STATUS_FLAGS_ACTIVE:
                return
            pos, geo = self._position(msg.lat, msg.lon)
            sigma = float(msg.h_acc) if math.isfinite(msg.h_acc) else None
            self._upsert(src, uav, ctx, position=pos, position_sigma=sigma, geo=geo)
        elif typ == "CAMERA_IMAGE_CAPTURED":
            cam, geo = self._position(msg.lat, msg.lon)
            url = msg.file_url.rstrip("\x00") if isinstance(msg.file_url, str) else ""
            ctx.track = int(msg.image_index)
            self._upsert(src, uav, ctx, geo=geo, uav_position=(cam[0], cam[1],
                                                                msg.relative_alt / 1000.0),
                         evidence_urls=[url] if url else [])
        elif typ == "GLOBAL_POSITION_INT":
            pos, geo = self._position(msg.lat, msg.lon)
            self.store.record_uav_positions(uav, [(time.time(), pos[0], pos[1],
                                                   msg.relative_alt / 1000.0)], geo)

    def _upsert(self, src: tuple[int, int], uav: str, ctx: _Context, **kw: Any) -> None:
        aid = f"mav-{src[0]}-{src[1]}-T{ctx.track}"
        self.store.upsert_alarm(AlarmUpload(
            alarm_id=aid, uav_id=uav, t=time.time(), kind=ctx.kind, uav_state=ctx.state,
            track_id=ctx.track, message=f"via MAVLink from system {src[0]}", **kw))
        self.alarms += 1
