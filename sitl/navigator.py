"""The flight logic: the setpoint each PX4 flight mode flies, from the vehicle's own
position estimate (NED metres about the simulator's origin).

Takeoff climbs to MIS_TAKEOFF_ALT and holds; Hold keeps a point; Mission flies the
uploaded items (waypoints with acceptance radius and hold time, takeoff, land, loiter,
return, ROI, speed, jumps); Return climbs to RTL_RETURN_ALT, flies home and lands;
Land descends as PX4 does (fast high up, MPC_LAND_SPEED near the ground); Orbit
circles a centre with the heading the DO_ORBIT asked for. A region of interest, while
set, turns the nose to it in every mode.

Pure: ``update`` takes the estimate and returns a setpoint and events; the autopilot
owns the clock, the airframe and the link.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mav

from sitl.geodesy import Home
from sitl.missions import Item, MissionStore
from sitl.modes import FlightMode
from sitl.params import Parameters
from sitl.physics import Setpoint, VehicleState

ALT_ACCEPT_M = 0.8  # vertical acceptance of a waypoint
# mission items that move the vehicle
NAV_ITEMS = (
    mav.MAV_CMD_NAV_WAYPOINT,
    mav.MAV_CMD_NAV_TAKEOFF,
    mav.MAV_CMD_NAV_LAND,
    mav.MAV_CMD_NAV_LOITER_TIME,
    mav.MAV_CMD_NAV_LOITER_UNLIM,
    mav.MAV_CMD_NAV_RETURN_TO_LAUNCH,
)
CAMERA_ITEMS = (
    mav.MAV_CMD_VIDEO_START_CAPTURE,
    mav.MAV_CMD_VIDEO_STOP_CAPTURE,
    mav.MAV_CMD_IMAGE_START_CAPTURE,
    mav.MAV_CMD_IMAGE_STOP_CAPTURE,
    mav.MAV_CMD_DO_MOUNT_CONTROL,
    mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
)


@dataclass(frozen=True)
class Event:
    """Something the autopilot must tell the ground: ``kind`` is one of reached,
    current, text, mode, camera."""

    kind: str
    seq: int = -1
    text: str = ""
    severity: int = mav.MAV_SEVERITY_INFO
    mode: FlightMode | None = None
    item: Item | None = None


def bearing_deg(frm, to) -> float | None:
    dn, de = to[0] - frm[0], to[1] - frm[1]
    if math.hypot(dn, de) < 0.5:
        return None
    return math.degrees(math.atan2(de, dn)) % 360.0


@dataclass
class Orbit:
    center_ne_m: tuple[float, float]
    radius_m: float
    velocity_ms: float  # > 0 clockwise seen from above
    yaw_behavior: int
    down_m: float
    initial_yaw_deg: float
    on_circle: bool = False


@dataclass
class Navigator:
    params: Parameters
    store: MissionStore
    origin: Home
    mode: FlightMode = FlightMode.HOLD
    home_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    roi_ned_m: tuple[float, float, float] | None = None
    speed_ms: float | None = None  # DO_CHANGE_SPEED; None: MPC_XY_CRUISE
    target_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orbit: Orbit | None = None
    phase: str = ""  # within a mode: climb / cruise / land, or a mission item's stage
    wait_until_s: float | None = None
    climb_first: bool = False
    jumps_done: dict[int, int] = field(default_factory=dict)
    # ArduCopter's ways (the autopilot sets them): the mode after a takeoff, item 0
    # as home, and AUTO that lifts off the ground only on MISSION_START
    after_takeoff_mode: FlightMode = FlightMode.HOLD
    home_item: bool = False
    auto_liftoff: bool = True
    liftoff_ok: bool = False

    # --- entering modes -------------------------------------------------------------

    def set_mode(self, mode: FlightMode, est: VehicleState) -> list[Event]:
        self.mode, self.phase, self.wait_until_s = mode, "", None
        p = est.position_ned_m
        if mode in (FlightMode.HOLD, FlightMode.READY, FlightMode.GUIDED):
            self.target_ned_m = p if not est.on_ground else (p[0], p[1], 0.0)
        elif mode is FlightMode.TAKEOFF:
            self.takeoff(self.params["MIS_TAKEOFF_ALT"], est)
        elif mode is FlightMode.RETURN:
            self.phase = "climb"
        elif mode is FlightMode.LAND:
            self.target_ned_m = (p[0], p[1], 0.0)
            self.phase = "land"
        elif mode is FlightMode.MISSION:
            return self._start_mission(est)
        return []

    def takeoff(self, alt_rel_m: float, est: VehicleState) -> None:
        self.mode, self.phase = FlightMode.TAKEOFF, ""
        p = est.position_ned_m
        self.target_ned_m = (p[0], p[1], self.home_ned_m[2] - alt_rel_m)

    def reposition(self, ned_m, speed_ms: float | None) -> None:
        self.mode, self.phase = FlightMode.HOLD, ""
        self.target_ned_m = ned_m
        if speed_ms is not None and speed_ms > 0:
            self.speed_ms = speed_ms

    def start_orbit(self, orbit: Orbit) -> None:
        self.mode, self.phase, self.orbit = FlightMode.ORBIT, "", orbit

    def on_arm(self, est: VehicleState) -> None:
        p = est.position_ned_m
        self.home_ned_m = (p[0], p[1], 0.0)
        self.target_ned_m = (p[0], p[1], 0.0)
        self.climb_first = self.mode is FlightMode.MISSION
        self.liftoff_ok = False

    def mission_changed(self) -> None:
        self.jumps_done.clear()
        self.phase, self.wait_until_s = "", None

    def _start_mission(self, est: VehicleState) -> list[Event]:
        st = self.store
        if st.state == mav.MISSION_STATE_COMPLETE or st.current_seq >= len(st.mission):
            st.current_seq = 0
            self.jumps_done.clear()
        if self.home_item and st.current_seq == 0 and len(st.mission) > 1:
            st.current_seq = 1  # ArduPilot: item 0 is home, not a place to fly
        st.state = mav.MISSION_STATE_ACTIVE
        self.climb_first = est.on_ground or est.position_ned_m[2] > -1.0
        return [Event("current", st.current_seq)]

    # --- the setpoint ---------------------------------------------------------------

    def cruise_ms(self) -> float:
        v = self.speed_ms if self.speed_ms else self.params["MPC_XY_CRUISE"]
        return min(v, self.params["MPC_XY_VEL_MAX"])

    def _yaw(self, est: VehicleState, toward) -> float | None:
        if self.roi_ned_m is not None:
            return bearing_deg(est.position_ned_m, self.roi_ned_m)
        return bearing_deg(est.position_ned_m, toward) if toward else None

    def _goto(self, est: VehicleState, target, yaw=None) -> Setpoint:
        y = yaw if yaw is not None else self._yaw(est, target)
        return Setpoint(position_ned_m=target, speed_ms=self.cruise_ms(), yaw_deg=y)

    def _land(self, est: VehicleState, xy, position_valid: bool) -> Setpoint:
        """Descend at PX4's speeds: MPC_Z_VEL_MAX_DN high up, MPC_LAND_SPEED low."""
        height = -est.position_ned_m[2] + self.home_ned_m[2]
        slow = self.params["MPC_LAND_SPEED"]
        fast = self.params["MPC_Z_VEL_MAX_DN"]
        vd = fast if height > 10.0 else slow + (fast - slow) * max(height - 5, 0) / 5
        yaw = self._yaw(est, None)
        if not position_valid:  # blind: hold the attitude level, go down
            return Setpoint(velocity_ned_ms=(0.0, 0.0, vd), yaw_deg=yaw)
        return Setpoint(
            position_ned_m=(xy[0], xy[1], 50.0),
            speed_ms=self.cruise_ms(),
            yaw_deg=yaw,
            max_descent_ms=vd,
        )

    def update(
        self, est: VehicleState, t_s: float, position_valid: bool = True
    ) -> tuple[Setpoint, list[Event]]:
        if self.mode is FlightMode.LAND or not position_valid:
            return self._land(est, self.target_ned_m, position_valid), []
        if self.mode is FlightMode.TAKEOFF:
            if abs(est.position_ned_m[2] - self.target_ned_m[2]) < 0.3:
                self.mode = self.after_takeoff_mode
                return self._goto(est, self.target_ned_m), [
                    Event("mode", mode=self.mode)
                ]
            return Setpoint(position_ned_m=self.target_ned_m, yaw_deg=None), []
        if self.mode is FlightMode.RETURN:
            return self._return(est)
        if self.mode is FlightMode.MISSION:
            return self._mission(est, t_s)
        if self.mode is FlightMode.ORBIT and self.orbit is not None:
            return self._orbit(est), []
        return self._goto(est, self.target_ned_m, self._yaw(est, None)), []

    def _return(self, est: VehicleState) -> tuple[Setpoint, list[Event]]:
        p, home = est.position_ned_m, self.home_ned_m
        rtl_d = min(p[2], home[2] - self.params["RTL_RETURN_ALT"])
        if self.phase in ("", "climb"):
            self.phase, self.target_ned_m = "climb", (p[0], p[1], rtl_d)
            if math.hypot(p[0] - home[0], p[1] - home[1]) < 1.0:
                self.phase = "land"
            elif abs(p[2] - rtl_d) < 0.5:
                self.phase = "cruise"
                self.target_ned_m = (home[0], home[1], p[2])
            else:
                return Setpoint(position_ned_m=self.target_ned_m), []
        if self.phase == "cruise":
            if math.hypot(p[0] - home[0], p[1] - home[1]) > 0.5:
                return self._goto(est, self.target_ned_m), []
            self.phase = "land"
        return self._land(est, home, True), []

    def _orbit(self, est: VehicleState) -> Setpoint:
        o = self.orbit
        n, e, d = est.position_ned_m
        rn, re = n - o.center_ne_m[0], e - o.center_ne_m[1]
        r = math.hypot(rn, re)
        un, ue = (rn / r, re / r) if r > 0.1 else (1.0, 0.0)
        speed = min(abs(o.velocity_ms), self.params["MPC_XY_VEL_MAX"])
        if not o.on_circle and abs(r - o.radius_m) > 2.0:
            on = (
                o.center_ne_m[0] + un * o.radius_m,
                o.center_ne_m[1] + ue * o.radius_m,
            )
            return Setpoint(
                position_ned_m=(on[0], on[1], o.down_m),
                speed_ms=self.cruise_ms(),
                yaw_deg=self._orbit_yaw(est, (-ue, un)),
            )
        o.on_circle = True
        sign = 1.0 if o.velocity_ms >= 0 else -1.0
        tn, te = -ue * sign, un * sign  # clockwise for a positive velocity
        pull = max(-2.0, min(2.0, -0.8 * (r - o.radius_m)))
        v = (tn * speed + un * pull, te * speed + ue * pull, 0.8 * (o.down_m - d))
        return Setpoint(velocity_ned_ms=v, yaw_deg=self._orbit_yaw(est, (tn, te)))

    def _orbit_yaw(self, est: VehicleState, tangent) -> float | None:
        o = self.orbit
        if self.roi_ned_m is not None or o.yaw_behavior == 0:  # front to the centre
            c = self.roi_ned_m or (*o.center_ne_m, o.down_m)
            return bearing_deg(est.position_ned_m, c)
        if o.yaw_behavior == 1:
            return o.initial_yaw_deg
        if o.yaw_behavior == 3:
            return math.degrees(math.atan2(tangent[1], tangent[0])) % 360.0
        return None

    # --- missions -------------------------------------------------------------------

    def item_ned(self, it: Item, est: VehicleState) -> tuple[float, float, float]:
        """The item's position; lat/lon 0 means "where the vehicle is"."""
        p = est.position_ned_m
        if it.x == 0 and it.y == 0:
            n, e = p[0], p[1]
        else:
            n, e, _ = self.origin.to_ned(it.x / 1e7, it.y / 1e7, self.origin.alt_amsl_m)
        if it.frame in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT):
            d = self.origin.alt_amsl_m - it.z
        else:  # relative to home (and terrain frames, over flat ground)
            d = self.home_ned_m[2] - it.z
        return n, e, d

    def _mission(self, est: VehicleState, t_s: float) -> tuple[Setpoint, list[Event]]:
        st = self.store
        events: list[Event] = []
        if est.on_ground and not (self.auto_liftoff or self.liftoff_ok):
            p = est.position_ned_m  # ArduCopter's AUTO waits on the ground
            return Setpoint(position_ned_m=(p[0], p[1], 0.0)), events
        for _ in range(len(st.mission) + 1):  # DO items take no time: run them now
            if st.state == mav.MISSION_STATE_COMPLETE or st.current_seq >= len(
                st.mission
            ):
                return self._goto(est, self.target_ned_m, self._yaw(est, None)), events
            it = st.mission[st.current_seq]
            if it.command in NAV_ITEMS:
                sp, done = self._nav_item(it, est, t_s, events)
                if not done:
                    return sp, events
            else:
                self._do_item(it, est, events)
            self._advance(events)
        return self._goto(est, self.target_ned_m), events

    def _advance(self, events: list[Event]) -> None:
        st = self.store
        events.append(Event("reached", st.current_seq))
        self.phase, self.wait_until_s = "", None
        jump = self._jump_target()
        if jump is not None and jump < len(st.mission):
            st.current_seq = jump
        elif jump is not None or st.current_seq + 1 >= len(st.mission):
            st.state = mav.MISSION_STATE_COMPLETE
            events.append(Event("text", text="Mission finished, loitering"))
            return
        else:
            st.current_seq += 1
        events.append(Event("current", st.current_seq))

    def _jump_target(self) -> int | None:
        """Follow DO_JUMP items that come next (param1 target, param2 repeats)."""
        st = self.store
        nxt = st.current_seq + 1
        while nxt < len(st.mission) and st.mission[nxt].command == mav.MAV_CMD_DO_JUMP:
            it = st.mission[nxt]
            done = self.jumps_done.get(nxt, 0)
            if it.param2 < 0 or done < it.param2:
                self.jumps_done[nxt] = done + 1
                return int(it.param1)
            nxt += 1
        return nxt if nxt != st.current_seq + 1 else None

    def _do_item(self, it: Item, est: VehicleState, events: list[Event]) -> None:
        c = it.command
        if c == mav.MAV_CMD_DO_SET_ROI_LOCATION or (
            c == mav.MAV_CMD_DO_SET_ROI and int(it.param1) == mav.MAV_ROI_LOCATION
        ):
            self.roi_ned_m = self.item_ned(it, est)  # in the item's altitude frame
        elif c == mav.MAV_CMD_DO_SET_ROI_NONE or c == mav.MAV_CMD_DO_SET_ROI:
            self.roi_ned_m = None
        elif c == mav.MAV_CMD_DO_CHANGE_SPEED:
            self.speed_ms = it.param2 if it.param2 > 0 else None
        elif c in CAMERA_ITEMS:
            events.append(Event("camera", it.seq, item=it))

    def _nav_item(self, it: Item, est: VehicleState, t_s: float, events):
        """(setpoint, done) for a NAV item."""
        p = est.position_ned_m
        c = it.command
        if c == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.set_mode(FlightMode.RETURN, est)
            events.append(Event("mode", mode=FlightMode.RETURN))
            return None, True
        tgt = self.item_ned(it, est)
        if self.climb_first or c == mav.MAV_CMD_NAV_TAKEOFF:
            if not self.phase:
                self.phase, self.target_ned_m = "climb", (p[0], p[1], tgt[2])
            if abs(p[2] - self.target_ned_m[2]) > ALT_ACCEPT_M:
                return Setpoint(position_ned_m=self.target_ned_m), False
            self.climb_first, self.phase = False, ""
            if c == mav.MAV_CMD_NAV_TAKEOFF:
                return None, True
        if c == mav.MAV_CMD_NAV_LAND:
            self.target_ned_m = (tgt[0], tgt[1], p[2])
            if math.hypot(p[0] - tgt[0], p[1] - tgt[1]) > 1.0 and self.phase != "land":
                return self._goto(est, self.target_ned_m), False
            self.phase = "land"
            return self._land(est, tgt, True), est.on_ground
        return self._fly_to(it, tgt, est, t_s)

    def _fly_to(self, it: Item, tgt, est: VehicleState, t_s: float):
        p = est.position_ned_m
        self.target_ned_m = tgt
        yaw = None if math.isnan(it.param4) else it.param4 % 360.0
        if self.roi_ned_m is not None:
            yaw = None  # the region of interest turns the nose
        acc = it.param2 if it.param2 > 0 else self.params["NAV_ACC_RAD"]
        if it.command != mav.MAV_CMD_NAV_WAYPOINT:
            acc = self.params["NAV_ACC_RAD"]
        there = (
            math.hypot(p[0] - tgt[0], p[1] - tgt[1]) <= acc
            and abs(p[2] - tgt[2]) <= ALT_ACCEPT_M
        )
        sp = self._goto(est, tgt, yaw)
        if not there and self.wait_until_s is None:
            return sp, False
        if it.command == mav.MAV_CMD_NAV_LOITER_UNLIM:
            return sp, False
        if self.wait_until_s is None:
            self.wait_until_s = t_s + max(it.param1, 0.0)
        return sp, t_s >= self.wait_until_s
