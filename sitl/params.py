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


def _to_float(value: float, ptype: int) -> float:
    """PARAM_VALUE carries an INT32 bit-for-bit in its float field, as PX4 does."""
    if ptype == INT32:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def _from_float(value: float, ptype: int) -> float:
    if ptype == INT32:
        return float(struct.unpack("<i", struct.pack("<f", value))[0])
    return float(value)


@dataclass
class Parameters:
    """The vehicle's parameters; ``values`` by name, in PX4's order."""

    values: dict[str, float]
    types: dict[str, int]

    @classmethod
    def px4(cls, **overrides: float) -> Parameters:
        values = {k: float(v) for k, (_, v) in PX4_DEFAULTS.items()}
        values.update({k: float(v) for k, v in overrides.items()})
        return cls(values, {k: t for k, (t, _) in PX4_DEFAULTS.items()})

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def _message(self, name: str) -> mav.MAVLink_param_value_message:
        names = list(self.values)
        t = self.types[name]
        return mav.MAVLink_param_value_message(
            name.encode(),
            _to_float(self.values[name], t),
            t,
            len(names),
            names.index(name),
        )

    def request_list(self) -> list[mav.MAVLink_param_value_message]:
        return [self._message(n) for n in self.values]

    def request_read(
        self, param_id: str, param_index: int
    ) -> list[mav.MAVLink_param_value_message]:
        names = list(self.values)
        if param_index >= 0:
            return (
                [self._message(names[param_index])] if param_index < len(names) else []
            )
        return [self._message(param_id)] if param_id in self.values else []

    def set(
        self, param_id: str, value: float, ptype: int
    ) -> list[mav.MAVLink_param_value_message]:
        """PX4 answers a set with the (new) value; an unknown name gets no answer."""
        if param_id not in self.values:
            return []
        self.values[param_id] = _from_float(
            value, ptype if ptype else self.types[param_id]
        )
        return [self._message(param_id)]
