"""COMMAND_LONG / COMMAND_INT as PX4 judges them: which result to acknowledge, and
what the autopilot is asked to do. Pure: the autopilot loop carries the action out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mav

from sitl.modes import FlightMode

FORCE_DISARM = 21196  # PX4's magic param2 for disarming in the air


@dataclass(frozen=True)
class VehicleStatus:
    """What the judgement needs of the vehicle, read-only."""

    armed: bool
    on_ground: bool
    healthy: bool  # every pre-arm check passes
    gps_fix: bool
    mode: FlightMode
    mission_items: int


@dataclass(frozen=True)
class Action:
    """What the autopilot is asked to do; params in the command's own units."""

    kind: str
    params: dict = field(default_factory=dict)


A = mav.MAV_RESULT_ACCEPTED
DENIED = mav.MAV_RESULT_DENIED
TEMP = mav.MAV_RESULT_TEMPORARILY_REJECTED
UNSUPPORTED = mav.MAV_RESULT_UNSUPPORTED


def as_int(x: float, default: int = 0) -> int:
    """A command param as an integer; MAVSDK sends NaN for "not used"."""
    return default if x is None or not math.isfinite(x) else int(x)


def _mode_from(p2: float, p3: float) -> FlightMode | None:
    """DO_SET_MODE's param2 (PX4 main mode) and param3 (sub mode) as a flight mode."""
    main, sub = as_int(p2), as_int(p3)
    try:
        return FlightMode.from_custom_mode((main << 16) | (sub << 24))
    except ValueError:
        return None


def judge(
    command: int, p: tuple, status: VehicleStatus, refused: frozenset[int] = frozenset()
):
    """(MAV_RESULT, Action or None) for a command with params p[0..6] (p1..p7)."""
    if command in refused:  # the `reject:COMMAND` fault
        return DENIED, None
    airborne = status.armed and not status.on_ground
    if command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
        if p[0] >= 0.5:
            if status.armed:
                return A, None
            if not (status.healthy and status.gps_fix and status.on_ground):
                return DENIED, None  # pre-arm checks fail
            return A, Action("arm")
        if airborne and as_int(p[1]) != FORCE_DISARM:
            return DENIED, None
        return A, Action("disarm")
    if command == mav.MAV_CMD_NAV_TAKEOFF:
        if not status.armed:
            return TEMP, None
        alt = None if math.isnan(p[6]) else p[6]
        return A, Action("takeoff", {"alt_amsl_m": alt})
    if command in (mav.MAV_CMD_NAV_LAND, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH):
        if not status.armed:
            return DENIED, None
        return A, Action("land" if command == mav.MAV_CMD_NAV_LAND else "return")
    if command == mav.MAV_CMD_MISSION_START:
        if status.mission_items == 0:
            return DENIED, None
        return A, Action(
            "set_mode", {"mode": FlightMode.MISSION, "first": as_int(p[0], -1)}
        )
    if command == mav.MAV_CMD_DO_SET_MODE:
        mode = _mode_from(p[1], p[2])
        if mode is None:
            return UNSUPPORTED, None
        if mode is FlightMode.MISSION and status.mission_items == 0:
            return DENIED, None
        return A, Action("set_mode", {"mode": mode})
    if command == mav.MAV_CMD_DO_SET_ROI_LOCATION:
        return A, Action("roi", {"lat_deg": p[4], "lon_deg": p[5], "alt_amsl_m": p[6]})
    if command == mav.MAV_CMD_DO_SET_ROI_NONE:
        return A, Action("roi_none")
    if command == mav.MAV_CMD_DO_ORBIT:
        if not airborne:
            return DENIED, None
        return A, Action(
            "orbit",
            {
                "radius_m": p[0],
                "velocity_ms": p[1],
                "yaw_behavior": p[2],
                "lat_deg": p[4],
                "lon_deg": p[5],
                "alt_amsl_m": p[6],
            },
        )
    if command == mav.MAV_CMD_DO_REPOSITION:
        if not airborne:
            return DENIED, None
        return A, Action(
            "reposition",
            {
                "speed_ms": p[0],
                "yaw_deg": p[3],
                "lat_deg": p[4],
                "lon_deg": p[5],
                "alt_amsl_m": p[6],
            },
        )
    if command == mav.MAV_CMD_DO_CHANGE_SPEED:
        return A, Action("speed", {"speed_ms": p[1]})
    if command == mav.MAV_CMD_REQUEST_MESSAGE:
        return A, Action("request_message", {"message_id": as_int(p[0], -1)})
    if command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
        return A, Action(
            "message_interval", {"message_id": as_int(p[0], -1), "interval_us": p[1]}
        )
    return UNSUPPORTED, None  # video capture included: this vehicle has no camera yet


def command_params(m) -> tuple:
    """p1..p7 of a COMMAND_LONG, or of a COMMAND_INT with its x, y in degrees."""
    if m.get_type() == "COMMAND_INT":
        return (m.param1, m.param2, m.param3, m.param4, m.x / 1e7, m.y / 1e7, m.z)
    return (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
