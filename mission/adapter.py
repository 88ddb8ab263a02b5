"""The one place that talks to the vehicle: MAVSDK 4 (the native binding). One room:
STYLE.md's single MAVSDK adapter, so every call to the vehicle is found here.

Connects (udpin/udpout/tcpout/serial), tells PX4 from ArduPilot, asks for the
telemetry it needs (ArduPilot sends nothing until asked), keeps the latest of
everything in ``Telemetry`` and hands every position sample (GLOBAL_POSITION_INT as
sent, with the vehicle's own time stamp) to a callback. Commands come back as
``VehicleRefused`` with the vehicle's answer.
"""

from __future__ import annotations

import asyncio
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.mission_raw import MissionItem

from mission.qgc_plan import Item

SCHEMES = ("udpin://", "udpout://", "tcpout://", "tcpin://", "serial://")
FENCE_CIRCLE_INCLUSION = 5003
RALLY_POINT = 5100


class ConnectError(Exception):
    """No vehicle where the user said; a user error (exit 2)."""


class VehicleRefused(Exception):
    """The vehicle said no (a command denied, an upload failed)."""


def check_url(url: str) -> str:
    if not url.startswith(SCHEMES):
        raise ConnectError(
            f"--connect {url!r}: expected udpin://HOST:PORT, udpout://HOST:PORT, "
            "tcpout://HOST:PORT or serial:///dev/ttyX:BAUD"
        )
    return url


@dataclass
class Telemetry:
    """The latest the vehicle said; ``wall_s`` of its last message."""

    wall_s: float = 0.0
    time_boot_ms: int = 0
    lat: float = math.nan
    lon: float = math.nan
    alt_amsl: float = math.nan
    alt_rel: float = math.nan
    vn: float = 0.0
    ve: float = 0.0
    vd: float = 0.0
    heading: float = math.nan
    roll: float = math.nan
    pitch: float = math.nan
    yaw: float = math.nan
    battery_pct: float = math.nan
    mode: str = ""
    armed: bool = False
    in_air: bool = False
    landed_state: str = ""
    gps_fix: int = 0
    global_ok: bool = False
    home_ok: bool = False
    armable: bool = False
    home: tuple[float, float, float] | None = None
    utc_offset_ms: float | None = None  # unix ms minus time_boot_ms (SYSTEM_TIME)
    mission_current: int = -1
    # vehicle time (ms since boot) at which the camera's current recording began:
    # its CAMERA_CAPTURE_STATUS time stamp less the recording time it reports
    camera_start_ms: int | None = None
    mission_total: int = 0
    texts: list[str] = field(default_factory=list)
    # each text's severity as MAVSDK orders it (0 DEBUG ... 3 WARNING ... 7 EMERGENCY)
    text_levels: list[int] = field(default_factory=list)


class Vehicle:
    def __init__(self, mavsdk: Mavsdk, system, url: str, sysid: int):
        self.mavsdk, self.system, self.url = mavsdk, system, url
        self.sysid = sysid  # ours, as the vehicle sees our heartbeats
        self.action = ActionAsync(system)
        self.telemetry = TelemetryAsync(system)
        self.param = ParamAsync(system)
        self.mission = MissionRawAsync(system)
        self.direct = MavlinkDirectAsync(system)
        self.t = Telemetry()
        self.autopilot = "unknown"
        self._tasks: list[asyncio.Task] = []

    @classmethod
    async def connect(cls, url: str, timeout_s: float = 30.0) -> Vehicle:
        check_url(url)
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        sysid = int(cfg.system_id)  # MAVSDK's ground station: 245
        m = Mavsdk(cfg)
        try:
            await m.add_any_connection(url)
        except Exception as e:
            m.destroy()
            raise ConnectError(f"--connect {url}: {e}") from None
        system = await m.first_autopilot(timeout_s=timeout_s)
        if system is None:
            m.destroy()
            raise ConnectError(
                f"--connect {url}: no vehicle answered within {timeout_s:g} s"
            )
        v = cls(m, system, url, sysid)
        v.autopilot = (await system.autopilot_type()).name.lower()
        if "ardupilot" in v.autopilot:
            v.autopilot = "ardupilot"
        elif "px4" in v.autopilot:
            v.autopilot = "px4"
        return v

    async def close(self) -> None:
        for t in self._tasks:
            t.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self.mavsdk.destroy()

    async def camera_information(self, wait_s: float = 2.0):
        """The first camera's CAMERA_INFORMATION (MAVSDK's camera plugin), or None
        when the vehicle has no camera component."""
        from mavsdk.asyncio.plugins.camera import CameraAsync

        t0 = time.monotonic()
        while not await self.system.has_camera():
            if time.monotonic() - t0 > wait_s:
                return None
            await asyncio.sleep(0.1)
        cam = CameraAsync(self.system)

        async def first():
            async for lst in cam.subscribe_camera_list():
                if lst.cameras:
                    return lst.cameras[0]

        try:
            return await asyncio.wait_for(first(), wait_s + 3.0)
        except asyncio.TimeoutError:
            return None

    # --- telemetry -----------------------------------------------------------------

    async def request_telemetry(self, position_hz: float = 10.0) -> None:
        """Ask for the streams the log and the checks need; an autopilot that does
        not take a rate keeps its own (PX4 streams by default)."""
        tel = self.telemetry
        for call, hz in (
            (tel.set_rate_position, position_hz),
            (tel.set_rate_attitude_euler, position_hz),
            (tel.set_rate_battery, 1.0),
            (tel.set_rate_gps_info, 1.0),
            (tel.set_rate_in_air, 2.0),
            (tel.set_rate_landed_state, 2.0),
            (tel.set_rate_health, 1.0),  # also EKF_STATUS_REPORT, which ArduPilot needs
            (tel.set_rate_home, 0.5),  # ArduPilot does not stream HOME_POSITION
            (tel.set_rate_unix_epoch_time, 1.0),
        ):
            try:
                await asyncio.wait_for(call(hz), 3.0)
            except Exception:
                pass

    def start_streams(self, on_sample: Callable[[Telemetry], None]) -> None:
        subs = [
            self._positions(on_sample),
            self._attitude(),
            self._battery(),
            self._mode(),
            self._armed(),
            self._in_air(),
            self._landed(),
            self._health(),
            self._gps(),
            self._home(),
            self._texts(),
            self._progress(),
            self._system_time(),
            self._camera_status(),
        ]
        self._tasks += [asyncio.create_task(c) for c in subs]

    async def _positions(self, on_sample):
        async for m in self.direct.subscribe_message("GLOBAL_POSITION_INT"):
            f = json.loads(m.fields_json)
            t = self.t
            t.wall_s = time.monotonic()
            t.time_boot_ms = int(f["time_boot_ms"])
            t.lat, t.lon = f["lat"] / 1e7, f["lon"] / 1e7
            t.alt_amsl, t.alt_rel = f["alt"] / 1000.0, f["relative_alt"] / 1000.0
            t.vn, t.ve, t.vd = f["vx"] / 100.0, f["vy"] / 100.0, f["vz"] / 100.0
            t.heading = math.nan if f["hdg"] == 65535 else f["hdg"] / 100.0
            on_sample(t)

    async def _attitude(self):
        async for m in self.direct.subscribe_message("ATTITUDE"):
            f = json.loads(m.fields_json)
            self.t.roll, self.t.pitch = (
                math.degrees(f["roll"]),
                math.degrees(f["pitch"]),
            )
            self.t.yaw = math.degrees(f["yaw"]) % 360.0

    async def _camera_status(self):
        async for m in self.direct.subscribe_message("CAMERA_CAPTURE_STATUS"):
            f = json.loads(m.fields_json)
            rec = int(f.get("recording_time_ms", 0))
            if f.get("video_status") == 1 and rec > 0:
                start = int(f["time_boot_ms"]) - rec
                # the camera's clock is the vehicle's when they agree within a few
                # seconds; otherwise the start is reckoned from the last sample
                if (
                    self.t.time_boot_ms
                    and abs(int(f["time_boot_ms"]) - self.t.time_boot_ms) > 5000
                ):
                    start = self.t.time_boot_ms - rec
                self.t.camera_start_ms = start

    async def _system_time(self):
        async for m in self.direct.subscribe_message("SYSTEM_TIME"):
            f = json.loads(m.fields_json)
            if f["time_unix_usec"] > 0:
                self.t.utc_offset_ms = f["time_unix_usec"] / 1000.0 - f["time_boot_ms"]

    async def _battery(self):
        async for b in self.telemetry.subscribe_battery():
            self.t.battery_pct = b.remaining_percent

    async def _mode(self):
        async for m in self.telemetry.subscribe_flight_mode():
            self.t.mode = m.name

    async def _armed(self):
        async for a in self.telemetry.subscribe_armed():
            self.t.armed = a

    async def _in_air(self):
        async for a in self.telemetry.subscribe_in_air():
            self.t.in_air = a

    async def _landed(self):
        async for s in self.telemetry.subscribe_landed_state():
            self.t.landed_state = s.name

    async def _health(self):
        async for h in self.telemetry.subscribe_health():
            self.t.global_ok, self.t.home_ok = (
                h.is_global_position_ok,
                h.is_home_position_ok,
            )
            self.t.armable = h.is_armable

    async def _gps(self):
        async for g in self.telemetry.subscribe_gps_info():
            self.t.gps_fix = g.fix_type.value

    async def _home(self):
        async for h in self.telemetry.subscribe_home():
            self.t.home = (h.latitude_deg, h.longitude_deg, h.absolute_altitude_m)

    async def _texts(self):
        async for s in self.telemetry.subscribe_status_text():
            self.t.text_levels.append(int(s.type.value))
            self.t.texts.append(s.text)

    async def _progress(self):
        async for p in self.mission.subscribe_mission_progress():
            self.t.mission_current, self.t.mission_total = p.current, p.total

    # --- commands --------------------------------------------------------------------

    async def _do(self, what: str, coro, timeout_s: float = 10.0):
        try:
            return await asyncio.wait_for(coro, timeout_s)
        except asyncio.TimeoutError:
            raise VehicleRefused(f"{what}: no answer within {timeout_s:g} s") from None
        except Exception as e:  # ActionError, MissionRawError, ParamError
            result = getattr(e, "result", None)
            why = getattr(result, "name", None) or str(e)
            raise VehicleRefused(f"{what} refused by the vehicle: {why}") from None

    async def upload(
        self,
        items: list[Item],
        fence_radius_m: float | None = None,
        centre=None,
        rally=None,
    ) -> dict[str, str]:
        """Upload the mission (a refusal raises), then the geofence and the rally
        point, which a vehicle may lack; returns what the vehicle said of each
        ("accepted" or its refusal) for the log."""
        raw = [_raw(k, it, 0) for k, it in enumerate(items)]
        await self._do("mission upload", self.mission.upload_mission(raw), 60.0)
        said = {"mission": "accepted"}
        extras = []
        if fence_radius_m is not None and centre is not None:
            fence = Item(
                FENCE_CIRCLE_INCLUSION, 5, (fence_radius_m, 0, 0, 0), *centre, 0.0
            )
            extras.append(("geofence", self.mission.upload_geofence, _raw(0, fence, 1)))
        if rally is not None:
            pt = Item(RALLY_POINT, 3, (0, 0, 0, 0), *rally)
            extras.append(("rally", self.mission.upload_rally_points, _raw(0, pt, 2)))
        for what, call, item in extras:
            try:
                await self._do(f"{what} upload", call([item]))
                said[what] = "accepted"
            except VehicleRefused as e:
                # a vehicle without geofence or rally support still flies the plan
                said[what] = str(e)
        return said

    async def _read_param(self, name: str) -> tuple[str, float] | None:
        """("int" or "float", value) as the vehicle reports the parameter; None
        when it has no such parameter (MAVSDK answers WRONG_TYPE for the getter of
        the other type)."""
        for kind, call in (
            ("float", self.param.get_param_float),
            ("int", self.param.get_param_int),
        ):
            try:
                return kind, float(await asyncio.wait_for(call(name), 5.0))
            except Exception:
                continue
        return None

    async def get_param(self, name: str) -> float | None:
        """A parameter's value whichever its type; None when there is none."""
        read = await self._read_param(name)
        return None if read is None else read[1]

    async def set_param(self, name: str, value: float) -> bool:
        """Set a parameter in the type the vehicle reports for it (ArduPilot keeps
        RTL_ALT as an INT32, PX4 RTL_RETURN_ALT as a REAL32); False when the vehicle
        has no such parameter or refuses the value."""
        read = await self._read_param(name)
        if read is None:
            return False
        call, v = (
            (self.param.set_param_int, int(round(value)))
            if read[0] == "int"
            else (self.param.set_param_float, float(value))
        )
        try:
            await asyncio.wait_for(call(name, v), 5.0)
            return True
        except Exception:
            return False

    async def arm(self):
        await self._do("arm", self.action.arm())

    async def takeoff(self, alt_m: float):
        await self._do("takeoff altitude", self.action.set_takeoff_altitude(alt_m))
        await self._do("takeoff", self.action.takeoff())

    async def start_mission(self):
        await self._do("mission start", self.mission.start_mission())

    async def return_to_launch(self):
        await self._do("return", self.action.return_to_launch())

    async def land(self):
        await self._do("land", self.action.land())

    async def disarm(self):
        await self._do("disarm", self.action.disarm())


def _raw(seq: int, it: Item, mission_type: int) -> MissionItem:
    p = [float(x) for x in it.params]
    frame = it.frame
    is_global = frame in (0, 3, 5, 6)
    frame = {0: 5, 3: 6}.get(frame, frame)  # the _INT frames mission_raw carries
    x = int(round(it.lat_deg * 1e7)) if is_global else 0
    y = int(round(it.lon_deg * 1e7)) if is_global else 0
    return MissionItem(
        seq,
        frame,
        it.command,
        1 if seq == 0 else 0,
        1,
        *p,
        x,
        y,
        float(it.alt_m),
        mission_type,
    )
