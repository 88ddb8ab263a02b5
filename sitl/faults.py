"""Faults to inject, as given on the command line (``--fault``, repeatable).

    gps-loss@T            the GPS receiver loses its fix at T s (for good)
    link-loss@T:D         the data link drops both ways from T for D s
    battery-low@T         the pack reads just under BAT_LOW_THR at T s
    battery-critical@T    ... just under BAT_CRIT_THR
    battery@T:PCT         the pack reads PCT % at T s (drains on from there)
    gust@T:D[:MS]         gusts of MS m/s (default 6) from T for D s
    reject:COMMAND        the vehicle denies COMMAND (MAV_CMD name, short name or id)
    mission-upload-fail   every mission upload is answered MAV_MISSION_ERROR

Times are vehicle (simulated) seconds since the simulator started, or, written
``arm+S``, seconds after the vehicle first armed (``gps-loss@arm+20``): a fault then
falls at the same point of a flight however long the ground station took to start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import common as mav

TIMED = ("gps-loss", "link-loss", "battery-low", "battery-critical", "battery", "gust")
NEEDS_DURATION = ("link-loss", "gust")

# short names a user may give to reject:, for the commands a survey sends
SHORT_NAMES = {
    "ARM": mav.MAV_CMD_COMPONENT_ARM_DISARM,
    "DISARM": mav.MAV_CMD_COMPONENT_ARM_DISARM,
    "TAKEOFF": mav.MAV_CMD_NAV_TAKEOFF,
    "LAND": mav.MAV_CMD_NAV_LAND,
    "RTL": mav.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    "RETURN": mav.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    "MISSION_START": mav.MAV_CMD_MISSION_START,
    "SET_MODE": mav.MAV_CMD_DO_SET_MODE,
    "ROI": mav.MAV_CMD_DO_SET_ROI_LOCATION,
    "ORBIT": mav.MAV_CMD_DO_ORBIT,
    "REPOSITION": mav.MAV_CMD_DO_REPOSITION,
    "VIDEO_START": mav.MAV_CMD_VIDEO_START_CAPTURE,
    "VIDEO_STOP": mav.MAV_CMD_VIDEO_STOP_CAPTURE,
}


class FaultError(ValueError):
    """A --fault value that does not parse; the message says which and why."""


@dataclass(frozen=True)
class Fault:
    kind: str
    at_s: float = 0.0
    duration_s: float = 0.0
    value: float = 0.0  # gust m/s; command id for reject
    arm: int | None = None  # reject:ARM / reject:DISARM: which way of ARM_DISARM
    after_arm: bool = False  # at_s counts from the first arming

    def active(self, t_s: float, armed_at_s: float | None = None) -> bool:
        if self.after_arm:
            if armed_at_s is None:
                return False
            t_s -= armed_at_s
        if self.kind in NEEDS_DURATION:
            return self.at_s <= t_s < self.at_s + self.duration_s
        return t_s >= self.at_s


def command_id(name: str) -> int:
    n = name.strip().upper()
    if n.isdigit():
        return int(n)
    if n in SHORT_NAMES:
        return SHORT_NAMES[n]
    full = n if n.startswith("MAV_CMD_") else "MAV_CMD_" + n
    if hasattr(mav, full):
        return int(getattr(mav, full))
    raise FaultError(f"reject:{name}: no such MAVLink command")


def _number(text: str, what: str, spec: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise FaultError(f"{spec}: {what} {text!r} is not a number") from None
    if v < 0:
        raise FaultError(f"{spec}: {what} must not be negative")
    return v


def parse_fault(spec: str) -> Fault:
    s = spec.strip()
    if s == "mission-upload-fail":
        return Fault("mission-upload-fail")
    if s.startswith("reject:"):
        name = s[len("reject:") :].strip().upper()
        arm = {"ARM": 1, "DISARM": 0}.get(name)
        return Fault("reject", value=command_id(name), arm=arm)
    kind, at, rest = s.partition("@")
    if kind not in TIMED or not at:
        raise FaultError(
            f"unknown fault {spec!r} (expected one of: gps-loss@T, link-loss@T:D, "
            "battery-low@T, battery-critical@T, battery@T:PCT, gust@T:D[:MS], "
            "reject:COMMAND, "
            "mission-upload-fail)"
        )
    parts = rest.split(":")
    after_arm = parts[0].startswith("arm+")
    t = _number(parts[0][4:] if after_arm else parts[0], "time", spec)
    f = _timed(kind, t, parts, spec)
    return replace(f, after_arm=after_arm)


def _timed(kind: str, t: float, parts: list[str], spec: str) -> Fault:
    if kind == "battery":
        if len(parts) != 2:
            raise FaultError(f"{spec}: battery needs a level, battery@T:PCT")
        pct = _number(parts[1], "level", spec)
        if pct > 100:
            raise FaultError(f"{spec}: level must be 0..100 %")
        return Fault(kind, t, value=pct)
    if kind in NEEDS_DURATION:
        if len(parts) < 2:
            raise FaultError(f"{spec}: {kind} needs a duration, {kind}@T:D")
        d = _number(parts[1], "duration", spec)
        gust = _number(parts[2], "gust speed", spec) if len(parts) > 2 else 6.0
        return Fault(kind, t, d, gust if kind == "gust" else 0.0)
    if len(parts) > 1:
        raise FaultError(f"{spec}: {kind} takes a time only, {kind}@T")
    return Fault(kind, t)


@dataclass(frozen=True)
class Faults:
    items: tuple[Fault, ...] = ()

    @classmethod
    def parse(cls, specs) -> Faults:
        return cls(tuple(parse_fault(s) for s in specs or ()))

    def active(
        self, kind: str, t_s: float, armed_at_s: float | None = None
    ) -> Fault | None:
        for f in self.items:
            if f.kind == kind and f.active(t_s, armed_at_s):
                return f
        return None

    def rejects(self, command: int, param1: float) -> bool:
        """Whether the `reject:` faults deny this command (with this param1)."""
        return any(
            f.kind == "reject"
            and int(f.value) == command
            and (f.arm is None or (math.isfinite(param1) and f.arm == round(param1)))
            for f in self.items
        )

    @property
    def upload_fails(self) -> bool:
        return any(f.kind == "mission-upload-fail" for f in self.items)
