"""A MAVSDK 4 ground station for the flight tests (the native binding,
``mavsdk.asyncio``), and a recorder of what the vehicle reports."""

from __future__ import annotations

import asyncio
import json
import math
import time
from dataclasses import dataclass, field

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.mission_raw import MissionItem

EARTH_R = 6_378_137.0
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_MISSION = 2


def offset(lat, lon, north_m, east_m):
    """WGS84 point north_m / east_m from (lat, lon), on the local tangent plane."""
    return (
        lat + math.degrees(north_m / EARTH_R),
        lon + math.degrees(east_m / (EARTH_R * math.cos(math.radians(lat)))),
    )


def ne_of(lat, lon, lat0, lon0):
    return (
        math.radians(lat - lat0) * EARTH_R,
        math.radians(lon - lon0) * EARTH_R * math.cos(math.radians(lat0)),
    )


def bearing(lat, lon, lat_to, lon_to):
    n, e = ne_of(lat_to, lon_to, lat, lon)
    return math.degrees(math.atan2(e, n)) % 360.0


def angle_diff(a, b):
    return abs((a - b + 180.0) % 360.0 - 180.0)


def item(seq, command, lat=0.0, lon=0.0, alt=0.0, p=(0.0, 0.0, 0.0, math.nan)):
    frame = (
        MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if lat or lon or alt else MAV_FRAME_MISSION
    )
    return MissionItem(
        seq,
        frame,
        command,
        1 if seq == 0 else 0,
        1,
        *p,
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        float(alt),
        0,
    )


@dataclass
class Sample:
    wall_s: float
    time_boot_ms: int
    lat: float
    lon: float
    rel_alt_m: float
    heading_deg: float | None
    mode: str | None
    armed: bool | None


@dataclass
class Recorder:
    samples: list[Sample] = field(default_factory=list)
    modes: list[str] = field(default_factory=list)
    heading: float | None = None
    mode: str | None = None
    armed: bool | None = None
    texts: list[str] = field(default_factory=list)
    reached: list[int] = field(default_factory=list)


class Ground:
    """One MAVSDK instance connected to one simulated vehicle."""

    def __init__(self, mavsdk: Mavsdk, system):
        self.mavsdk, self.system = mavsdk, system
        self.action = ActionAsync(system)
        self.telemetry = TelemetryAsync(system)
        self.param = ParamAsync(system)
        self.mission = MissionRawAsync(system)
        self.direct = MavlinkDirectAsync(system)
        self.rec = Recorder()
        self._tasks: list[asyncio.Task] = []

    @classmethod
    async def connect(cls, url: str, timeout_s: float = 20.0) -> Ground:
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        m = Mavsdk(cfg)
        await m.add_any_connection(url)
        system = await m.first_autopilot(timeout_s=timeout_s)
        if system is None:
            m.destroy()
            raise TimeoutError(f"no autopilot on {url}")
        return cls(m, system)

    async def __aenter__(self):
        return self

    async def __aexit__(self, *exc):
        for t in self._tasks:
            t.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self.mavsdk.destroy()

    # --- recording ---------------------------------------------------------------

    def record(self) -> Recorder:
        self._tasks += [
            asyncio.create_task(self._positions()),
            asyncio.create_task(self._headings()),
            asyncio.create_task(self._modes()),
            asyncio.create_task(self._armed()),
            asyncio.create_task(self._texts()),
        ]
        return self.rec

    async def _positions(self):
        """GLOBAL_POSITION_INT as sent: position and heading of one instant."""
        async for m in self.direct.subscribe_message("GLOBAL_POSITION_INT"):
            f = json.loads(m.fields_json)
            r = self.rec
            hdg = None if f["hdg"] == 65535 else f["hdg"] / 100.0
            r.samples.append(
                Sample(
                    time.monotonic(),
                    f["time_boot_ms"],
                    f["lat"] / 1e7,
                    f["lon"] / 1e7,
                    f["relative_alt"] / 1000.0,
                    hdg,
                    r.mode,
                    r.armed,
                )
            )

    async def _headings(self):
        async for h in self.telemetry.subscribe_heading():
            self.rec.heading = h.heading_deg

    async def _modes(self):
        async for m in self.telemetry.subscribe_flight_mode():
            self.rec.mode = m.name
            if not self.rec.modes or self.rec.modes[-1] != m.name:
                self.rec.modes.append(m.name)

    async def _armed(self):
        async for a in self.telemetry.subscribe_armed():
            self.rec.armed = a

    async def _texts(self):
        async for s in self.telemetry.subscribe_status_text():
            self.rec.texts.append(s.text)

    # --- waiting -------------------------------------------------------------------

    async def until(self, predicate, timeout_s: float, what: str = "condition"):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            if predicate():
                return
            await asyncio.sleep(0.02)
        raise AssertionError(
            f"timed out after {timeout_s} s waiting for {what}; "
            f"modes {self.rec.modes}, texts {self.rec.texts[-8:]}"
        )

    async def ready(self, timeout_s: float = 20.0):
        async def wait():
            async for h in self.telemetry.subscribe_health():
                if h.is_armable and h.is_home_position_ok and h.is_global_position_ok:
                    return h

        return await asyncio.wait_for(wait(), timeout_s)

    async def home(self):
        return await self.telemetry.home()

    def landed(self) -> bool:
        return (
            self.rec.armed is False
            and bool(self.rec.samples)
            and (self.rec.samples[-1].rel_alt_m < 0.3)
        )
