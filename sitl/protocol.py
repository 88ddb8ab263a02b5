"""MAVLink as PX4 speaks it: the vehicle's state encoded as the telemetry messages a
ground station (MAVSDK, QGroundControl) expects, and the vehicle's ids. The flight
modes' encoding is `sitl.modes`; the local geodesy, `sitl.geodesy`.

Reads physics state read-only; knows no sockets (the runner owns the link).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

from sitl.geodesy import Home
from sitl.modes import ARDUCOPTER_MODES, FlightMode
from sitl.physics import MulticopterLimits, VehicleState, attitude_deg
from sitl.sensors import GpsReading

# The vehicle's MAVLink ids: system 1, its autopilot component 1 (the camera is
# component 100, sitl.camera_component), as PX4 and ArduPilot number a lone vehicle.
SYSID, COMPID = 1, 1


# SYS_STATUS sensor bits a PX4 quadcopter reports present, enabled and healthy
SENSORS = (
    mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mav.MAV_SYS_STATUS_SENSOR_GPS
    | mav.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mav.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    | mav.MAV_SYS_STATUS_AHRS
    | mav.MAV_SYS_STATUS_SENSOR_BATTERY
    | mav.MAV_SYS_STATUS_PREARM_CHECK
)


def heartbeat(
    state: VehicleState, mode: FlightMode, autopilot: str = "px4"
) -> mav.MAVLink_heartbeat_message:
    if autopilot == "ardupilot":
        base = (
            mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        )
        if state.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if mode in (FlightMode.MISSION, FlightMode.GUIDED, FlightMode.RETURN):
            base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        status = mav.MAV_STATE_ACTIVE if state.armed else mav.MAV_STATE_STANDBY
        return mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_QUADROTOR,
            mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
            base,
            ARDUCOPTER_MODES[mode],
            status,
            3,
        )
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if state.armed:
        base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
    if mode.value[0] == "AUTO":
        base |= (
            mav.MAV_MODE_FLAG_AUTO_ENABLED
            | mav.MAV_MODE_FLAG_GUIDED_ENABLED
            | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        )
    status = mav.MAV_STATE_ACTIVE if state.armed else mav.MAV_STATE_STANDBY
    return mav.MAVLink_heartbeat_message(
        mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, base, mode.custom_mode, status, 3
    )


def sys_status(
    healthy: int, battery_v: float, battery_remaining: float
) -> mav.MAVLink_sys_status_message:
    """``healthy``: the sensor bits that are healthy now (a fault clears some)."""
    return mav.MAVLink_sys_status_message(
        SENSORS,
        SENSORS,
        healthy & SENSORS,
        250,
        int(battery_v * 1000),
        -1,
        int(round(battery_remaining * 100)),
        0,
        0,
        0,
        0,
        0,
        0,
    )


def global_position(state: VehicleState, home: Home, est_ned_m, time_boot_ms: int):
    """GLOBAL_POSITION_INT from the position estimate (``est_ned_m``, NED about the
    origin ``home``); relative altitude above the origin."""
    lat, lon, alt = home.to_global(est_ned_m)
    vn, ve, vd = state.velocity_ned_ms
    return mav.MAVLink_global_position_int_message(
        time_boot_ms,
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        int(round(alt * 1000)),
        int(round(-est_ned_m[2] * 1000)),
        int(round(vn * 100)),
        int(round(ve * 100)),
        int(round(vd * 100)),
        int(round(state.yaw_deg * 100)) % 36000,
    )


def attitude(
    state: VehicleState, wind_ned_ms, lim: MulticopterLimits, time_boot_ms: int
):
    roll, pitch = attitude_deg(state, wind_ned_ms, lim)
    yaw = math.radians(((state.yaw_deg + 180.0) % 360.0) - 180.0)
    return mav.MAVLink_attitude_message(
        time_boot_ms, math.radians(roll), math.radians(pitch), yaw, 0.0, 0.0, 0.0
    )


def gps_raw(gps: GpsReading, home: Home, time_usec: int):
    lat, lon, alt = home.to_global(gps.position_ned_m)
    eph = int(gps.eph_m * 100)
    return mav.MAVLink_gps_raw_int_message(
        time_usec,
        gps.fix_type,
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        int(round(alt * 1000)),
        eph,
        eph,
        0,
        0,
        gps.satellites,
    )


def extended_sys_state(state: VehicleState, mode: FlightMode):
    if state.on_ground:
        landed = mav.MAV_LANDED_STATE_ON_GROUND
    elif mode is FlightMode.TAKEOFF:
        landed = mav.MAV_LANDED_STATE_TAKEOFF
    elif mode is FlightMode.LAND:
        landed = mav.MAV_LANDED_STATE_LANDING
    else:
        landed = mav.MAV_LANDED_STATE_IN_AIR
    return mav.MAVLink_extended_sys_state_message(mav.MAV_VTOL_STATE_MC, landed)


def home_position(origin: Home, home_ned_m, time_usec: int):
    """HOME_POSITION: home (set at arming) in WGS84 and in the local NED frame."""
    lat, lon, alt = origin.to_global(home_ned_m)
    return mav.MAVLink_home_position_message(
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        int(round(alt * 1000)),
        *(float(x) for x in home_ned_m),
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        time_usec,
    )


def local_position(state: VehicleState, est_ned_m, time_boot_ms: int):
    """LOCAL_POSITION_NED: the estimate about the NED origin (home on the ground)."""
    return mav.MAVLink_local_position_ned_message(
        time_boot_ms, *(float(x) for x in est_ned_m), *state.velocity_ned_ms
    )


def attitude_quaternion(
    state: VehicleState, wind_ned_ms, lim: MulticopterLimits, time_boot_ms: int
):
    roll, pitch = (math.radians(a) for a in attitude_deg(state, wind_ned_ms, lim))
    yaw = math.radians(state.yaw_deg)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q = (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )
    return mav.MAVLink_attitude_quaternion_message(
        time_boot_ms, *q, 0.0, 0.0, 0.0, [0.0, 0.0, 0.0, 0.0]
    )


CELLS = 4  # a 4S pack


def cell_voltage(remaining: float) -> float:
    """A LiPo cell's resting voltage by charge left (3.5 V empty, 4.2 V full)."""
    r = min(max(remaining, 0.0), 1.0)
    return 3.5 + 0.55 * r + 0.15 * r**3


def battery_status(remaining: float, current_a: float, used_wh: float):
    cell_mv = int(round(cell_voltage(remaining) * 1000))
    return mav.MAVLink_battery_status_message(
        0,
        mav.MAV_BATTERY_FUNCTION_ALL,
        mav.MAV_BATTERY_TYPE_LIPO,
        2500,  # cdegC
        [cell_mv] * CELLS + [65535] * 6,
        int(round(current_a * 100)),
        -1,
        int(round(used_wh * 36)),  # hJ
        int(round(remaining * 100)),
        0,
        mav.MAV_BATTERY_CHARGE_STATE_OK,
        [0, 0, 0, 0],
        0,
        0,
    )


def system_time(time_unix_usec: int, time_boot_ms: int):
    return mav.MAVLink_system_time_message(time_unix_usec, time_boot_ms)


def vfr_hud(state: VehicleState, est_ned_m, home: Home, wind_ned_ms, throttle: int):
    vn, ve, vd = state.velocity_ned_ms
    air = math.hypot(vn - wind_ned_ms[0], ve - wind_ned_ms[1])
    return mav.MAVLink_vfr_hud_message(
        air,
        math.hypot(vn, ve),
        int(round(state.yaw_deg)) % 360,
        throttle,
        home.alt_amsl_m - float(est_ned_m[2]),
        -vd,
    )


def statustext(severity: int, text: str):
    return mav.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0)


# What this autopilot declares it speaks (AUTOPILOT_VERSION.capabilities)
CAPABILITIES = (
    mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
PX4_VERSION = (1, 15, 0)


ARDUPILOT_CAPABILITIES = (
    CAPABILITIES & ~mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
) | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
ARDUCOPTER_VERSION = (4, 5, 7)


def autopilot_version(uid: int, autopilot: str = "px4"):
    ardu = autopilot == "ardupilot"
    major, minor, patch = ARDUCOPTER_VERSION if ardu else PX4_VERSION
    sw = (major << 24) | (minor << 16) | (patch << 8) | 255  # 255: a release
    return mav.MAVLink_autopilot_version_message(
        ARDUPILOT_CAPABILITIES if ardu else CAPABILITIES,
        sw,
        sw,
        0,
        0,
        [0] * 8,
        [0] * 8,
        [0] * 8,
        0x1209 if ardu else 0x26AC,  # vendor and product ids of the SITLs
        0x5740 if ardu else 0x0010,
        uid,
        [0] * 18,
    )


def mission_current(seq: int, total: int, state: int):
    return mav.MAVLink_mission_current_message(seq, total, state, 0)


def ekf_status_report():
    """ArduPilot's EKF_STATUS_REPORT as a GPS-aided ArduCopter without a rangefinder
    sends it: attitude, velocities, horizontal (relative, absolute, predicted) and
    vertical position good; no terrain height, not in constant-position mode."""
    from pymavlink.dialects.v20 import ardupilotmega as apm

    return apm.MAVLink_ekf_status_report_message(
        0x33F, 0.02, 0.03, 0.02, 0.05, 0.0, 0.0
    )
