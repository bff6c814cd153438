"""Standard exports of the ground station's fires.

- :func:`geojson` — a GeoJSON FeatureCollection (RFC 7946): one Point per alarm in WGS84
  ``[lon, lat]``; alarms in local metres are converted with the station's origin, or carry
  ``geometry: null`` (allowed by RFC 7946 §3.2) with their local position in the properties.
- :func:`cap_alert` — a CAP 1.2 (OASIS Common Alerting Protocol) ``<alert>`` for one
  operator-confirmed fire, with a ``<circle>`` area of the position's 3-σ radius.
- :func:`firms_csv` — CSV with NASA FIRMS active-fire column names (``latitude, longitude,
  bright_ti4, scan, track, acq_date, acq_time, satellite, instrument, confidence, version,
  bright_ti5, frp, daynight``) so FIRMS tooling reads it; columns a UAV camera does not measure
  (brightness temperatures, FRP, scan/track footprint, day/night) are left empty rather than
  invented, and firesight's own columns follow.
"""

from __future__ import annotations

import csv
import io
import math
from datetime import UTC, datetime
from typing import Any
from xml.sax.saxutils import escape

from .geo import GeoRef

__all__ = ["geojson", "cap_alert", "firms_csv", "lonlat", "FIRMS_COLUMNS", "CAP_NS"]

CAP_NS = "urn:oasis:names:tc:emergency:cap:1.2"
FIRMS_COLUMNS = ["latitude", "longitude", "bright_ti4", "scan", "track", "acq_date", "acq_time",
                 "satellite", "instrument", "confidence", "version", "bright_ti5", "frp",
                 "daynight"]
EXTRA_COLUMNS = ["alarm_id", "kind", "uav_state", "status", "status_by", "position_sigma_m",
                 "local_east_m", "local_north_m"]


def lonlat(alarm: dict[str, Any], georef: GeoRef | None) -> tuple[float, float] | None:
    """The alarm's ``(lon, lat)`` in degrees, or ``None`` when it cannot be placed on Earth."""
    pos = alarm.get("position")
    if pos is None:
        return None
    if alarm.get("geo"):
        return float(pos[0]), float(pos[1])
    if georef is None:
        return None
    return georef.to_lonlat(float(pos[0]), float(pos[1]))


def _utc(t: float) -> datetime:
    # mission times (small t) are not dates: they show as 1970, which is honest about it
    return datetime.fromtimestamp(max(0.0, float(t)), UTC)


def geojson(alarms: list[dict[str, Any]], georef: GeoRef | None = None) -> dict[str, Any]:
    """RFC 7946 FeatureCollection of ``alarms`` (store dicts)."""
    feats = []
    for a in alarms:
        ll = lonlat(a, georef)
        props = {
            "alarm_id": a["alarm_id"], "uav_id": a["uav_id"], "kind": a["kind"],
            "uav_state": a["uav_state"], "status": a["status"], "status_by": a.get("status_by"),
            "time": _utc(a["t"]).isoformat(), "t": a["t"], "track_id": a.get("track_id"),
            "position_sigma_m": a.get("position_sigma"), "message": a.get("message", ""),
        }
        if not a.get("geo") and a.get("position") is not None:
            props["local_position_m"] = a["position"]
        geom = None if ll is None else {
            "type": "Point", "coordinates": [round(ll[0], 7), round(ll[1], 7)]}
        feats.append({"type": "Feature", "id": a["alarm_id"], "geometry": geom,
                      "properties": props})
    return {"type": "FeatureCollection", "features": feats}


def _cap_time(t: float) -> str:
    return _utc(t).strftime("%Y-%m-%dT%H:%M:%S+00:00")


def cap_alert(alarm: dict[str, Any], georef: GeoRef | None = None,
              sender: str = "firesight-gcs", now: float | None = None) -> str:
    """CAP 1.2 XML of one confirmed fire (store dict from ``get_alarm``)."""
    import time as _time

    sent = _time.time() if now is None else now
    ll = lonlat(alarm, georef)
    sigma = alarm.get("position_sigma")
    radius_km = max(0.01, 3.0 * float(sigma) / 1000.0) if sigma else 0.05
    kind = "Forest fire" if alarm["kind"] == "fire" else "Smoke (possible forest fire)"
    where = (f"{ll[1]:.6f}, {ll[0]:.6f}" if ll else
             ("local " + ", ".join(f"{v:.1f} m" for v in alarm["position"])
              if alarm.get("position") else "position unknown"))
    desc = (f"{kind} detected by UAV {alarm['uav_id']} (track {alarm.get('track_id')}) at "
            f"{where}; position uncertainty {sigma if sigma is not None else 'unknown'} m (1σ). "
            f"Confirmed by operator {alarm.get('status_by') or 'unknown'}. "
            f"{alarm.get('message', '')}").strip()
    e = escape
    area = f"      <areaDesc>{e(where)}</areaDesc>\n"
    if ll:
        area += f"      <circle>{ll[1]:.6f},{ll[0]:.6f} {radius_km:.3f}</circle>\n"
    ident = f"{sender}-{alarm['alarm_id']}"
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<alert xmlns="{CAP_NS}">\n'
        f"  <identifier>{e(ident)}</identifier>\n"
        f"  <sender>{e(sender)}</sender>\n"
        f"  <sent>{_cap_time(sent)}</sent>\n"
        "  <status>Actual</status>\n"
        "  <msgType>Alert</msgType>\n"
        "  <scope>Public</scope>\n"
        "  <info>\n"
        "    <language>en-US</language>\n"
        "    <category>Fire</category>\n"
        f"    <event>{e(kind)}</event>\n"
        "    <responseType>Monitor</responseType>\n"
        "    <urgency>Immediate</urgency>\n"
        "    <severity>Severe</severity>\n"
        "    <certainty>Observed</certainty>\n"
        f"    <onset>{_cap_time(alarm['t'])}</onset>\n"
        f"    <senderName>{e(sender)}</senderName>\n"
        f"    <headline>{e(kind)} confirmed, UAV {e(alarm['uav_id'])}</headline>\n"
        f"    <description>{e(desc)}</description>\n"
        "    <parameter>\n      <valueName>firesight:alarm_id</valueName>\n"
        f"      <value>{e(alarm['alarm_id'])}</value>\n    </parameter>\n"
        "    <area>\n" + area + "    </area>\n"
        "  </info>\n"
        "</alert>\n")


def incident_as_alarm(inc: dict[str, Any]) -> dict[str, Any]:
    """An incident in the shape :func:`cap_alert` and :func:`geojson` read (its best position,
    first time, its vehicles, its alarm count)."""
    return {
        "alarm_id": inc["incident_id"], "uav_id": ", ".join(inc["uav_ids"]), "track_id": None,
        "kind": inc["kind"], "uav_state": "incident", "status": inc["status"],
        "status_by": inc.get("status_by"), "t": inc["first_t"], "position": inc["position"],
        "geo": inc["geo"], "position_sigma": inc["position_sigma"],
        "message": f"Incident of {inc['n_alarms']} alarm{'s' if inc['n_alarms'] != 1 else ''}.",
    }


def firms_csv(alarms: list[dict[str, Any]], georef: GeoRef | None = None) -> str:
    """CSV with FIRMS-style columns, one row per alarm that can be placed on Earth or locally."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(FIRMS_COLUMNS + EXTRA_COLUMNS)
    for a in alarms:
        ll = lonlat(a, georef)
        dt = _utc(a["t"])
        conf = {"confirmed": "h", "dismissed": "l"}.get(a["status"],
                                                       "n" if a["uav_state"] == "confirmed"
                                                       else "l")
        local = a.get("position") if not a.get("geo") else None
        sigma = a.get("position_sigma")
        w.writerow([
            "" if ll is None else f"{ll[1]:.6f}", "" if ll is None else f"{ll[0]:.6f}",
            "", "", "", dt.strftime("%Y-%m-%d"), dt.strftime("%H%M"), a["uav_id"],
            "UAV-camera", conf, "firesight", "", "", "",
            a["alarm_id"], a["kind"], a["uav_state"], a["status"], a.get("status_by") or "",
            "" if sigma is None or not math.isfinite(sigma) else f"{sigma:.2f}",
            "" if local is None else f"{local[0]:.2f}", "" if local is None else f"{local[1]:.2f}",
        ])
    return buf.getvalue()
