"""Command judgement as PX4 acknowledges: arming checks, takeoff, modes, ROI, orbit."""

import math

from pymavlink.dialects.v20 import common as mav

from sitl.commands import FORCE_DISARM, VehicleStatus, command_params, judge
from sitl.modes import FlightMode

NAN = float("nan")
READY = VehicleStatus(
    armed=False,
    on_ground=True,
    healthy=True,
    gps_fix=True,
    mode=FlightMode.HOLD,
    mission_items=0,
)
FLYING = VehicleStatus(
    armed=True,
    on_ground=False,
    healthy=True,
    gps_fix=True,
    mode=FlightMode.HOLD,
    mission_items=3,
)


def p(*v):
    return tuple(v) + (0.0,) * (7 - len(v))


def test_arm_needs_the_preflight_checks():
    assert judge(mav.MAV_CMD_COMPONENT_ARM_DISARM, p(1), READY)[1].kind == "arm"
    for bad in (dict(healthy=False), dict(gps_fix=False)):
        status = VehicleStatus(**{**READY.__dict__, **bad})
        assert judge(mav.MAV_CMD_COMPONENT_ARM_DISARM, p(1), status) == (
            mav.MAV_RESULT_DENIED,
            None,
        )


def test_disarm_in_the_air_only_when_forced():
    assert (
        judge(mav.MAV_CMD_COMPONENT_ARM_DISARM, p(0), FLYING)[0]
        == mav.MAV_RESULT_DENIED
    )
    res, act = judge(mav.MAV_CMD_COMPONENT_ARM_DISARM, p(0, FORCE_DISARM), FLYING)
    assert res == mav.MAV_RESULT_ACCEPTED and act.kind == "disarm"


def test_takeoff_waits_for_arming_and_takes_its_altitude():
    assert (
        judge(mav.MAV_CMD_NAV_TAKEOFF, p(0, 0, 0, NAN, NAN, NAN, NAN), READY)[0]
        == mav.MAV_RESULT_TEMPORARILY_REJECTED
    )
    armed = VehicleStatus(**{**READY.__dict__, "armed": True})
    _, act = judge(mav.MAV_CMD_NAV_TAKEOFF, p(0, 0, 0, NAN, NAN, NAN, 260.0), armed)
    assert act.kind == "takeoff" and act.params["alt_amsl_m"] == 260.0
    _, act = judge(mav.MAV_CMD_NAV_TAKEOFF, p(0, 0, 0, NAN, NAN, NAN, NAN), armed)
    assert act.params["alt_amsl_m"] is None  # MIS_TAKEOFF_ALT then


def test_set_mode_decodes_px4_modes_and_needs_a_mission():
    res, act = judge(mav.MAV_CMD_DO_SET_MODE, p(1, 4, 4), FLYING)
    assert res == mav.MAV_RESULT_ACCEPTED and act.params["mode"] is FlightMode.MISSION
    empty = VehicleStatus(**{**FLYING.__dict__, "mission_items": 0})
    assert judge(mav.MAV_CMD_DO_SET_MODE, p(1, 4, 4), empty)[0] == mav.MAV_RESULT_DENIED
    assert (
        judge(mav.MAV_CMD_DO_SET_MODE, p(1, 99, 0), FLYING)[0]
        == mav.MAV_RESULT_UNSUPPORTED
    )
    assert (
        judge(mav.MAV_CMD_DO_SET_MODE, p(1, 4, 5), FLYING)[1].params["mode"]
        is FlightMode.RETURN
    )


def test_orbit_and_roi_and_refused_commands():
    res, act = judge(mav.MAV_CMD_DO_ORBIT, p(15, 3, 0, NAN, 38.94, -92.32, 260), FLYING)
    assert res == mav.MAV_RESULT_ACCEPTED and act.params["radius_m"] == 15
    assert judge(mav.MAV_CMD_DO_ORBIT, p(15, 3), READY)[0] == mav.MAV_RESULT_DENIED
    _, act = judge(
        mav.MAV_CMD_DO_SET_ROI_LOCATION, p(0, 0, 0, 0, 38.94, -92.32, 240), FLYING
    )
    assert act.kind == "roi" and act.params["lat_deg"] == 38.94
    refused = frozenset({mav.MAV_CMD_NAV_TAKEOFF})
    assert judge(mav.MAV_CMD_NAV_TAKEOFF, p(), FLYING, refused) == (
        mav.MAV_RESULT_DENIED,
        None,
    )
    assert (
        judge(mav.MAV_CMD_VIDEO_START_CAPTURE, p(), FLYING)[0]
        == mav.MAV_RESULT_UNSUPPORTED
    )


def test_command_int_carries_degrees():
    m = mav.MAVLink_command_int_message(
        1,
        1,
        mav.MAV_FRAME_GLOBAL,
        mav.MAV_CMD_DO_SET_ROI_LOCATION,
        0,
        0,
        0,
        0,
        0,
        0,
        389412000,
        -923190000,
        240.0,
    )
    params = command_params(m)
    assert math.isclose(params[4], 38.9412) and math.isclose(params[5], -92.319)
