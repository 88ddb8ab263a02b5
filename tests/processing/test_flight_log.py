"""flight.csv in: as `survey plot` writes it (the mission's writer), checked,
interpolated; bad logs refused by name and line."""

from __future__ import annotations

import pytest

from mission.adapter import Telemetry
from mission.flightlog import FlightLog
from processing.errors import FlightLogError
from processing.flight_log import covers, read_flight_log


def _log(path, n=60, hz=10, yaw0=350.0):
    log = FlightLog(path)
    t = Telemetry(
        lat=38.9,
        lon=-92.3,
        alt_amsl=250.0,
        alt_rel=10.0,
        roll=0.0,
        pitch=0.0,
        battery_pct=90.0,
        mode="MISSION",
        utc_offset_ms=1.8e12,
    )
    for k in range(n):
        t.time_boot_ms = 10_000 + int(1000 * k / hz)
        t.yaw = (yaw0 + 2.0 * k) % 360
        t.lat = 38.9 + 1e-6 * k
        if k == 10:
            log.event("video_start")
            log.gimbal = (-45.0, float("nan"))
        if k == 50:
            log.event("video_stop")
        log.sample(t)
    log.close()
    return path


def test_reads_interpolates_and_finds_the_video(tmp_path):
    tr = read_flight_log(_log(tmp_path / "flight.csv"))
    assert len(tr.time_s) == 60 and tr.time_s[0] == 10.0
    assert tr.video_windows() == [(pytest.approx(11.0), pytest.approx(15.0))]
    at = tr.at([10.05, 10.45])
    assert at["lat"][0] == pytest.approx(38.9 + 0.5e-6)
    assert at["yaw"][1] == pytest.approx((350 + 9.0) % 360)  # across north, unwrapped
    assert at["gimbal_pitch"][1] != at["gimbal_pitch"][1]  # NaN before video start
    assert tr.at(12.0)["gimbal_pitch"][0] == -45.0
    assert covers(tr, 11.0, 4.0) and not covers(tr, 11.0, 60.0)


@pytest.mark.parametrize(
    "text, words",
    [
        ("", "no samples"),
        ("a,b\n1,2\n", "missing columns"),
        (
            "time_boot_ms,lat,lon,alt_amsl,alt_rel,yaw,event\n0,x,0,0,0,0,\n",
            "row 2: lat",
        ),
        (
            "time_boot_ms,lat,lon,alt_amsl,alt_rel,yaw,event\n"
            "0,0,0,0,0,0,\n100,0,0,0,0,0,\n50,0,0,0,0,0,\n",
            "time goes backwards",
        ),
        (
            "time_boot_ms,lat,lon,alt_amsl,alt_rel,yaw,event\n"
            "0,0,0,0,0,0,\n1000,0,0,0,0,0,\n2000,0,0,0,0,0,\n",
            "under the 5 Hz",
        ),
    ],
)
def test_bad_logs_are_named(tmp_path, text, words):
    p = tmp_path / "flight.csv"
    p.write_text(text)
    with pytest.raises(FlightLogError, match=words):
        read_flight_log(p)


def test_a_log_without_video(tmp_path):
    p = tmp_path / "flight.csv"
    p.write_text(
        "time_boot_ms,lat,lon,alt_amsl,alt_rel,yaw,event\n0,0,0,0,0,0,\n"
        "100,0,0,0,0,0,\n"
    )
    with pytest.raises(FlightLogError, match="no video_start"):
        read_flight_log(p).video_windows()
    with pytest.raises(FlightLogError, match="no such file"):
        read_flight_log(tmp_path / "nope.csv")


def test_video_starts_when_the_camera_says_and_a_bad_report_is_named(tmp_path):
    log = FlightLog(tmp_path / "flight.csv")
    t = Telemetry(
        lat=38.9, lon=-92.3, alt_amsl=250.0, alt_rel=10.0, utc_offset_ms=1.8e12
    )
    for k in range(60):
        t.time_boot_ms = 10_000 + 100 * k
        t.yaw = 2.0 * k
        if k == 10:
            log.event("video_start")  # logged at 11.0 s
        if k == 15:
            log.event("camera_start_ms=11250")  # the camera began at 11.25 s
        if k == 50:
            log.event("video_stop")
        log.sample(t)
    log.close()
    assert read_flight_log(tmp_path / "flight.csv").video_windows()[0] == (11.25, 15.0)
    bad = tmp_path / "bad.csv"
    bad.write_text(
        (tmp_path / "flight.csv")
        .read_text()
        .replace("camera_start_ms=11250", "camera_start_ms=soon")
    )
    with pytest.raises(FlightLogError, match=r"bad\.csv: event 'camera_start_ms=soon'"):
        read_flight_log(bad).video_windows()


def test_flight_date_is_the_utc_date_of_the_first_timed_sample(tmp_path):
    from processing.flight_log import flight_date

    def log(*times):
        p = tmp_path / "flight.csv"
        p.write_text("time_utc,time_boot_ms\n" + "".join(f"{t},1\n" for t in times))
        return p

    assert str(flight_date(log("", "2026-06-20T15:00:00.000Z"))) == "2026-06-20"
    # a time with its zone: the date in UTC, not the local one
    assert str(flight_date(log("2026-06-21T01:30:00+02:00"))) == "2026-06-20"
    assert flight_date(log("2026-13-45T00:00:00Z")) is None
    assert flight_date(log("")) is None
    assert flight_date(tmp_path / "VID_0001.SRT") is None
