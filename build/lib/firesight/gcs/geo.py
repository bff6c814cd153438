"""Local metric coordinates (east, north in metres) ↔ WGS84 lon/lat around an origin.

A local tangent plane with the spherical-Earth equirectangular approximation: accurate to a few
centimetres over the few kilometres a UAV mission covers, which is far below the position
uncertainty of a detected fire.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError

__all__ = ["GeoRef", "EARTH_RADIUS_M", "parse_georef"]

EARTH_RADIUS_M = 6_371_008.8
"""Mean Earth radius (IUGG) in metres."""


@dataclass(frozen=True)
class GeoRef:
    """The WGS84 position ``(lat0, lon0)`` in degrees of the local frame's origin."""

    lat0: float
    lon0: float

    def __post_init__(self) -> None:
        if not (-90.0 < self.lat0 < 90.0) or not (-180.0 <= self.lon0 <= 180.0):
            raise InputError("geo reference", f"invalid origin {self.lat0}, {self.lon0}")

    def to_lonlat(self, east: float, north: float) -> tuple[float, float]:
        """Local ``(east, north)`` metres → ``(lon, lat)`` degrees."""
        lat = self.lat0 + math.degrees(north / EARTH_RADIUS_M)
        lon = self.lon0 + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(self.lat0))))
        return lon, lat

    def to_local(self, lon: float, lat: float) -> tuple[float, float]:
        """``(lon, lat)`` degrees → local ``(east, north)`` metres."""
        north = math.radians(lat - self.lat0) * EARTH_RADIUS_M
        east = math.radians(lon - self.lon0) * EARTH_RADIUS_M * math.cos(math.radians(self.lat0))
        return east, north


def parse_georef(text: str | None) -> GeoRef | None:
    """``"LAT,LON"`` → :class:`GeoRef` (``None`` for ``None``/empty)."""
    if not text:
        return None
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError("geo reference", f"expected LAT,LON, got {text!r}") from None
    return GeoRef(lat, lon)
