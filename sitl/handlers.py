"""What the simulated PX4 does with each message a ground station sends: parameters,
missions, COMMAND_LONG / COMMAND_INT (judged in ``commands``, carried out here),
message intervals and requests, time sync. A mixin of ``Autopilot``.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

from sitl import protocol as pr
from sitl.commands import (
    DENIED,
    TEMP,
    UNSUPPORTED,
    A,
    Action,
    as_int,
    command_params,
    judge,
)
from sitl.modes import FlightMode, arducopter_mode
from sitl.navigator import Orbit
from sitl.protocol import COMPID, SYSID

RELATIVE_FRAMES = (
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
)
NO_MANUAL_INPUT = (FlightMode.MANUAL, FlightMode.POSCTL, FlightMode.ORBIT)
CALIBRATION_S = 2.0


def _addressed(m, sysid: int, compid: int) -> bool:
    ts = getattr(m, "target_system", 0)
    tc = getattr(m, "target_component", 0)
    return ts in (0, sysid) and tc in (0, compid)


class GroundMessages:
    """``handle(message, wall_s)`` returns the replies, in the order PX4 sends them."""

    def handle(self, m, wall_s: float | None = None) -> list:
        src = (m.get_srcSystem(), m.get_srcComponent())
        if src[0] == SYSID:
            return []  # our own components (the camera) talk among themselves
        out = []
        self.last_gcs_s, self.last_gcs_wall = self.time_s, wall_s
        if self.t.dl_failsafe:
            self.t.dl_failsafe = False
            out.append(pr.statustext(mav.MAV_SEVERITY_INFO, "Data link regained"))
        kind = m.get_type()
        if kind == "HEARTBEAT":
            if m.type == mav.MAV_TYPE_GCS:
                self.gcs = src
            return out
        if kind == "TIMESYNC":
            if m.tc1 == 0:
                out.append(mav.MAVLink_timesync_message(int(self.time_s * 1e9), m.ts1))
            return out
        if not _addressed(m, SYSID, COMPID):
            return out
        if kind == "REQUEST_DATA_STREAM":
            self._data_stream(m)
            return out
        if kind.startswith("PARAM_"):
            return out + self._param(m, kind)
        if kind.startswith("MISSION_"):
            return out + self._mission(m, kind, src, wall_s)
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return out + self._command(m, src)
        return out

    def _param(self, m, kind: str) -> list:
        if kind == "PARAM_REQUEST_LIST":
            return self.params.request_list()
        if kind == "PARAM_REQUEST_READ":
            return self.params.request_read(m.param_id, m.param_index)
        if kind == "PARAM_SET":
            replies = self.params.set(m.param_id, m.param_value, m.param_type)
            self._limits = self._limits_from_params()
            return replies
        return []

    def _mission(self, m, kind: str, src, wall_s) -> list:
        replies = self.store.handle(m, src)
        self._mission_wait = (
            (wall_s, 0)
            if self.store.pending() is not None and wall_s is not None
            else None
        )
        done = any(
            r.get_type() == "MISSION_ACK"
            and r.type == mav.MAV_MISSION_ACCEPTED
            and r.mission_type == mav.MAV_MISSION_TYPE_MISSION
            for r in replies
        )
        if done or kind == "MISSION_SET_CURRENT":
            self.nav.mission_changed()
            if kind == "MISSION_SET_CURRENT" and self.nav.mode is FlightMode.MISSION:
                self.store.state = mav.MISSION_STATE_ACTIVE
        if done and kind == "MISSION_CLEAR_ALL" and self.nav.mode is FlightMode.MISSION:
            self.nav.set_mode(FlightMode.HOLD, self.estimate)
        return replies

    # --- commands --------------------------------------------------------------------

    def _command(self, m, src) -> list:
        cmd = m.command
        p = list(command_params(m))
        if m.get_type() == "COMMAND_INT" and m.frame in RELATIVE_FRAMES:
            p[6] = p[6] + self.home_amsl_m()
        pre = self._special(cmd, p)
        if pre is not None:
            result, extra = pre
        else:
            result, action = judge(cmd, tuple(p), self.status())
            extra = []
            if result == A and action is not None:
                result, extra = self._apply(action)
            elif cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM and result == DENIED:
                why = (
                    self.prearm_failure() if p[0] >= 0.5 else "Disarming denied: in air"
                )
                extra = [
                    pr.statustext(mav.MAV_SEVERITY_CRITICAL, why or "Arming denied")
                ]
        ack = mav.MAVLink_command_ack_message(cmd, result, 0, 0, *src)
        return [ack, *extra]

    def home_amsl_m(self) -> float:
        return self.cfg.home.alt_amsl_m - self.nav.home_ned_m[2]

    def _special(self, cmd: int, p) -> tuple[int, list] | None:
        """Commands answered before (or instead of) the judgement."""
        if self.cfg.faults.rejects(cmd, p[0]):
            text = f"Command {cmd} denied (simulated fault)"
            return DENIED, [pr.statustext(mav.MAV_SEVERITY_WARNING, text)]
        if cmd in self.extra_commands:
            return self.extra_commands[cmd](p), []
        if self.ardupilot:
            answer = self._arducopter(cmd, p)
            if answer is not None:
                return answer
        if cmd == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return A, [self.encode(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)]
        if cmd in (mav.MAV_CMD_REQUEST_MESSAGE, mav.MAV_CMD_GET_HOME_POSITION):
            mid = (
                as_int(p[0], -1)
                if cmd == mav.MAV_CMD_REQUEST_MESSAGE
                else mav.MAVLINK_MSG_ID_HOME_POSITION
            )
            msg = self.encode(mid)
            if msg is None:
                return (
                    TEMP if mid == mav.MAVLINK_MSG_ID_HOME_POSITION else UNSUPPORTED
                ), []
            return A, [msg]
        if cmd == mav.MAV_CMD_GET_MESSAGE_INTERVAL:
            mid = as_int(p[0], -1)
            return A, [
                mav.MAVLink_message_interval_message(mid, self.streams.interval_us(mid))
            ]
        if cmd == mav.MAV_CMD_PREFLIGHT_CALIBRATION:
            if self.state.armed or self.t.calibration_until_s is not None:
                return TEMP, []
            self.t.calibration_until_s = self.time_s + CALIBRATION_S
            return mav.MAV_RESULT_IN_PROGRESS, []
        return None

    def _arducopter(self, cmd: int, p) -> tuple[int, list] | None:
        """Where ArduCopter answers differently from PX4."""
        est = self.estimate
        if cmd == mav.MAV_CMD_DO_SET_MODE:
            mode = arducopter_mode(as_int(p[1], -1))
            if mode is None:
                return UNSUPPORTED, []
            if mode is FlightMode.MISSION and not self.store.mission:
                return mav.MAV_RESULT_FAILED, []
            return self._set_mode(mode, None, est)
        if cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM and p[0] >= 0.5:
            if self.nav.mode is FlightMode.MISSION:
                text = "Arm: Mode not armable"
                return DENIED, [pr.statustext(mav.MAV_SEVERITY_CRITICAL, text)]
            return None
        if cmd == mav.MAV_CMD_NAV_TAKEOFF:  # GUIDED only; param7 above home
            if not self.state.armed or self.nav.mode is not FlightMode.GUIDED:
                return mav.MAV_RESULT_FAILED, []
            alt = p[6] if math.isfinite(p[6]) and p[6] > 0 else 2.5
            self.nav.takeoff(alt, est)
            return A, [self.encode(0)]
        if cmd == mav.MAV_CMD_MISSION_START:
            if not self.store.mission:
                return mav.MAV_RESULT_FAILED, []
            self.nav.liftoff_ok = True
            return self._set_mode(FlightMode.MISSION, None, est)
        if cmd == mav.MAV_CMD_DO_ORBIT:
            return UNSUPPORTED, []
        return None

    def _data_stream(self, m) -> None:
        """REQUEST_DATA_STREAM, the older way ArduPilot still honours."""
        groups = {
            mav.MAV_DATA_STREAM_EXTENDED_STATUS: (1, 24, 42, 147),
            mav.MAV_DATA_STREAM_POSITION: (33, 32),
            mav.MAV_DATA_STREAM_EXTRA1: (30,),
            mav.MAV_DATA_STREAM_EXTRA2: (74,),
            mav.MAV_DATA_STREAM_EXTRA3: (2, 193),
        }
        ids = (
            [i for g in groups.values() for i in g]
            if m.req_stream_id == 0
            else (groups.get(m.req_stream_id, ()))
        )
        rate = m.req_message_rate if m.start_stop else 0
        for mid in ids:
            self.streams.set_interval(mid, 1e6 / rate if rate > 0 else -1)

    def _apply(self, a: Action) -> tuple[int, list]:
        est = self.estimate
        k, q = a.kind, a.params
        if k == "arm":
            return A, self._arm()
        if k == "disarm":
            return A, self._disarm("Disarmed by external command")
        if k == "takeoff":
            alt = q.get("alt_amsl_m")
            rel = (
                alt - self.home_amsl_m()
                if alt is not None and not math.isnan(alt)
                else self.params["MIS_TAKEOFF_ALT"]
            )
            self.nav.takeoff(rel, est)
            return A, [self.encode(0)]
        if k in ("land", "return"):
            self.nav.set_mode(
                FlightMode.LAND if k == "land" else FlightMode.RETURN, est
            )
            return A, [self.encode(0)]
        if k == "set_mode":
            return self._set_mode(q["mode"], q.get("first"), est)
        if k in ("roi", "roi_none"):
            self.nav.roi_ned_m = None if k == "roi_none" else self._ned(q, est)
            return A, []
        if k == "orbit":
            return self._orbit(q, est)
        if k == "reposition":
            speed = q.get("speed_ms")
            self.nav.reposition(
                self._ned(q, est), speed if speed and speed > 0 else None
            )
            return A, [self.encode(0)]
        if k == "speed":
            v = q.get("speed_ms", -1)
            self.nav.speed_ms = v if v and v > 0 else None
            return A, []
        if k == "message_interval":
            self.streams.set_interval(q["message_id"], q["interval_us"])
            return A, []
        return UNSUPPORTED, []

    def _ned(self, q: dict, est) -> tuple[float, float, float]:
        """lat/lon/alt (AMSL) of a command as NED; NaN means "where the vehicle is"."""
        lat, lon, alt = q.get("lat_deg"), q.get("lon_deg"), q.get("alt_amsl_m")
        p = est.position_ned_m
        if lat is None or lon is None or math.isnan(lat) or math.isnan(lon):
            n, e = p[0], p[1]
        else:
            n, e, _ = self.cfg.home.to_ned(lat, lon, self.cfg.home.alt_amsl_m)
        d = p[2] if alt is None or math.isnan(alt) else self.cfg.home.alt_amsl_m - alt
        return n, e, d

    def _set_mode(self, mode: FlightMode, first, est) -> tuple[int, list]:
        if (
            mode in NO_MANUAL_INPUT
            and not (self.ardupilot and mode is FlightMode.POSCTL)
        ) or (mode is FlightMode.OFFBOARD):
            why = "no offboard setpoints" if mode is FlightMode.OFFBOARD else "no RC"
            text = f"Switching to {mode.name} is currently not possible: {why}"
            return TEMP, [pr.statustext(mav.MAV_SEVERITY_CRITICAL, text)]
        if first is not None and 0 <= first < len(self.store.mission):
            self.store.current_seq = first
        if mode is FlightMode.TAKEOFF:
            if not self.state.armed:
                return TEMP, []
            self.nav.takeoff(self.params["MIS_TAKEOFF_ALT"], est)
            return A, [self.encode(0)]
        events = self.nav.set_mode(mode, est)
        out = [self.encode(0)]
        for ev in events:
            out += self._event(ev)
        return A, out

    def _orbit(self, q: dict, est) -> tuple[int, list]:
        n, e, d = self._ned(q, est)
        radius = q.get("radius_m")
        if radius is None or math.isnan(radius) or radius <= 0:
            radius = 10.0  # PX4's default orbit radius
        if radius > 1000.0:
            return DENIED, []
        v = q.get("velocity_ms")
        if v is None or math.isnan(v) or v == 0:
            v = 1.0
        yb = q.get("yaw_behavior")
        yb = 0 if yb is None or math.isnan(yb) else int(yb)
        self.nav.start_orbit(Orbit((n, e), radius, v, yb, d, est.yaw_deg))
        return A, [self.encode(0)]
