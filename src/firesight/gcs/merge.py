"""Which incident an alarm belongs to: the merge rules, a pure function (no database).

An *incident* is one fire as the operator sees it: the unit that is confirmed, dismissed or
closed, and that notifications are about. Alarms join an open incident when

1. **space and time** — both have a position and they are within
   ``max(radius_m, n_sigma · √(σ_alarm² + σ_incident²))`` metres of each other and the alarm's
   time is within ``window_s`` of the incident's last alarm; or
2. **source and track family** — the alarm comes from the same *source* (the UAV's detection run:
   the alarm id without its ``-T<track>`` suffix, e.g. ``uav-1-3f9a2c1d``) and kind, within
   ``window_s`` of the incident's last alarm, and is not positively far away (when both have a
   position, rule 1's distance applies). Track fragments of one fire (the tracker losing and
   re-acquiring it) are one incident, with or without positions.

Among several matching incidents the nearest (then the most recent) wins. Distances: WGS84
positions by the local equirectangular approximation (:mod:`.geo`); local metres only against
local metres (a mix is "unknown distance", which rule 1 never matches).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from .geo import EARTH_RADIUS_M

__all__ = ["MergeRules", "AlarmFacts", "IncidentFacts", "assign_incident", "distance_m",
           "source_of"]


@dataclass(frozen=True)
class MergeRules:
    """Thresholds of the merge rules (see the module docstring)."""

    radius_m: float = 150.0
    n_sigma: float = 3.0
    window_s: float = 900.0


@dataclass(frozen=True)
class AlarmFacts:
    """What the rules need of an alarm."""

    kind: str
    t: float
    source: str
    position: tuple[float, float] | None = None
    sigma: float | None = None
    geo: bool = False


@dataclass(frozen=True)
class IncidentFacts:
    """What the rules need of an open incident."""

    incident_id: str
    kind: str
    last_t: float
    sources: frozenset[str]
    position: tuple[float, float] | None = None
    sigma: float | None = None
    geo: bool = False


def source_of(alarm_id: str, uav_id: str) -> str:
    """The detection run an alarm id comes from: ``<uav>-<run>-T<track>`` → ``<uav>-<run>``
    (MAVLink ``mav-<sys>-<comp>-T<track>`` → ``mav-<sys>-<comp>``); other ids: the UAV."""
    head, sep, tail = alarm_id.rpartition("-T")
    if sep and tail.lstrip("-").isdigit() and head:
        return head
    return uav_id


def distance_m(a: tuple[float, float], a_geo: bool, b: tuple[float, float],
               b_geo: bool) -> float | None:
    """Metres between two positions of the same frame (``None`` for a lon/lat–local mix)."""
    if a_geo != b_geo:
        return None
    if not a_geo:
        return math.hypot(a[0] - b[0], a[1] - b[1])
    lat = math.radians((a[1] + b[1]) / 2)
    dx = math.radians(a[0] - b[0]) * math.cos(lat) * EARTH_RADIUS_M
    dy = math.radians(a[1] - b[1]) * EARTH_RADIUS_M
    return math.hypot(dx, dy)


def _reach(rules: MergeRules, s1: float | None, s2: float | None) -> float:
    return max(rules.radius_m, rules.n_sigma * math.hypot(s1 or 0.0, s2 or 0.0))


def assign_incident(alarm: AlarmFacts, incidents: Sequence[IncidentFacts],
                    rules: MergeRules = MergeRules()) -> str | None:
    """The id of the open incident ``alarm`` joins, or ``None`` when it opens a new one."""
    best: tuple[float, float, str] | None = None
    for inc in incidents:
        if inc.kind != alarm.kind or abs(alarm.t - inc.last_t) > rules.window_s:
            continue
        d = None
        if alarm.position is not None and inc.position is not None:
            d = distance_m(alarm.position, alarm.geo, inc.position, inc.geo)
        near = d is not None and d <= _reach(rules, alarm.sigma, inc.sigma)
        family = alarm.source in inc.sources and (d is None or near)
        if not (near or family):
            continue
        key = (d if d is not None else math.inf, -inc.last_t, inc.incident_id)
        if best is None or key < best:
            best = key
    return None if best is None else best[2]
