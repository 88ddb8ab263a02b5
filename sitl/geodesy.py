"""The simulator's local geodesy: its NED frame about home, and WGS84."""

from __future__ import annotations

import math
from dataclasses import dataclass

EARTH_RADIUS_M = 6_378_137.0  # WGS84's equatorial radius


@dataclass(frozen=True)
class Home:
    """The NED origin: home on the ground, WGS84 degrees and metres above mean sea level."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    def to_global(self, ned_m) -> tuple[float, float, float]:
        """NED metres -> (lat, lon, alt AMSL); a local tangent plane, millimetre-true
        over the few hundred metres a survey flies."""
        n, e, d = ned_m
        lat = self.lat_deg + math.degrees(n / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(
            e / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg)))
        )
        return lat, lon, self.alt_amsl_m - d

    def to_ned(
        self, lat_deg: float, lon_deg: float, alt_amsl_m: float
    ) -> tuple[float, float, float]:
        n = math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        e = (
            math.radians(lon_deg - self.lon_deg)
            * EARTH_RADIUS_M
            * math.cos(math.radians(self.lat_deg))
        )
        return n, e, self.alt_amsl_m - alt_amsl_m
