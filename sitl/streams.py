"""Telemetry streams: which message goes out how often, in vehicle time, with
SET_MESSAGE_INTERVAL honoured (-1 stops a stream, 0 restores its default, a
positive interval in microseconds sets it) as PX4 does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mav

# PX4's defaults on a UDP link to a ground station, seconds between messages
DEFAULT_INTERVALS_S: dict[int, float] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 0.5,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.2,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.1,
    mav.MAVLINK_MSG_ID_ATTITUDE: 0.05,
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.1,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 0.2,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    mav.MAVLINK_MSG_ID_VFR_HUD: 0.25,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 2.0,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
}


@dataclass
class Streams:
    intervals_s: dict[int, float] = field(
        default_factory=lambda: dict(DEFAULT_INTERVALS_S)
    )
    _next_s: dict[int, float] = field(default_factory=dict)

    def set_interval(self, message_id: int, interval_us: float) -> None:
        if not math.isfinite(interval_us):
            interval_us = 0.0
        if interval_us < 0:
            self.intervals_s.pop(message_id, None)
        elif interval_us == 0:
            if message_id in DEFAULT_INTERVALS_S:
                self.intervals_s[message_id] = DEFAULT_INTERVALS_S[message_id]
            else:
                self.intervals_s.pop(message_id, None)
        else:
            self.intervals_s[message_id] = interval_us / 1e6
        self._next_s.pop(message_id, None)

    def interval_us(self, message_id: int) -> int:
        """For MESSAGE_INTERVAL: -1 when the stream is off."""
        s = self.intervals_s.get(message_id)
        return -1 if s is None else int(round(s * 1e6))

    def due(self, t_s: float) -> list[int]:
        out = []
        for mid, iv in self.intervals_s.items():
            nxt = self._next_s.get(mid, t_s)
            if t_s + 1e-9 >= nxt:
                out.append(mid)
                nxt += iv
                self._next_s[mid] = nxt if nxt > t_s else t_s + iv
        return out
