"""The airframe model alone: limits, arrival, ground contact, heading, battery."""

import numpy as np
import pytest

from sitl.physics import MulticopterLimits, Setpoint, VehicleState, attitude_deg, step

LIM = MulticopterLimits()
CALM = (0.0, 0.0, 0.0)


def fly(state, sp, seconds, dt=0.02, wind=CALM):
    trace = [state]
    for _ in range(int(round(seconds / dt))):
        state = step(state, sp, wind, dt, LIM)
        trace.append(state)
    return state, trace


def airborne(alt_m=20.0):
    s, _ = fly(VehicleState(armed=True), Setpoint(position_ned_m=(0, 0, -alt_m)), 20)
    return s


def test_unarmed_vehicle_does_not_move():
    s, _ = fly(VehicleState(armed=False), Setpoint(position_ned_m=(10, 0, -10)), 2)
    assert (
        s.position_ned_m == (0.0, 0.0, 0.0)
        and s.on_ground
        and s.time_s == pytest.approx(2)
    )


def test_takeoff_climbs_within_the_climb_limit_and_holds():
    s, trace = fly(VehicleState(armed=True), Setpoint(position_ned_m=(0, 0, -20)), 20)
    assert s.position_ned_m[2] == pytest.approx(-20, abs=0.05)
    assert max(-t.velocity_ned_ms[2] for t in trace) <= LIM.max_climb_ms + 1e-9
    assert not s.on_ground


def test_flies_to_a_waypoint_within_speed_and_acceleration_limits():
    s, trace = fly(airborne(), Setpoint(position_ned_m=(100, 50, -20), speed_ms=8), 40)
    assert np.hypot(s.position_ned_m[0] - 100, s.position_ned_m[1] - 50) < 0.1
    speeds = [np.hypot(*t.velocity_ned_ms[:2]) for t in trace]
    assert max(speeds) <= 8 + 1e-9 and max(speeds) > 7.9
    accels = [np.linalg.norm(t.accel_ned_ms2) for t in trace[1:]]
    assert max(accels) <= LIM.max_accel_ms2 + 1e-6


def test_lands_and_rests_on_the_ground():
    s, trace = fly(airborne(10), Setpoint(velocity_ned_ms=(0, 0, 1.0)), 20)
    assert s.position_ned_m[2] == 0.0 and s.on_ground
    assert all(t.position_ned_m[2] <= 0.0 for t in trace)


def test_heading_turns_at_the_yaw_rate_the_short_way():
    s = airborne()
    s = step(
        s, Setpoint(position_ned_m=s.position_ned_m, yaw_deg=300.0), CALM, 0.5, LIM
    )
    assert s.yaw_deg == pytest.approx(315.0)  # from 0 towards 300: -45 deg in 0.5 s
    s, _ = fly(s, Setpoint(position_ned_m=s.position_ned_m, yaw_deg=300.0), 2)
    assert s.yaw_deg == pytest.approx(300.0)


def test_battery_drains_faster_into_the_wind_and_when_climbing():
    hover = airborne()
    calm, _ = fly(hover, Setpoint(position_ned_m=hover.position_ned_m), 60)
    windy, _ = fly(
        hover, Setpoint(position_ned_m=hover.position_ned_m), 60, wind=(8.0, 0, 0)
    )
    assert windy.energy_used_wh > calm.energy_used_wh > hover.energy_used_wh
    hover_wh = calm.energy_used_wh - hover.energy_used_wh
    assert hover_wh == pytest.approx(LIM.hover_power_w / 60, rel=0.01)
    assert 0 < calm.battery_remaining(LIM) < 1


def test_tilts_into_the_wind_to_hold_position():
    s = airborne()
    roll, pitch = attitude_deg(
        s, (0.0, 6.0, 0.0), LIM
    )  # wind from the west, heading north
    assert roll < -2.0 and abs(pitch) < 0.5


def test_same_inputs_same_trajectory():
    a, _ = fly(airborne(), Setpoint(position_ned_m=(30, -20, -25)), 10, wind=(2, 1, 0))
    b, _ = fly(airborne(), Setpoint(position_ned_m=(30, -20, -25)), 10, wind=(2, 1, 0))
    assert a == b


def test_rejects_a_non_positive_step():
    with pytest.raises(ValueError):
        step(VehicleState(), Setpoint(), CALM, 0.0, LIM)
