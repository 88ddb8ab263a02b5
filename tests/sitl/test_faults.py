"""--fault specs: parsed, checked, and active when they should be."""

import pytest
from pymavlink.dialects.v20 import common as mav

from sitl.faults import FaultError, Faults, parse_fault


def test_timed_faults_and_their_windows():
    f = Faults.parse(
        ["gps-loss@30", "link-loss@40:20", "gust@5:10:8", "battery-low@12.5"]
    )
    assert f.active("gps-loss", 29.9) is None and f.active("gps-loss", 30.0)
    assert f.active("link-loss", 39.9) is None and f.active("link-loss", 59.9)
    assert f.active("link-loss", 60.0) is None
    assert f.active("gust", 7.0).value == 8.0
    assert f.active("battery-low", 12.5) and not f.upload_fails
    assert Faults.parse(["battery@10:22"]).active("battery", 11).value == 22.0
    rel = Faults.parse(["gps-loss@arm+20", "link-loss@arm+5:10"])
    assert rel.active("gps-loss", 100.0) is None  # never armed: never falls
    assert rel.active("gps-loss", 49.9, 30.0) is None and rel.active(
        "gps-loss", 50, 30.0
    )
    assert rel.active("link-loss", 36.0, 30.0) and not rel.active(
        "link-loss", 46.0, 30.0
    )


def test_reject_by_short_name_full_name_or_number():
    f = Faults.parse(["reject:ARM", "reject:MAV_CMD_NAV_TAKEOFF", "reject:21"])
    arm = mav.MAV_CMD_COMPONENT_ARM_DISARM
    assert f.rejects(arm, 1.0) and not f.rejects(arm, 0.0)  # disarming still works
    assert f.rejects(mav.MAV_CMD_NAV_TAKEOFF, float("nan"))
    assert f.rejects(mav.MAV_CMD_NAV_LAND, 0.0)
    assert not f.rejects(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0)
    assert Faults.parse(["mission-upload-fail"]).upload_fails


@pytest.mark.parametrize(
    "spec, words",
    [
        ("gps-loss", "unknown fault"),
        ("link-loss@10", "needs a duration"),
        ("gps-loss@ten", "not a number"),
        ("gps-loss@-3", "must not be negative"),
        ("battery-low@3:4", "takes a time only"),
        ("reject:FLY_TO_MOON", "no such MAVLink command"),
        ("wind@3", "unknown fault"),
        ("battery@3", "needs a level"),
        ("battery@3:120", "0..100"),
    ],
)
def test_bad_specs_say_what_is_wrong(spec, words):
    with pytest.raises(FaultError, match=words):
        parse_fault(spec)
