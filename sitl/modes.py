"""Flight modes as the two autopilots encode them in HEARTBEAT.custom_mode: PX4's
main and sub modes (px4_custom_mode.h) and ArduCopter's mode numbers."""

from __future__ import annotations

from enum import Enum

# PX4's main and AUTO sub modes (px4_custom_mode.h)
_MAIN = {
    "MANUAL": 1,
    "ALTCTL": 2,
    "POSCTL": 3,
    "AUTO": 4,
    "ACRO": 5,
    "OFFBOARD": 6,
    "STABILIZED": 7,
    "GUIDED": 6,  # ArduPilot only; PX4's nearest is OFFBOARD
}
_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}
_POSCTL_SUB = {"ORBIT": 1}  # PX4 flies DO_ORBIT as a POSCTL sub mode
_SUBS = {"AUTO": _AUTO_SUB, "POSCTL": _POSCTL_SUB}


class FlightMode(Enum):
    """The modes the simulated PX4 flies in, as (main mode, AUTO sub mode)."""

    MANUAL = ("MANUAL", None)
    POSCTL = ("POSCTL", None)
    ORBIT = ("POSCTL", "ORBIT")
    OFFBOARD = ("OFFBOARD", None)
    READY = ("AUTO", "READY")
    TAKEOFF = ("AUTO", "TAKEOFF")
    HOLD = ("AUTO", "LOITER")
    MISSION = ("AUTO", "MISSION")
    RETURN = ("AUTO", "RTL")
    LAND = ("AUTO", "LAND")
    GUIDED = ("GUIDED", None)  # ArduPilot's: fly to targets the ground gives

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT.custom_mode: main mode in byte 2, sub mode in byte 3."""
        main, sub = self.value
        return (_MAIN[main] << 16) | ((_SUBS[main][sub] if sub else 0) << 24)

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> FlightMode:
        main = (custom_mode >> 16) & 0xFF
        sub = (custom_mode >> 24) & 0xFF
        for m in cls:
            if m.custom_mode == (main << 16) | (sub << 24):
                return m
        for m in cls:  # a sub mode we do not fly: the main mode's own
            if m.custom_mode == main << 16:
                return m
        raise ValueError(f"no PX4 flight mode with custom_mode {custom_mode:#x}")


# ArduCopter's flight modes (custom_mode numbers) for the ones this vehicle flies
ARDUCOPTER_MODES = {
    FlightMode.MANUAL: 0,  # STABILIZE
    FlightMode.MISSION: 3,  # AUTO
    FlightMode.GUIDED: 4,
    FlightMode.TAKEOFF: 4,  # ArduCopter takes off in GUIDED
    FlightMode.HOLD: 5,  # LOITER
    FlightMode.READY: 5,
    FlightMode.RETURN: 6,  # RTL
    FlightMode.LAND: 9,
    FlightMode.POSCTL: 16,  # POSHOLD
    FlightMode.ORBIT: 5,  # (never: ArduCopter has no DO_ORBIT)
    FlightMode.OFFBOARD: 4,
}
_FROM_ARDUCOPTER = {
    0: FlightMode.MANUAL,
    3: FlightMode.MISSION,
    4: FlightMode.GUIDED,
    5: FlightMode.HOLD,
    6: FlightMode.RETURN,
    9: FlightMode.LAND,
    16: FlightMode.POSCTL,
}


def arducopter_mode(custom_mode: int) -> FlightMode | None:
    return _FROM_ARDUCOPTER.get(int(custom_mode))
