"""The MAVLink mission protocol, vehicle side: upload, download, clear and set
current, for mission, geofence and rally items, as PX4 answers them.

A pure state machine: ``handle(message, sender)`` returns the replies. Timeouts and
retries live in the runner, which re-sends ``pending()`` when the client goes quiet.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mav

TYPES = (
    mav.MAV_MISSION_TYPE_MISSION,
    mav.MAV_MISSION_TYPE_FENCE,
    mav.MAV_MISSION_TYPE_RALLY,
)
MAX_ITEMS = 500
# ArduPilot's AP_Mission::sanity_check_params: NaN may stand only in param 4 of these
# navigation commands (WAYPOINT, LAND, TAKEOFF, VTOL_TAKEOFF, VTOL_LAND); any other
# NaN, or an infinity anywhere, is refused with MAV_MISSION_INVALID_PARAMn
_NAN_PARAM4_OK = (16, 21, 22, 84, 85)
_INVALID_PARAM = (
    mav.MAV_MISSION_INVALID_PARAM1,
    mav.MAV_MISSION_INVALID_PARAM2,
    mav.MAV_MISSION_INVALID_PARAM3,
    mav.MAV_MISSION_INVALID_PARAM4,
)


def ardupilot_item_check(m) -> int:
    """MAV_MISSION_ACCEPTED, or the MAV_MISSION_INVALID_PARAMn ArduPilot answers
    for this MISSION_ITEM_INT (mission items only; fence and rally carry no NaN)."""
    for k in range(4):
        v = getattr(m, f"param{k + 1}")
        nan_ok = k == 3 and m.command in _NAN_PARAM4_OK
        if math.isinf(v) or (math.isnan(v) and not nan_ok):
            return _INVALID_PARAM[k]
    return mav.MAV_MISSION_ACCEPTED


@dataclass(frozen=True)
class Item:
    """One MISSION_ITEM_INT's content (lat/lon in degrees * 1e7, as on the wire)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int

    @classmethod
    def from_message(cls, m) -> Item:
        return cls(
            m.seq,
            m.frame,
            m.command,
            m.current,
            m.autocontinue,
            m.param1,
            m.param2,
            m.param3,
            m.param4,
            m.x,
            m.y,
            m.z,
            getattr(m, "mission_type", 0),
        )

    def to_message(
        self, target: tuple[int, int]
    ) -> mav.MAVLink_mission_item_int_message:
        return mav.MAVLink_mission_item_int_message(
            target[0],
            target[1],
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            self.mission_type,
        )


@dataclass
class _Upload:
    mission_type: int
    count: int
    sender: tuple[int, int]
    items: list[Item] = field(default_factory=list)


@dataclass
class MissionStore:
    """The plans on board, by mission type, and the transfer in progress."""

    plans: dict[int, list[Item]] = field(default_factory=lambda: {t: [] for t in TYPES})
    current_seq: int = 0
    fail_uploads: bool = False  # the `mission-upload-fail` fault
    # each received item's verdict (MAV_MISSION_ACCEPTED or a MAV_MISSION_RESULT);
    # the ArduCopter personality checks as ArduPilot does, PX4 takes them all
    item_check: Callable[[object], int] | None = None
    state: int = (
        mav.MISSION_STATE_NOT_STARTED
    )  # of the mission, as the navigator runs it
    _upload: _Upload | None = None
    _last_request: object = None

    @property
    def mission(self) -> list[Item]:
        return self.plans[mav.MAV_MISSION_TYPE_MISSION]

    def pending(self):
        """The request to re-send if the client has not answered in time."""
        return self._last_request if self._upload is not None else None

    def cancel_upload(self):
        """Give up an upload the client stopped answering (PX4: the plan on board
        stays as it was)."""
        up, self._upload = self._upload, None
        return self._ack(
            up.sender, mav.MAV_MISSION_OPERATION_CANCELLED, up.mission_type
        )

    def handle(self, m, sender: tuple[int, int]) -> list:
        kind = m.get_type()
        mtype = getattr(m, "mission_type", mav.MAV_MISSION_TYPE_MISSION)
        if kind == "MISSION_COUNT":
            return self._start_upload(m.count, mtype, sender)
        if kind == "MISSION_ITEM_INT":
            return self._receive(m, sender)
        if kind == "MISSION_REQUEST_LIST":
            return [
                mav.MAVLink_mission_count_message(
                    sender[0], sender[1], len(self.plans.get(mtype, [])), mtype
                )
            ]
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            items = self.plans.get(mtype, [])
            if not 0 <= m.seq < len(items):
                return [self._ack(sender, mav.MAV_MISSION_INVALID_SEQUENCE, mtype)]
            return [items[m.seq].to_message(sender)]
        if kind == "MISSION_CLEAR_ALL":
            for t in TYPES if mtype == mav.MAV_MISSION_TYPE_ALL else (mtype,):
                self.plans[t] = []
            self.current_seq = 0
            return [self._ack(sender, mav.MAV_MISSION_ACCEPTED, mtype)]
        if kind == "MISSION_SET_CURRENT":
            if not 0 <= m.seq < max(len(self.mission), 1):
                return [
                    self._ack(
                        sender,
                        mav.MAV_MISSION_INVALID_SEQUENCE,
                        mav.MAV_MISSION_TYPE_MISSION,
                    )
                ]
            self.current_seq = m.seq
            return [self.current_message()]
        return []  # MISSION_ACK of a download, and anything else: nothing to say

    def current_message(self) -> mav.MAVLink_mission_current_message:
        state = self.state if self.mission else mav.MISSION_STATE_NO_MISSION
        return mav.MAVLink_mission_current_message(
            self.current_seq, len(self.mission), state, 0
        )

    def _ack(self, sender, result: int, mtype: int):
        return mav.MAVLink_mission_ack_message(sender[0], sender[1], result, mtype)

    def _start_upload(self, count: int, mtype: int, sender) -> list:
        if self.fail_uploads:
            return [self._ack(sender, mav.MAV_MISSION_ERROR, mtype)]
        if mtype not in TYPES:
            return [self._ack(sender, mav.MAV_MISSION_UNSUPPORTED, mtype)]
        if count > MAX_ITEMS:
            return [self._ack(sender, mav.MAV_MISSION_NO_SPACE, mtype)]
        if count == 0:
            self.plans[mtype] = []
            return [self._ack(sender, mav.MAV_MISSION_ACCEPTED, mtype)]
        self._upload = _Upload(mtype, count, sender)
        return [self._request(0)]

    def _request(self, seq: int):
        up = self._upload
        self._last_request = mav.MAVLink_mission_request_int_message(
            up.sender[0], up.sender[1], seq, up.mission_type
        )
        return self._last_request

    def _receive(self, m, sender) -> list:
        up = self._upload
        if up is None or getattr(m, "mission_type", 0) != up.mission_type:
            return [
                self._ack(sender, mav.MAV_MISSION_DENIED, getattr(m, "mission_type", 0))
            ]
        expected = len(up.items)
        if m.seq != expected:  # a duplicate or a skip: ask again for the one we need
            return [self._request(expected)]
        verdict = self.item_check(m) if self.item_check else mav.MAV_MISSION_ACCEPTED
        if verdict != mav.MAV_MISSION_ACCEPTED:
            # the upload ends there and the plan on board stays as it was
            self._upload = None
            return [self._ack(sender, verdict, up.mission_type)]
        up.items.append(Item.from_message(m))
        if len(up.items) < up.count:
            return [self._request(len(up.items))]
        self.plans[up.mission_type] = up.items
        if up.mission_type == mav.MAV_MISSION_TYPE_MISSION:
            self.current_seq = 0
            self.state = mav.MISSION_STATE_NOT_STARTED
        self._upload = None
        return [self._ack(sender, mav.MAV_MISSION_ACCEPTED, up.mission_type)]
