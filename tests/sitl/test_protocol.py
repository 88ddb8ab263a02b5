"""Telemetry encoding as PX4 speaks it, round-tripped through pymavlink's parser."""

import math

import pytest
from pymavlink.dialects.v20 import common as mav

from sitl.geodesy import Home
from sitl.modes import FlightMode
from sitl.physics import MulticopterLimits, VehicleState
from sitl.protocol import (
    SENSORS,
    attitude,
    extended_sys_state,
    global_position,
    gps_raw,
    heartbeat,
    home_position,
    sys_status,
)
from sitl.sensors import GPS_FIX_3D, GpsReading

HOME = Home(38.9412, -92.3190, 240.0)


def wire(msg):
    """Pack as a real PX4 (system 1, component 1) would and parse it back."""

    class Sink:
        def write(self, b):
            pass

    link = mav.MAVLink(Sink(), srcSystem=1, srcComponent=1)
    buf = msg.pack(link)
    parser = mav.MAVLink(Sink())
    out = parser.parse_buffer(buf)
    assert out and len(out) == 1
    return out[0]


@pytest.mark.parametrize("mode", [m for m in FlightMode if m is not FlightMode.GUIDED])
def test_px4_mode_encoding_round_trips(mode):
    hb = wire(heartbeat(VehicleState(armed=True), mode))
    assert hb.autopilot == mav.MAV_AUTOPILOT_PX4 and hb.type == mav.MAV_TYPE_QUADROTOR
    assert FlightMode.from_custom_mode(hb.custom_mode) is mode
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED


def test_known_px4_mode_values():
    """PX4's own numbers: MISSION is main 4 / sub 4, POSCTL main 3."""
    assert FlightMode.MISSION.custom_mode == (4 << 16) | (4 << 24)
    assert FlightMode.POSCTL.custom_mode == 3 << 16
    assert (
        not wire(heartbeat(VehicleState(armed=False), FlightMode.HOLD)).base_mode
        & mav.MAV_MODE_FLAG_SAFETY_ARMED
    )


def test_home_geodesy_round_trips_to_the_millimetre():
    lat, lon, alt = HOME.to_global((120.0, -80.0, -30.0))
    n, e, d = HOME.to_ned(lat, lon, alt)
    assert (n, e, d) == pytest.approx((120.0, -80.0, -30.0), abs=1e-3)
    assert alt == pytest.approx(270.0)


def test_global_position_carries_the_gps_position_and_velocity():
    s = VehicleState(
        position_ned_m=(10, 5, -20),
        velocity_ned_ms=(1.5, -0.5, 0.2),
        yaw_deg=271.0,
        armed=True,
    )
    gps = GpsReading((10.0, 5.0, -20.0), GPS_FIX_3D, 14, 0.6)
    m = wire(global_position(s, HOME, gps.position_ned_m, 1234))
    lat, lon, alt = HOME.to_global((10, 5, -20))
    assert m.lat == round(lat * 1e7) and m.lon == round(lon * 1e7)
    assert m.relative_alt == 20000 and m.alt == round(alt * 1000)
    assert (m.vx, m.vy, m.vz, m.hdg) == (150, -50, 20, 27100)
    r = wire(gps_raw(gps, HOME, 10**6))
    assert r.fix_type == GPS_FIX_3D and r.satellites_visible == 14


def test_sys_status_health_and_battery():
    healthy = SENSORS & ~mav.MAV_SYS_STATUS_SENSOR_GPS
    m = wire(sys_status(healthy, 15.8, 0.73))
    assert m.onboard_control_sensors_present == SENSORS
    assert not m.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS
    assert m.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK
    assert m.battery_remaining == 73 and m.voltage_battery == 15800


def test_landed_state_and_home():
    assert (
        wire(extended_sys_state(VehicleState(), FlightMode.HOLD)).landed_state
        == mav.MAV_LANDED_STATE_ON_GROUND
    )
    flying = VehicleState(position_ned_m=(0, 0, -5), armed=True, on_ground=False)
    assert (
        wire(extended_sys_state(flying, FlightMode.LAND)).landed_state
        == mav.MAV_LANDED_STATE_LANDING
    )
    h = wire(home_position(HOME, (0.0, 0.0, 0.0), 0))
    assert h.latitude == round(HOME.lat_deg * 1e7) and h.altitude == 240000
    moved = wire(home_position(HOME, (3.0, -4.0, 0.0), 0))
    assert (moved.x, moved.y) == (3.0, -4.0)
    assert HOME.to_ned(moved.latitude / 1e7, moved.longitude / 1e7, 240.0)[:2] == (
        pytest.approx((3.0, -4.0), abs=0.02)
    )


def test_attitude_reports_heading_and_tilt_against_the_wind():
    s = VehicleState(
        position_ned_m=(0, 0, -20), yaw_deg=270.0, armed=True, on_ground=False
    )
    m = wire(attitude(s, (0.0, 6.0, 0.0), MulticopterLimits(), 500))
    assert m.yaw == pytest.approx(-math.pi / 2, abs=1e-6)  # west, in -pi..pi
    assert m.pitch < -0.03  # heading into a wind from the west: nose down, into it
    assert abs(m.roll) < 1e-6


def test_arducopter_modes_as_ardupilot_sends_them():
    from sitl.modes import arducopter_mode

    for mode, number in (
        (FlightMode.MISSION, 3),
        (FlightMode.GUIDED, 4),
        (FlightMode.HOLD, 5),
        (FlightMode.RETURN, 6),
        (FlightMode.LAND, 9),
    ):
        hb = wire(heartbeat(VehicleState(armed=True), mode, "ardupilot"))
        assert (
            hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.custom_mode == number
        )
        assert arducopter_mode(number) is mode
    assert (
        wire(heartbeat(VehicleState(), FlightMode.TAKEOFF, "ardupilot")).custom_mode
        == 4
    )
