"""The parameter protocol as PX4 answers it, over a table of the PX4 parameters that
clients use (names, types and defaults from PX4's parameter reference).

Handlers take a decoded request and return the PARAM_VALUE messages to send; the
autopilot reads the values it flies by from the same table.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav

INT32 = mav.MAV_PARAM_TYPE_INT32
REAL32 = mav.MAV_PARAM_TYPE_REAL32

# name: (type, default)
PX4_DEFAULTS: dict[str, tuple[int, float]] = {
    "MIS_TAKEOFF_ALT": (REAL32, 2.5),  # m
    "MIS_DIST_1WP": (REAL32, 900.0),  # m
    "RTL_RETURN_ALT": (REAL32, 60.0),  # m above home
    "RTL_DESCEND_ALT": (REAL32, 30.0),
    "RTL_LAND_DELAY": (REAL32, 0.0),
    "MPC_XY_VEL_MAX": (REAL32, 12.0),  # m/s
    "MPC_XY_CRUISE": (REAL32, 5.0),
    "MPC_Z_VEL_MAX_UP": (REAL32, 3.0),
    "MPC_Z_VEL_MAX_DN": (REAL32, 1.5),
    "MPC_ACC_HOR": (REAL32, 3.0),
    "MPC_YAWRAUTO_MAX": (REAL32, 45.0),  # deg/s
    "MPC_LAND_SPEED": (REAL32, 0.7),
    "NAV_ACC_RAD": (REAL32, 2.0),  # m, waypoint acceptance
    "COM_DL_LOSS_T": (INT32, 10),  # s without a data link before the failsafe
    "NAV_DLL_ACT": (INT32, 2),  # 2: return
    "COM_LOW_BAT_ACT": (INT32, 3),  # 3: return at low, land at critical
    "BAT_LOW_THR": (REAL32, 0.15),
    "BAT_CRIT_THR": (REAL32, 0.07),
    "COM_DISARM_LAND": (REAL32, 2.0),  # s on the ground before auto-disarm
    "COM_RC_IN_MODE": (INT32, 1),
    "GF_MAX_HOR_DIST": (REAL32, 0.0),
    "GF_MAX_VER_DIST": (REAL32, 0.0),
    "SYS_AUTOSTART": (INT32, 10016),
    "MAV_SYS_ID": (INT32, 1),
}


# ArduCopter's names for what the vehicle flies by: name -> (PX4 name or None, scale
# from the PX4 value, type, default when not mapped). ArduPilot keeps centimetres.
ARDUCOPTER: dict[str, tuple[str | None, float, int, float]] = {
    "RTL_ALT": ("RTL_RETURN_ALT", 100.0, INT32, 0.0),  # cm
    "WPNAV_SPEED": ("MPC_XY_CRUISE", 100.0, REAL32, 0.0),  # cm/s
    "WPNAV_RADIUS": ("NAV_ACC_RAD", 100.0, REAL32, 0.0),  # cm
    "WPNAV_SPEED_UP": ("MPC_Z_VEL_MAX_UP", 100.0, REAL32, 0.0),
    "WPNAV_SPEED_DN": ("MPC_Z_VEL_MAX_DN", 100.0, REAL32, 0.0),
    "LAND_SPEED": ("MPC_LAND_SPEED", 100.0, INT32, 0.0),  # cm/s
    "FS_GCS_TIMEOUT": ("COM_DL_LOSS_T", 1.0, REAL32, 0.0),  # s
    "FS_GCS_ENABLE": (None, 1.0, INT32, 1.0),  # 1: RTL
    "PILOT_TKOFF_ALT": (None, 1.0, REAL32, 0.0),  # cm; 0: the takeoff command's own
    "BATT_CAPACITY": (None, 1.0, INT32, 5200.0),  # mAh
    "SYSID_THISMAV": (None, 1.0, INT32, 1.0),
}


def _to_float(value: float, ptype: int, cast: bool = False) -> float:
    """PARAM_VALUE carries an INT32 bit-for-bit in its float field, as PX4 does;
    ArduPilot casts it to a float (``cast``)."""
    if ptype == INT32 and not cast:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def _from_float(value: float, ptype: int, cast: bool = False) -> float:
    if ptype == INT32 and not cast:
        return float(struct.unpack("<i", struct.pack("<f", value))[0])
    return float(round(value)) if ptype == INT32 else float(value)


@dataclass
class Parameters:
    """The vehicle's parameters. ``values`` are by PX4's names, which the autopilot
    flies by; a ground station sees ``exposed`` names: PX4's own, or ArduCopter's
    mapped onto them (``Parameters.ardupilot()``)."""

    values: dict[str, float]
    types: dict[str, int]
    exposed: dict[str, tuple[str | None, float, int]] | None = None
    extra: dict[str, float] | None = None  # ArduPilot names with no PX4 twin
    cast: bool = False  # INT32 encoding: C cast (ArduPilot) or bytewise (PX4)

    @classmethod
    def px4(cls, **overrides: float) -> Parameters:
        values = {k: float(v) for k, (_, v) in PX4_DEFAULTS.items()}
        values.update({k: float(v) for k, v in overrides.items()})
        return cls(values, {k: t for k, (t, _) in PX4_DEFAULTS.items()})

    @classmethod
    def ardupilot(cls) -> Parameters:
        p = cls.px4(RTL_RETURN_ALT=15.0, COM_DL_LOSS_T=5.0)  # ArduCopter's defaults
        p.exposed = {k: (src, scale, t) for k, (src, scale, t, _) in ARDUCOPTER.items()}
        p.extra = {k: d for k, (src, _, _, d) in ARDUCOPTER.items() if src is None}
        p.cast = True
        return p

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def _names(self) -> list[str]:
        return list(self.exposed) if self.exposed is not None else list(self.values)

    def _get(self, name: str) -> tuple[float, int]:
        if self.exposed is None:
            return self.values[name], self.types[name]
        src, scale, t = self.exposed[name]
        return (self.extra[name] if src is None else self.values[src] * scale), t

    def _message(self, name: str) -> mav.MAVLink_param_value_message:
        names = self._names()
        value, t = self._get(name)
        return mav.MAVLink_param_value_message(
            name.encode(),
            _to_float(value, t, self.cast),
            t,
            len(names),
            names.index(name),
        )

    def request_list(self) -> list[mav.MAVLink_param_value_message]:
        return [self._message(n) for n in self._names()]

    def request_read(
        self, param_id: str, param_index: int
    ) -> list[mav.MAVLink_param_value_message]:
        names = self._names()
        if param_index >= 0:
            return (
                [self._message(names[param_index])] if param_index < len(names) else []
            )
        return [self._message(param_id)] if param_id in names else []

    def set(
        self, param_id: str, value: float, ptype: int
    ) -> list[mav.MAVLink_param_value_message]:
        """The autopilot answers a set with the (new) value; an unknown name gets
        no answer."""
        if param_id not in self._names():
            return []
        if self.exposed is None:
            t = ptype if ptype else self.types[param_id]
            self.values[param_id] = _from_float(value, t)
            return [self._message(param_id)]
        src, scale, t = self.exposed[param_id]
        v = _from_float(value, ptype or t, self.cast)
        if src is None:
            self.extra[param_id] = v
        else:
            self.values[src] = v / scale
        return [self._message(param_id)]

    def set_by_name(self, name: str, value: float) -> bool:
        """At boot (--param): by an exposed name or by PX4's."""
        if name in self.values:
            self.values[name] = float(value)
            return True
        if self.exposed is not None and name in self.exposed:
            self.set(name, value, 0)
            return True
        return False
