"""`survey plot` against the stock ArduCopter SITL (ArduPilot's own binary, its
default copter parameters) at --speedup 10: the whole survey, and its failsafes
raised through ArduCopter's own parameters, each ending landed and disarmed."""

from __future__ import annotations

import json
import math
import re
import signal

import pytest

from mission.flightlog import read_log
from mission.orbit import LocalFrame
from mission.plot import read_plot
from tests.mission.test_survey_flight import (
    EXAMPLE,
    events,
    finish,
    from_home,
    survey,
    wait_for_line,
)
from tests.stock_arducopter import ArduCopter, CuttableLink

pytestmark = pytest.mark.slow

# MAVSDK's ground station heartbeats at 1 Hz of wall time: at --speedup 10 that is
# one every 10 s of vehicle time, so the GCS failsafe's timeout (vehicle seconds)
# is set above it; 30 s of vehicle time is 3 s here
GCS_TIMEOUT_AT_10X = 30


def home_near_plot():
    """A launch point 20 m south of the example plot's centre, at 270 m AMSL."""
    lat, lon = read_plot(EXAMPLE).centre_lat_lon_deg
    return lat - 20.0 / 111_320.0, lon, 270.0


@pytest.fixture
def arducopter(tmp_path, request):
    started = []

    def start(params=None):
        ac = ArduCopter(tmp_path / f"ac{len(started)}", home_near_plot(), params)
        started.append(ac)
        return ac

    yield start
    for ac in started:
        ac.stop()
        rep = getattr(request.node, "rep_call", None)
        if rep is not None and rep.failed:
            print(f"--- arducopter log ---\n{ac.log()[-4000:]}")


def ring_seqs(survey_dir) -> list[int]:
    """The ArduPilot sequence numbers of the lead-in and ring waypoints: the
    flown plan's NAV_WAYPOINTs, one up for the home item ArduPilot keeps at 0."""
    items = json.loads((survey_dir / "flight.plan").read_text())["mission"]["items"]
    return [k + 1 for k, it in enumerate(items) if it["command"] == 16]


def heading_errors(rows) -> list[float]:
    """Degrees between the nose and the plot centre over the ring."""
    c = LocalFrame(*read_plot(EXAMPLE).centre_lat_lon_deg)
    i0 = next(i for i, r in enumerate(rows) if "orbit_start" in r["event"])
    i1 = next(i for i, r in enumerate(rows) if "orbit_end" in r["event"])
    errs = []
    for r in rows[i0:i1]:
        e, n = c.to_local(float(r["lat"]), float(r["lon"]))
        to_centre = math.degrees(math.atan2(-e, -n)) % 360
        errs.append(abs((float(r["yaw"]) - to_centre + 180) % 360 - 180))
    return errs


def test_survey_flies_stock_arducopter(arducopter, tmp_path):
    """Exit 0; every ring waypoint reached by ArduCopter's own account; the nose on
    the plot centre within 10°; the log at ≥ 5 Hz in the air; landed at home."""
    ac = arducopter()
    out_dir = tmp_path / "survey"
    code, out = finish(survey(ac, out_dir), timeout=300)
    assert code == 0, out
    assert "connected: ardupilot" in out and "survey flown" in out
    assert "refused" not in out, out
    assert "return altitude set to" in out and "geofence, rally" in out
    assert "no camera on the vehicle" in out  # stock SITL has no camera
    reached = {int(n) for n in re.findall(r"Reached command #(\d+)", out)}
    missing = [s for s in ring_seqs(out_dir) if s not in reached]
    assert not missing, (missing, sorted(reached))
    rows = read_log(out_dir / "flight.csv")
    ev = events(rows)
    for e in (
        "camera:none",
        "arm",
        "takeoff",
        "video_start",
        "orbit_start",
        "orbit_end",
        "video_stop",
        "landed",
    ):
        assert e in ev, (e, ev)
    assert not [e for e in ev if e.startswith("fault:")], ev
    errs = heading_errors(rows)
    assert len(errs) > 100 and max(errs) < 10.0, max(errs)
    t = [int(r["time_boot_ms"]) for r in rows if float(r["alt_rel"]) > 0.5]
    dt = [b - a for a, b in zip(t, t[1:])]
    assert max(dt) <= 200, max(dt)  # ≥ 5 Hz of vehicle time while flying
    assert from_home(rows, rows[-1]) < 3.0 and float(rows[-1]["alt_rel"]) < 0.5


def fly_into_a_fault(vehicle, out_dir, fault, timeout=240) -> tuple[str, list, list]:
    """`survey plot` until the orbit starts, then ``fault()``; the survey must end
    with exit 3, landed, its orbit unfinished. Returns its output, log rows and
    events."""
    proc = survey(vehicle, out_dir)
    seen = wait_for_line(proc, "orbit started", timeout=120)
    fault(proc)
    code, out = finish(proc, timeout=timeout, before=seen)
    assert code == 3, out
    rows = read_log(out_dir / "flight.csv")
    ev = events(rows)
    assert "landed" in ev and "orbit_end" not in ev, ev
    return out, rows, ev


def test_ctrl_c_returns_stock_arducopter_home(arducopter, tmp_path):
    """The farmer's Ctrl-C in the orbit: RTL, landed within 3 m of home, exit 3."""
    ac = arducopter()
    _, rows, ev = fly_into_a_fault(
        ac, tmp_path / "survey", lambda p: p.send_signal(signal.SIGINT)
    )
    assert "fault:user_abort" in ev
    assert from_home(rows, rows[-1]) < 3.0


def test_battery_failsafe_returns_stock_arducopter(arducopter, tmp_path):
    """The battery's voltage drops under BATT_LOW_VOLT in the orbit (SIM_BATT_VOLTAGE)
    with BATT_FS_LOW_ACT set to RTL: ArduCopter returns on its own and lands at
    home; the survey logs it and exits 3."""
    ac = arducopter({"BATT_FS_LOW_ACT": 2})  # 2: RTL
    # under BATT_LOW_VOLT's default 10.5 V
    _, rows, ev = fly_into_a_fault(
        ac, tmp_path / "survey", lambda p: ac.set_param("SIM_BATT_VOLTAGE", 10.2)
    )
    assert "fault:vehicle_return" in ev, ev
    assert any(e.startswith("fault:battery") for e in ev), ev
    assert from_home(rows, rows[-1]) < 3.0


def test_gps_loss_lands_stock_arducopter(arducopter, tmp_path):
    """The GPS switched off in the orbit (SIM_GPS1_ENABLE 0): ArduCopter's EKF
    failsafe lands it where it is; the survey logs the loss, exit 3."""
    ac = arducopter()
    _, rows, ev = fly_into_a_fault(
        ac,
        tmp_path / "survey",
        lambda p: ac.set_param("SIM_GPS1_ENABLE", 0),
        timeout=300,
    )
    assert "fault:gps_lost" in ev, ev
    assert float(rows[-1]["alt_rel"]) < 1.0


def test_link_loss_gcs_failsafe_returns_stock_arducopter(arducopter, tmp_path):
    """The ground link fades in the orbit with ArduCopter's GCS failsafe on (RTL)
    and watching this ground station: the vehicle returns on its own, the survey
    waits the link out, sees it back in RTL, and exits 3 once landed at home."""
    ac = arducopter(
        {
            "FS_GCS_ENABLE": 1,  # 1: RTL
            "FS_GCS_TIMEOUT": GCS_TIMEOUT_AT_10X,
            "MAV_GCS_SYSID": 245,  # MAVSDK's ground station
        }
    )
    link = CuttableLink(ac.port)
    try:
        proc = survey(link, tmp_path / "survey")
        seen = wait_for_line(proc, "orbit started", timeout=120)
        link.cut(5.0)  # wall seconds: 50 s of vehicle time at 10x
        code, out = finish(proc, timeout=240, before=seen)
    finally:
        link.close()
    assert code == 3, out
    assert "GCS failsafe watches system" not in out  # it watches us
    rows = read_log(tmp_path / "survey" / "flight.csv")
    ev = events(rows)
    assert "fault:link_lost" in ev and "link_back" in ev and "landed" in ev, ev
    # the vehicle's mode said it: RTL of its own, not one we sent
    assert "fault:vehicle_return" in ev and "fault:user_abort" not in ev, ev
    assert "orbit_end" not in ev
    assert from_home(rows, rows[-1]) < 3.0


def test_gcs_failsafe_watching_another_station_is_said(arducopter, tmp_path):
    """FS_GCS_ENABLE on but MAV_GCS_SYSID left at 255: the survey says that the
    vehicle would not notice this link's loss, and still flies."""
    ac = arducopter({"FS_GCS_ENABLE": 1, "FS_GCS_TIMEOUT": GCS_TIMEOUT_AT_10X})
    code, out = finish(survey(ac, tmp_path / "survey"), timeout=300)
    assert code == 0, out
    assert "GCS failsafe watches system 255" in out
    ev = events(read_log(tmp_path / "survey" / "flight.csv"))
    assert "gcs_failsafe_elsewhere" in ev


def upload_ack(url: str, items) -> int:
    """Upload ``items`` (command, params) as a mission by the plain MAVLink mission
    protocol, each after a home item at seq 0; the MISSION_ACK type the vehicle
    answers (0 accepted, 7 MAV_MISSION_INVALID_PARAM2, ...)."""
    import time

    from pymavlink import mavutil

    m = mavutil.mavlink_connection(url, source_system=251)
    try:
        t0 = time.monotonic()
        # booted: a heartbeat in standby (ArduPilot's mission store is set up
        # during its boot and answers NO_SPACE before)
        while m.wait_heartbeat(timeout=30).system_status != 3:
            assert time.monotonic() - t0 < 60, "the vehicle never stood by"
        lat, lon, _ = home_near_plot()
        rows = [(16, 0, (0, 0, 0, 0), lat, lon, 0.0)]
        rows += [(cmd, 2, params, 0.0, 0.0, 0.0) for cmd, params in items]
        t0 = time.monotonic()
        m.mav.mission_count_send(1, 1, len(rows), 0)
        while time.monotonic() - t0 < 30:
            r = m.recv_match(
                type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"],
                blocking=True,
                timeout=2,
            )
            if r is None:
                m.mav.mission_count_send(1, 1, len(rows), 0)
                continue
            if r.get_type() == "MISSION_ACK":
                return int(r.type)
            cmd, frame, p, la, lo, alt = rows[r.seq]
            m.mav.mission_item_int_send(
                1, 1, r.seq, frame, cmd, 0, 1, *p, int(la * 1e7), int(lo * 1e7), alt, 0
            )
        raise AssertionError("no MISSION_ACK")
    finally:
        m.close()


NAN = float("nan")
GIMBAL_NAN = (1000, (-45.0, NAN, NAN, NAN))  # PX4 takes it; ArduPilot does not
GIMBAL_OK = (1000, (-45.0, 0.0, 0.0, 0.0))
TAKEOFF_NAN_YAW = (22, (0.0, 0.0, 0.0, NAN))  # NaN yaw: allowed by both


@pytest.mark.parametrize(
    "items, expect",
    [([GIMBAL_NAN], 7), ([GIMBAL_OK, TAKEOFF_NAN_YAW], 0)],
    ids=["gimbal-nan-refused", "finite-accepted"],
)
def test_our_ardupilot_refuses_what_stock_arducopter_refuses(
    arducopter, sitl_vehicle, items, expect
):
    """The same items to the stock binary and to our simulator's ArduCopter
    personality: the same MISSION_ACK from both (7: INVALID_PARAM2); PX4's
    personality takes the NaN gimbal item, as PX4 does."""
    ac = arducopter()
    stock = upload_ack(f"tcp:127.0.0.1:{ac.port}", items)
    ours = sitl_vehicle("--autopilot", "ardupilot")
    sim = upload_ack(f"udpin:127.0.0.1:{ours.port}", items)
    assert stock == sim == expect, (stock, sim)
    px4 = sitl_vehicle()
    assert upload_ack(f"udpin:127.0.0.1:{px4.port}", items) == 0
