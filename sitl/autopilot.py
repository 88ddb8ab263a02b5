"""The simulated PX4: messages in, messages out, one physics step at a time.

``Autopilot.handle(message)`` answers what a ground station sends (parameters,
missions, commands, message intervals, time sync); ``Autopilot.step()`` advances
vehicle time by ``dt``: sensors, estimate, failsafes, navigator, airframe, landing
and auto-disarm, and the telemetry streams that are due. No sockets and no wall
clock here (the runner owns both); the same seed and the same messages give the
same flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import common as mav

from sitl import protocol as pr
from sitl import telemetry
from sitl.commands import A, VehicleStatus
from sitl.faults import Faults
from sitl.geodesy import Home
from sitl.handlers import GroundMessages
from sitl.missions import MissionStore, ardupilot_item_check
from sitl.modes import FlightMode
from sitl.navigator import Event, Navigator
from sitl.params import Parameters
from sitl.physics import MulticopterLimits, Setpoint, VehicleState, power_w, step
from sitl.sensors import GPS_FIX_3D, Gps, Wind
from sitl.streams import Streams

POS_LOSS_DELAY_S = 1.0  # PX4's COM_POS_FS_DELAY
PREFLIGHT_DISARM_S = 10.0  # PX4's COM_DISARM_PRFLT
WALL_GUARD_S = 2.5  # a real-time client heartbeats at 1 Hz of wall time
MISSION_RETRY_S, MISSION_RETRIES = 0.5, 5  # wall seconds, as the client lives


@dataclass(frozen=True)
class VehicleConfig:
    home: Home = Home(38.9412, -92.3190, 240.0)
    seed: int = 0
    dt_s: float = 0.02
    wind_ms: float = 0.0
    wind_from_deg: float = 0.0
    gust_ms: float = 0.0
    gps_warmup_s: float = 5.0  # vehicle seconds before the first 3-D fix
    autopilot: str = "px4"  # or "ardupilot": ArduCopter's ways (see README)
    gps_sigma_m: float = 0.6
    faults: Faults = Faults()
    limits: MulticopterLimits = MulticopterLimits()


@dataclass
class _Timers:
    """Vehicle-time marks the failsafes and the land detector keep."""

    fix_lost_s: float | None = None
    landed_s: float | None = None
    armed_s: float | None = None
    flown: bool = False
    dl_failsafe: bool = False
    bat_state: int = 0  # 0 ok, 1 low acted on, 2 critical acted on
    bat_fault_done: set = field(default_factory=set)
    calibration_until_s: float | None = None


class Autopilot(GroundMessages):
    """The vehicle's brain; the message handlers come from ``GroundMessages``."""

    def __init__(self, cfg: VehicleConfig = VehicleConfig()):
        self.cfg = cfg
        self.ardupilot = cfg.autopilot == "ardupilot"
        self.params = Parameters.ardupilot() if self.ardupilot else Parameters.px4()
        self.state = VehicleState()
        self.wind = Wind.from_speed(
            cfg.wind_ms, cfg.wind_from_deg, cfg.gust_ms, cfg.seed
        )
        self._base_gust = cfg.gust_ms
        self.gps = Gps(sigma_m=cfg.gps_sigma_m, seed=cfg.seed)
        self.store = MissionStore(
            fail_uploads=cfg.faults.upload_fails,
            item_check=ardupilot_item_check if self.ardupilot else None,
        )
        self.nav = Navigator(self.params, self.store, cfg.home)
        self.streams = Streams()
        if self.ardupilot:  # silent but for its heartbeat until a client asks
            self.streams = Streams({mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0})
            self.nav.after_takeoff_mode = FlightMode.GUIDED
            self.nav.home_item, self.nav.auto_liftoff = True, False
        self.t = _Timers()
        self.offset_ne_m = (0.0, 0.0)  # estimate minus truth, horizontal
        self.fix = False
        self.home_set = False
        self.wind_ned = (0.0, 0.0, 0.0)
        self.gcs: tuple[int, int] | None = None
        self.last_gcs_s: float | None = None
        self.last_gcs_wall: float | None = None
        self.first_armed_s: float | None = None  # for faults timed from arming
        # what attached components (the camera's gimbal) let the autopilot say and do,
        # as PX4 acts as the gimbal manager of a MAVLink gimbal
        self.extra_messages: dict = {}
        self.extra_commands: dict = {}
        self.camera_events: list[Event] = []  # for the camera component
        self._mission_wait: tuple[float, int] | None = None  # (wall, retries)
        self.limits = self._limits_from_params()

    # --- what the vehicle believes -----------------------------------------------

    @property
    def time_s(self) -> float:
        return self.state.time_s

    @property
    def estimate(self) -> VehicleState:
        n, e, d = self.state.position_ned_m
        return replace(
            self.state,
            position_ned_m=(n + self.offset_ne_m[0], e + self.offset_ne_m[1], d),
        )

    @property
    def battery_remaining(self) -> float:
        return self.state.battery_remaining(self.limits)

    def healthy_bits(self) -> int:
        bits = pr.SENSORS
        if not self.fix:
            bits &= ~mav.MAV_SYS_STATUS_SENSOR_GPS
        if self.prearm_failure() is not None:
            bits &= ~mav.MAV_SYS_STATUS_PREARM_CHECK
        return bits

    def prearm_failure(self) -> str | None:
        if not self.fix or not self.home_set:
            return "Arming denied: no global position (GPS)"
        if self.battery_remaining < self.params["BAT_LOW_THR"]:
            return "Arming denied: battery low"
        if self.t.calibration_until_s is not None:
            return "Arming denied: calibration in progress"
        return None

    def status(self) -> VehicleStatus:
        return VehicleStatus(
            armed=self.state.armed,
            on_ground=self.state.on_ground,
            healthy=self.prearm_failure() is None,
            gps_fix=self.fix,
            mode=self.nav.mode,
            mission_items=len(self.store.mission),
        )

    def _limits_from_params(self) -> MulticopterLimits:
        p = self.params
        return replace(
            self.cfg.limits,
            max_speed_h_ms=p["MPC_XY_VEL_MAX"],
            max_climb_ms=p["MPC_Z_VEL_MAX_UP"],
            max_descent_ms=p["MPC_Z_VEL_MAX_DN"],
            max_yaw_rate_dps=max(p["MPC_YAWRAUTO_MAX"], 1.0),
        )

    # --- one step of vehicle time -------------------------------------------------

    def step(self, wall_s: float | None = None) -> list:
        """Advance by dt; returns the messages to send."""
        dt, t = self.cfg.dt_s, self.state.time_s
        out: list = []
        self._weather(t, dt)
        self._sensors(t, dt, out)
        self._failsafes(t, wall_s, out)
        sp = Setpoint()
        if self.state.armed:
            est_sp, events = self.nav.update(
                self.estimate, t, position_valid=self.fix or not self.t.flown
            )
            sp = self._to_truth(est_sp)
            for ev in events:
                out += self._event(ev)
        was_airborne = not self.state.on_ground
        self.state = step(self.state, sp, self.wind_ned, dt, self.limits)
        out += self._land_detector(was_airborne)
        out += self._calibration()
        out += self._mission_retry(wall_s)
        for mid in self.streams.due(self.state.time_s):
            m = self.encode(mid)
            if m is not None:
                out.append(m)
        return out

    def _to_truth(self, sp: Setpoint) -> Setpoint:
        if sp.position_ned_m is None:
            return sp
        n, e, d = sp.position_ned_m
        return replace(
            sp, position_ned_m=(n - self.offset_ne_m[0], e - self.offset_ne_m[1], d)
        )

    def _weather(self, t: float, dt: float) -> None:
        gust = self.cfg.faults.active("gust", t, self.first_armed_s)
        self.wind.gust_ms = gust.value if gust else self._base_gust
        self.wind_ned = self.wind.step(dt)

    def _sensors(self, t: float, dt: float, out: list) -> None:
        self.gps.lost = (
            t < self.cfg.gps_warmup_s
            or self.cfg.faults.active("gps-loss", t, self.first_armed_s) is not None
        )
        reading = self.gps.step(self.state.position_ned_m, dt)
        self.gps_reading = reading
        fix = reading.fix_type >= GPS_FIX_3D
        if fix:
            n, e, _ = self.state.position_ned_m
            self.offset_ne_m = (
                reading.position_ned_m[0] - n,
                reading.position_ned_m[1] - e,
            )
            self.t.fix_lost_s = None
        elif self.fix:
            self.t.fix_lost_s = t
            out.append(pr.statustext(mav.MAV_SEVERITY_WARNING, "GPS fix lost"))
        self.fix = fix
        if fix and not self.home_set:
            self.home_set = True
            self.nav.on_arm(self.estimate)  # home where the vehicle stands
            if not self.ardupilot:
                out.append(self.encode(mav.MAVLINK_MSG_ID_HOME_POSITION))
        for kind in ("battery-low", "battery-critical", "battery"):
            f = self.cfg.faults.active(kind, t, self.first_armed_s)
            if kind in self.t.bat_fault_done or f is None:
                continue
            self.t.bat_fault_done.add(kind)
            if kind == "battery":
                left = f.value / 100.0
            else:
                thr = "BAT_LOW_THR" if kind == "battery-low" else "BAT_CRIT_THR"
                left = self.params[thr] - 0.01
            used = (1.0 - left) * self.limits.battery_wh
            self.state = replace(
                self.state, energy_used_wh=max(self.state.energy_used_wh, used)
            )

    # --- failsafes, as PX4 acts ------------------------------------------------------

    def _failsafes(self, t: float, wall_s: float | None, out: list) -> None:
        s = self.state
        if not s.armed or s.on_ground:
            return
        if (
            self.t.fix_lost_s is not None
            and t - self.t.fix_lost_s >= POS_LOSS_DELAY_S
            and self.nav.mode is not FlightMode.LAND
        ):
            out += self._failsafe(
                FlightMode.LAND, "Failsafe: no global position, landing"
            )
        rem = self.battery_remaining
        if rem < self.params["BAT_CRIT_THR"] and self.t.bat_state < 2:
            self.t.bat_state = 2
            out += self._failsafe(FlightMode.LAND, "Critical battery level! Landing")
        elif rem < self.params["BAT_LOW_THR"] and self.t.bat_state < 1:
            self.t.bat_state = 1
            if int(self.params["COM_LOW_BAT_ACT"]) in (2, 3):
                out += self._failsafe(FlightMode.RETURN, "Low battery level! Returning")
            else:
                out.append(
                    pr.statustext(mav.MAV_SEVERITY_WARNING, "Low battery level!")
                )
        self._datalink(t, wall_s, out)

    def _datalink(self, t: float, wall_s: float | None, out: list) -> None:
        if self.last_gcs_s is None or self.t.dl_failsafe:
            return
        quiet_s = t - self.last_gcs_s
        wall_quiet = (
            wall_s - self.last_gcs_wall
            if wall_s is not None and self.last_gcs_wall is not None
            else math.inf
        )
        if quiet_s < self.params["COM_DL_LOSS_T"] or wall_quiet < WALL_GUARD_S:
            return
        self.t.dl_failsafe = True
        act = int(self.params["NAV_DLL_ACT"])
        mode = {1: FlightMode.HOLD, 2: FlightMode.RETURN, 3: FlightMode.LAND}.get(act)
        if mode is None:
            out.append(pr.statustext(mav.MAV_SEVERITY_CRITICAL, "No connection to GCS"))
        elif self.nav.mode not in (FlightMode.LAND, mode):
            out += self._failsafe(mode, "Failsafe: no connection to GCS, " + mode.name)

    def _failsafe(self, mode: FlightMode, text: str) -> list:
        self.nav.set_mode(mode, self.estimate)
        return [pr.statustext(mav.MAV_SEVERITY_CRITICAL, text)]

    def _land_detector(self, was_airborne: bool) -> list:
        s, t = self.state, self.state.time_s
        if not s.armed:
            return []
        if not s.on_ground:
            self.t.flown, self.t.landed_s = True, None
            return []
        out = []
        if was_airborne:
            self.t.landed_s = t
            out.append(pr.statustext(mav.MAV_SEVERITY_INFO, "Landing detected"))
        if self.t.flown and self.t.landed_s is not None:
            if t - self.t.landed_s >= self.params["COM_DISARM_LAND"]:
                out += self._disarm("Disarmed by landing")
        elif self.t.armed_s is not None and t - self.t.armed_s >= PREFLIGHT_DISARM_S:
            out += self._disarm("Disarmed by auto preflight disarming")
        return out

    def _disarm(self, text: str) -> list:
        self.state = replace(self.state, armed=False)
        self.t.armed_s, self.t.landed_s, self.t.flown = None, None, False
        if self.nav.mode in (FlightMode.LAND, FlightMode.RETURN, FlightMode.TAKEOFF):
            self.nav.set_mode(FlightMode.HOLD, self.estimate)
        if self.store.state == mav.MISSION_STATE_ACTIVE and self.nav.mode is not (
            FlightMode.MISSION
        ):
            self.store.state = mav.MISSION_STATE_PAUSED
        return [pr.statustext(mav.MAV_SEVERITY_INFO, text), self.encode(0)]

    def _arm(self) -> list:
        est = self.estimate
        self.state = replace(self.state, armed=True)
        self.t.armed_s, self.t.flown, self.t.landed_s = self.state.time_s, False, None
        if self.first_armed_s is None:
            self.first_armed_s = self.state.time_s
        self.t.dl_failsafe, self.t.bat_state = False, 0
        self.nav.on_arm(est)
        if self.ardupilot:  # ArduPilot says so, and sends home only when asked
            return [
                pr.statustext(mav.MAV_SEVERITY_INFO, "Arming motors"),
                self.encode(0),
            ]
        return [
            pr.statustext(mav.MAV_SEVERITY_INFO, "Armed by external command"),
            self.encode(mav.MAVLINK_MSG_ID_HOME_POSITION),
            self.encode(0),
        ]

    def _calibration(self) -> list:
        until = self.t.calibration_until_s
        if until is None or self.state.time_s < until:
            return []
        self.t.calibration_until_s = None
        return [self._ack(mav.MAV_CMD_PREFLIGHT_CALIBRATION, A, progress=100)]

    def _event(self, ev: Event) -> list:
        if ev.kind == "reached":
            return [mav.MAVLink_mission_item_reached_message(ev.seq)]
        if ev.kind == "current":
            return [self.store.current_message()]
        if ev.kind == "text":
            return [pr.statustext(ev.severity, ev.text)]
        if ev.kind == "camera":
            self.camera_events.append(ev)
        return [self.encode(0)] if ev.kind == "mode" else []

    # --- telemetry ---------------------------------------------------------------

    def encode(self, message_id: int):
        """The message with this id as the vehicle would send it now, or None."""
        return telemetry.encode(self, message_id)

    def power_w(self) -> float:
        if not self.state.armed:
            return 0.0
        return power_w(self.state.velocity_ned_ms, self.wind_ned, self.limits)

    def current_a(self) -> float:
        v = pr.cell_voltage(self.battery_remaining) * pr.CELLS
        return self.power_w() / v + 0.3  # avionics

    # --- messages from the ground ----------------------------------------------------

    def _ack(self, command: int, result: int, progress: int = 0):
        tgt = self.gcs or (0, 0)
        return mav.MAVLink_command_ack_message(command, result, progress, 0, *tgt)

    def _mission_retry(self, wall_s: float | None) -> list:
        pending = self.store.pending()
        if pending is None or wall_s is None or self._mission_wait is None:
            return []
        since, tries = self._mission_wait
        if wall_s - since < MISSION_RETRY_S:
            return []
        if tries >= MISSION_RETRIES:
            self._mission_wait = None
            return [self.store.cancel_upload()]
        self._mission_wait = (wall_s, tries + 1)
        return [pending]
