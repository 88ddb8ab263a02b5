"""flight.csv: DESIGN's columns, events on their row, on disk within a second."""

import time

from mission.adapter import Telemetry
from mission.flightlog import COLUMNS, FlightLog, read_log


def test_rows_events_and_flushing(tmp_path):
    log = FlightLog(tmp_path / "flight.csv")
    t = Telemetry(
        lat=38.9,
        lon=-92.3,
        alt_amsl=250.0,
        alt_rel=10.0,
        roll=1.0,
        pitch=-2.0,
        yaw=90.0,
        battery_pct=80.0,
        mode="MISSION",
        utc_offset_ms=1_798_761_600_000.0,
    )
    for k in range(12):
        t.time_boot_ms = 1000 + 100 * k
        if k == 3:
            log.event("video_start")
            log.event("orbit_start")
        log.sample(t)
        time.sleep(0.1)
    rows = read_log(tmp_path / "flight.csv")  # not closed yet: flushed by time
    assert tuple(rows[0]) == COLUMNS and len(rows) >= 10
    assert rows[3]["event"] == "video_start|orbit_start"
    assert rows[0]["time_utc"] == "2027-01-01T00:00:01.000Z"
    log.event("landed")
    log.close(t)
    rows = read_log(tmp_path / "flight.csv")
    assert len(rows) == 13 and rows[-1]["event"] == "landed"
    assert rows[0]["gimbal_pitch"] == "" and rows[0]["flight_mode"] == "MISSION"
