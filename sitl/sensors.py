"""Sensors and weather: seeded, stepped with the simulation's dt (never the wall clock).

- Wind: a mean wind plus gusts, an Ornstein-Uhlenbeck process per axis.
- GPS: the true position plus a slow random walk (OU, metres), the fix it reports,
  and a loss that a fault switches on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

GPS_FIX_NONE, GPS_FIX_3D = 0, 3  # MAVLink GPS_FIX_TYPE values


@dataclass
class Wind:
    """Mean wind (NED m/s, the direction it blows towards) with gusts of ``gust_ms``
    standard deviation that decorrelate over ``gust_time_s``."""

    mean_ned_ms: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_ms: float = 0.0
    gust_time_s: float = 4.0
    seed: int = 0
    _gust: np.ndarray = field(
        default_factory=lambda: np.zeros(3), init=False, repr=False
    )
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self):
        self._rng = np.random.default_rng(self.seed)

    @classmethod
    def from_speed(
        cls, speed_ms: float, from_deg: float, gust_ms: float = 0.0, seed: int = 0
    ) -> Wind:
        """Wind as a forecast says it: speed and the direction it comes FROM."""
        to = math.radians(from_deg + 180.0)
        return cls(
            (speed_ms * math.cos(to), speed_ms * math.sin(to), 0.0), gust_ms, seed=seed
        )

    def step(self, dt: float) -> tuple[float, float, float]:
        if self.gust_ms > 0:
            a = math.exp(-dt / self.gust_time_s)
            self._gust = a * self._gust + self.gust_ms * math.sqrt(
                1 - a * a
            ) * self._rng.normal(size=3)
            self._gust[2] *= 0.3  # vertical gusts are weaker
        return tuple(float(x) for x in np.array(self.mean_ned_ms) + self._gust)


@dataclass(frozen=True)
class GpsReading:
    position_ned_m: tuple[float, float, float]  # as the receiver reports it
    fix_type: int
    satellites: int
    eph_m: float  # horizontal accuracy


@dataclass
class Gps:
    """A receiver whose error wanders slowly (``sigma_m`` over ``walk_time_s``)."""

    sigma_m: float = 0.6
    walk_time_s: float = 60.0
    seed: int = 0
    lost: bool = False
    _err: np.ndarray = field(
        default_factory=lambda: np.zeros(3), init=False, repr=False
    )
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self):
        self._rng = np.random.default_rng(self.seed + 7919)

    def step(self, true_ned_m, dt: float) -> GpsReading:
        a = math.exp(-dt / self.walk_time_s)
        self._err = a * self._err + self.sigma_m * math.sqrt(
            1 - a * a
        ) * self._rng.normal(size=3)
        if self.lost:
            return GpsReading(
                tuple(float(x) for x in true_ned_m), GPS_FIX_NONE, 0, 99.0
            )
        p = np.array(true_ned_m, dtype=float) + self._err * np.array([1.0, 1.0, 1.5])
        return GpsReading(tuple(float(x) for x in p), GPS_FIX_3D, 14, self.sigma_m)
