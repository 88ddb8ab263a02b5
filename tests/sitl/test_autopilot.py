"""The simulated PX4 driven message by message with pymavlink alone, in vehicle time:
protocol handlers, flight logic, failsafes and determinism, without sockets."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import Autopilot, VehicleConfig
from sitl.faults import Faults
from sitl.modes import FlightMode

NAN = math.nan


class Sink:
    def write(self, b):
        pass


HEARTBEAT = mav.MAVLink_heartbeat_message(
    mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
)


class Gcs:
    """A ground station: packs what it sends and parses it back, as a wire would."""

    def __init__(self, ap: Autopilot):
        self.ap = ap
        self.enc = mav.MAVLink(Sink(), srcSystem=245, srcComponent=190)
        self.dec = mav.MAVLink(None)
        self.heard: list = []

    def send(self, msg, wall_s=None) -> list:
        m = self.dec.parse_buffer(msg.pack(self.enc))[0]
        out = [r for r in self.ap.handle(m, wall_s) if r is not None]
        self.heard += out
        return out

    def command(self, cmd, *p):
        p = list(p) + [0.0] * (7 - len(p))
        out = self.send(mav.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        acks = [r for r in out if r.get_type() == "COMMAND_ACK"]
        assert acks and acks[0].command == cmd
        return acks[0].result, out

    def run(self, seconds: float, wall_s=None, heartbeat=True) -> list:
        """Step the vehicle; a live ground station heartbeats once a second."""
        out = []
        steps_per_s = int(round(1.0 / self.ap.cfg.dt_s))
        for k in range(int(round(seconds / self.ap.cfg.dt_s))):
            if heartbeat and k % steps_per_s == 0:
                out += self.send(HEARTBEAT, wall_s)
            out += [m for m in self.ap.step(wall_s) if m is not None]
        self.heard += out
        return out

    def texts(self) -> list[str]:
        return [m.text for m in self.heard if m.get_type() == "STATUSTEXT"]


def vehicle(**kw) -> tuple[Autopilot, Gcs]:
    ap = Autopilot(VehicleConfig(**kw))
    g = Gcs(ap)
    g.run(6.0)  # past the GPS warm-up
    return ap, g


def fly_up(g: Gcs, alt_m=10.0):
    g.send(
        mav.MAVLink_param_set_message(
            1, 1, b"MIS_TAKEOFF_ALT", alt_m, mav.MAV_PARAM_TYPE_REAL32
        )
    )
    assert g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == mav.MAV_RESULT_ACCEPTED
    assert g.command(mav.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7)[0] == mav.MAV_RESULT_ACCEPTED
    g.run(12.0)
    assert g.ap.nav.mode is FlightMode.HOLD
    assert -g.ap.state.position_ned_m[2] == pytest.approx(alt_m, abs=0.3)


def upload(g: Gcs, items) -> int:
    """The upload handshake; returns the MISSION_ACK type."""
    out = g.send(mav.MAVLink_mission_count_message(1, 1, len(items), 0))
    while True:
        req = [m for m in out if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK")]
        assert req, out
        if req[0].get_type() == "MISSION_ACK":
            return req[0].type
        it = items[req[0].seq]
        out = g.send(mav.MAVLink_mission_item_int_message(1, 1, req[0].seq, *it, 0))


def wp(n_m, e_m, alt_m, ap: Autopilot, cmd=mav.MAV_CMD_NAV_WAYPOINT, p=(0, 0, 0, NAN)):
    lat, lon, _ = ap.cfg.home.to_global((n_m, e_m, 0.0))
    return (
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        cmd,
        0,
        1,
        *p,
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        alt_m,
    )


def test_same_seed_same_flight():
    """Wind gusts and GPS noise are seeded: two runs fly the same path."""
    tracks = []
    for _ in range(2):
        ap, g = vehicle(seed=11, wind_ms=5, gust_ms=2)
        fly_up(g)
        g.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        g.run(20)
        tracks.append((ap.state, ap.estimate.position_ned_m, ap.battery_remaining))
    assert tracks[0] == tracks[1]
    ap3, g3 = vehicle(seed=12, wind_ms=5, gust_ms=2)
    assert ap3.estimate.position_ned_m != vehicle(seed=11)[0].estimate.position_ned_m


def test_message_interval_is_honoured_in_vehicle_time():
    ap, g = vehicle()
    gpi = mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT

    def count(seconds):
        return sum(m.get_type() == "GLOBAL_POSITION_INT" for m in g.run(seconds))

    assert count(10.0) == pytest.approx(100, abs=1)  # PX4's default 10 Hz
    assert g.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 500_000)[0] == 0
    assert count(10.0) == pytest.approx(20, abs=1)
    _, out = g.command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, gpi)
    assert [m.interval_us for m in out if m.get_type() == "MESSAGE_INTERVAL"] == [
        500_000
    ]
    g.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, -1)
    assert count(5.0) == 0
    g.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 0)
    assert count(5.0) == pytest.approx(50, abs=1)


def test_autopilot_version_and_requests():
    ap, g = vehicle()
    res, out = g.command(
        mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    )
    (v,) = [m for m in out if m.get_type() == "AUTOPILOT_VERSION"]
    for cap in ("MISSION_INT", "COMMAND_INT", "PARAM_FLOAT", "MAVLINK2"):
        assert v.capabilities & getattr(mav, "MAV_PROTOCOL_CAPABILITY_" + cap)
    assert v.flight_sw_version >> 24 == 1
    res, out = g.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)
    assert res == 0 and [m.get_type() for m in out][1] == "HOME_POSITION"
    assert g.command(mav.MAV_CMD_REQUEST_MESSAGE, 397)[0] == mav.MAV_RESULT_UNSUPPORTED
    out = g.send(mav.MAVLink_timesync_message(0, 123456))
    assert out[0].ts1 == 123456 and out[0].tc1 == int(ap.time_s * 1e9)


def test_command_results_as_px4_gives_them():
    """accepted, denied, unsupported, temporarily rejected and in progress."""
    ap, g = vehicle()
    assert g.command(mav.MAV_CMD_NAV_TAKEOFF)[0] == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert g.command(mav.MAV_CMD_NAV_LAND)[0] == mav.MAV_RESULT_DENIED
    assert g.command(mav.MAV_CMD_DO_SET_SERVO, 1, 1500)[0] == mav.MAV_RESULT_UNSUPPORTED
    assert g.command(mav.MAV_CMD_VIDEO_START_CAPTURE)[0] == mav.MAV_RESULT_UNSUPPORTED
    offboard = (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    res, out = g.command(mav.MAV_CMD_DO_SET_MODE, *offboard)
    assert res == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert (
        g.command(mav.MAV_CMD_PREFLIGHT_CALIBRATION, 1)[0] == mav.MAV_RESULT_IN_PROGRESS
    )
    assert g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == mav.MAV_RESULT_DENIED
    later = [m for m in g.run(3.0) if m.get_type() == "COMMAND_ACK"]
    assert [(m.command, m.result) for m in later] == [
        (mav.MAV_CMD_PREFLIGHT_CALIBRATION, mav.MAV_RESULT_ACCEPTED)
    ]
    assert g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == 0
    hb = ap.encode(mav.MAVLINK_MSG_ID_HEARTBEAT)
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED


def test_messages_for_other_components_are_left_alone():
    ap, g = vehicle()
    to_camera = mav.MAVLink_command_long_message(
        1, 100, mav.MAV_CMD_VIDEO_START_CAPTURE, 0, 0, 0, 0, 0, 0, 0, 0
    )
    assert g.send(to_camera) == []


def test_preflight_disarm_and_disarm_by_landing():
    ap, g = vehicle()
    g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    g.run(11.0)
    assert not ap.state.armed and "Disarmed by auto preflight disarming" in g.texts()
    fly_up(g, 5.0)
    assert g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)[0] == mav.MAV_RESULT_DENIED
    g.command(mav.MAV_CMD_NAV_LAND)
    g.run(15.0)
    assert not ap.state.armed and ap.state.on_ground
    assert g.texts()[-2:] == ["Landing detected", "Disarmed by landing"]


def test_mission_items_reached_in_order_with_hold_time_and_jump():
    """Waypoints with acceptance radius and hold time, a DO_JUMP repeated once,
    MISSION_ITEM_REACHED for each, then Hold at the last."""
    ap, g = vehicle()
    items = [
        wp(20, 0, 10, ap, p=(3.0, 1.0, 0, NAN)),  # hold 3 s, accept within 1 m
        wp(20, 20, 10, ap),
        (mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_JUMP, 0, 1, 0, 1, 0, 0, 0, 0, 0),
        wp(0, 20, 12, ap),
    ]
    assert upload(g, items) == mav.MAV_MISSION_ACCEPTED
    g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert g.command(mav.MAV_CMD_MISSION_START, 0, 0)[0] == 0
    out = g.run(90.0)
    reached = [m.seq for m in out if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [0, 1, 0, 1, 3]
    assert ap.store.state == mav.MISSION_STATE_COMPLETE
    n, e, d = ap.estimate.position_ned_m
    assert math.hypot(n - 0, e - 20) < 2.0 and -d == pytest.approx(12, abs=0.8)
    assert ap.nav.mode is FlightMode.MISSION and ap.state.armed


def test_upload_request_is_resent_when_the_client_goes_quiet():
    ap, g = vehicle()
    out = g.send(mav.MAVLink_mission_count_message(1, 1, 2, 0), wall_s=100.0)
    assert out[0].get_type() == "MISSION_REQUEST_INT" and out[0].seq == 0
    again = [
        m for m in g.run(0.1, wall_s=100.7) if m.get_type() == "MISSION_REQUEST_INT"
    ]
    assert [m.seq for m in again] == [0]
    for k in range(5):
        g.run(0.02, wall_s=101.5 + k)
    acks = [m for m in g.heard if m.get_type() == "MISSION_ACK"]
    assert acks and acks[-1].type == mav.MAV_MISSION_OPERATION_CANCELLED


def test_battery_drains_by_power_and_fast_flight_costs_more():
    ap, g = vehicle()
    fly_up(g, 10.0)
    r0 = ap.battery_remaining
    g.run(30.0)
    hover = r0 - ap.battery_remaining
    g.command(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 12.0)
    lat, lon, alt = ap.cfg.home.to_global((600.0, 0.0, -10.0))
    g.command(mav.MAV_CMD_DO_REPOSITION, 12.0, 1, 0, NAN, lat, lon, alt)
    r1 = ap.battery_remaining
    g.run(30.0)
    assert math.hypot(*ap.state.velocity_ned_ms[:2]) > 10
    assert r1 - ap.battery_remaining > hover * 1.3
    bat = ap.encode(mav.MAVLINK_MSG_ID_BATTERY_STATUS)
    assert bat.battery_remaining == round(ap.battery_remaining * 100)
    assert bat.current_battery > 0


@pytest.mark.parametrize(
    "fault, mode, home",
    [
        ("battery-low@30", FlightMode.RETURN, True),
        ("battery-critical@30", FlightMode.LAND, False),
        ("gps-loss@30", FlightMode.LAND, False),
    ],
)
def test_failsafes(fault, mode, home):
    ap, g = vehicle(faults=Faults.parse([fault]))
    fly_up(g, 15.0)
    lat, lon, alt = ap.cfg.home.to_global((40.0, 0.0, -15.0))
    g.command(mav.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, lat, lon, alt)
    modes = set()
    for _ in range(150):
        g.run(1.0)
        modes.add(ap.nav.mode)
    assert mode in modes and not ap.state.armed and ap.state.on_ground
    n, e, _ = ap.state.position_ned_m
    assert (math.hypot(n, e) < 2.0) == home


def test_link_loss_failsafe_counts_vehicle_time_and_waits_for_wall_time():
    """No ground station for COM_DL_LOSS_T: return, but only once the client has
    also been silent for longer than its own heartbeat period in wall time."""
    ap, g = vehicle()
    fly_up(g, 10.0)
    g.send(HEARTBEAT, wall_s=50.0)
    g.run(12.0, wall_s=51.0, heartbeat=False)  # 12 s of vehicle time, 1 s of wall
    assert ap.nav.mode is FlightMode.HOLD
    g.run(1.0, wall_s=53.0, heartbeat=False)
    assert ap.nav.mode is FlightMode.RETURN
    assert "Failsafe: no connection to GCS, RETURN" in g.texts()
    g.send(HEARTBEAT, wall_s=54.0)
    assert g.texts()[-1] == "Data link regained"


def test_orbit_and_roi_setpoints():
    ap, g = vehicle()
    fly_up(g, 10.0)
    lat, lon, alt = ap.cfg.home.to_global((0.0, 30.0, -10.0))
    assert g.command(mav.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, lat, lon, alt)[0] == 0
    g.run(4.0)
    assert ap.state.yaw_deg == pytest.approx(90.0, abs=1.0)  # east, to the ROI
    g.command(mav.MAV_CMD_DO_SET_ROI_NONE)
    lat, lon, _ = ap.cfg.home.to_global((0.0, 0.0, 0.0))
    assert g.command(mav.MAV_CMD_DO_ORBIT, 8.0, -3.0, 0, NAN, lat, lon, NAN)[0] == 0
    assert ap.nav.mode is FlightMode.ORBIT
    g.run(20.0)
    n, e, _ = ap.estimate.position_ned_m
    assert math.hypot(n, e) == pytest.approx(8.0, abs=0.6)
    # counter-clockwise (negative velocity) seen from above: north-east-north turns west
    vn, ve, _ = ap.state.velocity_ned_ms
    assert (n * ve - e * vn) < 0
    assert FlightMode.from_custom_mode(ap.encode(0).custom_mode) is FlightMode.ORBIT


# --- ArduCopter's ways (--autopilot ardupilot) ---------------------------------------


def test_ardupilot_is_silent_until_asked_and_honours_data_streams():
    ap, g = vehicle(autopilot="ardupilot")
    assert {m.get_type() for m in g.run(3.0)} == {"HEARTBEAT"}
    assert ap.encode(0).autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    g.send(
        mav.MAVLink_request_data_stream_message(
            1, 1, mav.MAV_DATA_STREAM_POSITION, 4, 1
        )
    )
    got = [m.get_type() for m in g.run(5.0)]
    assert got.count("GLOBAL_POSITION_INT") == pytest.approx(20, abs=1)
    assert "HOME_POSITION" not in got and "ATTITUDE" not in got
    g.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 193, 1e6)  # EKF_STATUS_REPORT
    assert "EKF_STATUS_REPORT" in [m.get_type() for m in g.run(2.0)]
    (rtl,) = g.send(mav.MAVLink_param_request_read_message(1, 1, b"RTL_ALT", -1))
    assert rtl.param_value == 1500.0 and rtl.param_type == mav.MAV_PARAM_TYPE_INT32


def test_ardupilot_takes_off_in_guided_and_auto_waits_for_mission_start():
    ap, g = vehicle(autopilot="ardupilot")
    items = [wp(0, 0, 0, ap), wp(20, 0, 10, ap), wp(20, 20, 10, ap)]  # item 0: home
    upload(g, items)
    auto = (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3)
    guided = (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)
    assert g.command(mav.MAV_CMD_DO_SET_MODE, *auto)[0] == 0
    assert g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == mav.MAV_RESULT_DENIED
    assert "Arm: Mode not armable" in g.texts()
    g.command(mav.MAV_CMD_DO_SET_MODE, *guided)
    assert g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == 0
    g.command(mav.MAV_CMD_DO_SET_MODE, *auto)
    g.run(3.0)
    assert ap.state.on_ground  # AUTO does not lift off the ground by itself
    g.command(mav.MAV_CMD_DO_SET_MODE, *guided)
    res, _ = g.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 8.0)
    assert res == 0
    g.run(8.0)
    assert -ap.state.position_ned_m[2] == pytest.approx(8.0, abs=0.3)
    assert ap.encode(0).custom_mode == 4  # still GUIDED after the takeoff
    g.command(mav.MAV_CMD_DO_SET_MODE, *auto)
    out = g.run(40.0)
    assert [m.seq for m in out if m.get_type() == "MISSION_ITEM_REACHED"] == [1, 2]
    assert g.command(mav.MAV_CMD_DO_ORBIT, 5, 2)[0] == mav.MAV_RESULT_UNSUPPORTED
    g.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0)
    assert g.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 8.0)[0] == (
        mav.MAV_RESULT_FAILED
    )
