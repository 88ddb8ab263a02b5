"""The autopilot's telemetry: each message it streams or is asked for, encoded from
its state now (`sitl.protocol` holds the encoders). Reads the autopilot, changes
nothing."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mav

from sitl import protocol as pr

EPOCH_UNIX_S = 1_798_761_600  # 2027-01-01 UTC: SYSTEM_TIME is simulated time too
EKF_STATUS_REPORT = 193  # ardupilotmega's message, which ArduCopter's takeoff needs


def encode(ap, message_id: int):
    """The message with this id as the vehicle ``ap`` (sitl.autopilot.Autopilot)
    would send it now, or None."""
    s, est = ap.state, ap.estimate
    boot_ms = int(round(s.time_s * 1000))
    usec = int(round(s.time_s * 1e6))
    lim = ap.limits
    ids = mav
    if message_id == ids.MAVLINK_MSG_ID_HEARTBEAT:
        return pr.heartbeat(s, ap.nav.mode, ap.cfg.autopilot)
    if message_id == ids.MAVLINK_MSG_ID_SYS_STATUS:
        rem = ap.battery_remaining
        return pr.sys_status(ap.healthy_bits(), pr.cell_voltage(rem) * pr.CELLS, rem)
    if message_id == ids.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
        return pr.extended_sys_state(s, ap.nav.mode)
    if message_id == ids.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
        return pr.global_position(s, ap.cfg.home, est.position_ned_m, boot_ms)
    if message_id == ids.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        return pr.local_position(s, est.position_ned_m, boot_ms)
    if message_id == ids.MAVLINK_MSG_ID_ATTITUDE:
        return pr.attitude(s, ap.wind_ned, lim, boot_ms)
    if message_id == ids.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
        return pr.attitude_quaternion(s, ap.wind_ned, lim, boot_ms)
    if message_id == ids.MAVLINK_MSG_ID_GPS_RAW_INT:
        return pr.gps_raw(ap.gps_reading, ap.cfg.home, usec)
    if message_id == ids.MAVLINK_MSG_ID_BATTERY_STATUS:
        rem = ap.battery_remaining
        return pr.battery_status(rem, ap.current_a(), s.energy_used_wh)
    if message_id == ids.MAVLINK_MSG_ID_SYSTEM_TIME:
        return pr.system_time(EPOCH_UNIX_S * 10**6 + usec, boot_ms)
    if message_id == ids.MAVLINK_MSG_ID_VFR_HUD:
        thr = 0 if not s.armed else int(min(100, 100 * ap.power_w() / 400))
        return pr.vfr_hud(s, est.position_ned_m, ap.cfg.home, ap.wind_ned, thr)
    if message_id == ids.MAVLINK_MSG_ID_HOME_POSITION:
        if not ap.home_set:
            return None
        return pr.home_position(ap.cfg.home, ap.nav.home_ned_m, usec)
    if message_id == ids.MAVLINK_MSG_ID_MISSION_CURRENT:
        return ap.store.current_message()
    if message_id == ids.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
        return pr.autopilot_version(0x5349544C00000000 + ap.cfg.seed, ap.cfg.autopilot)
    if message_id == EKF_STATUS_REPORT and ap.ardupilot:
        return pr.ekf_status_report()
    if message_id in ap.extra_messages:  # e.g. the gimbal manager's
        return ap.extra_messages[message_id]()
    return None
