"""The camera's and gimbal's MAVLink messages (camera protocol, gimbal protocol v2),
encoded from what `sitl.camera_component` knows. Pure: no state, no sockets."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

COMPID = mav.MAV_COMP_ID_CAMERA  # 100
PITCH_RANGE_DEG = (-90.0, 20.0)  # a survey gimbal's pitch travel: nadir to 20° up


def _q(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def camera_information(t_ms: int, c):
    """CAMERA_INFORMATION of the intrinsics ``c`` (focal_mm, sensor, pixels)."""
    return mav.MAVLink_camera_information_message(
        t_ms,
        list(b"maize-survey".ljust(32, b"\0")),
        list(b"SimCam 1".ljust(32, b"\0")),
        1,
        c.focal_mm,
        c.sensor_w_mm,
        c.sensor_h_mm,
        c.width_px,
        c.height_px,
        0,
        mav.CAMERA_CAP_FLAGS_CAPTURE_VIDEO,
        0,
        b"",
        COMPID,
        0,
    )


def camera_settings(t_ms: int):
    return mav.MAVLink_camera_settings_message(
        t_ms, mav.CAMERA_MODE_VIDEO, 1.0, math.nan, 0
    )


def storage_information(t_ms: int):
    return mav.MAVLink_storage_information_message(
        t_ms,
        1,
        1,
        mav.STORAGE_STATUS_READY,
        65536.0,
        0.0,
        65536.0,
        90.0,
        60.0,
        mav.STORAGE_TYPE_MICROSD,
        b"SD",
        0,
    )


def capture_status(t_ms: int, recording: bool, recording_ms: int):
    return mav.MAVLink_camera_capture_status_message(
        t_ms, 0, 1 if recording else 0, 0.0, recording_ms, 65536.0, 0, 0
    )


def gimbal_device_information(t_ms: int):
    lo, hi = (math.radians(a) for a in PITCH_RANGE_DEG)
    flags = (
        mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_PITCH_AXIS
        | mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_YAW_AXIS
        | mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_YAW_FOLLOW
    )
    return mav.MAVLink_gimbal_device_information_message(
        t_ms,
        b"maize-survey",
        b"SimGimbal 1",
        b"",
        1,
        1,
        100,
        flags,
        0,
        0.0,
        0.0,
        lo,
        hi,
        -math.pi,
        math.pi,
        0,
        0,
    )


def gimbal_manager_information(t_ms: int):
    flags = (
        mav.GIMBAL_MANAGER_CAP_FLAGS_HAS_PITCH_AXIS
        | mav.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_AXIS
        | mav.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_FOLLOW
        | mav.GIMBAL_MANAGER_CAP_FLAGS_CAN_POINT_LOCATION_GLOBAL
    )
    lo, hi = (math.radians(a) for a in PITCH_RANGE_DEG)
    return mav.MAVLink_gimbal_manager_information_message(
        t_ms, flags, COMPID, 0.0, 0.0, lo, hi, -math.pi, math.pi
    )


def attitude_status(t_ms: int, pitch_deg: float, yaw_deg: float, device_id: int):
    """GIMBAL_DEVICE_ATTITUDE_STATUS; ``device_id`` 0: the camera component itself."""
    return mav.MAVLink_gimbal_device_attitude_status_message(
        0,
        0,
        t_ms,
        mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME,
        _q(0.0, math.radians(pitch_deg), math.radians(yaw_deg)),
        0.0,
        0.0,
        0.0,
        0,
        math.nan,
        math.nan,
        device_id,
    )


def manager_status(t_ms: int, primary: tuple[int, int]):
    return mav.MAVLink_gimbal_manager_status_message(
        t_ms, mav.GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME, COMPID, *primary, 0, 0
    )
