"""Key frames of an orbit: one per few degrees round it, the sharpest of each bin,
with the pose the log gives at its instant."""

from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest

from mission.adapter import Telemetry
from mission.flightlog import FlightLog
from processing.errors import VideoError
from processing.flight_log import read_flight_log
from processing.frames import select


def _flight(tmp_path, seconds=12.0, fps=10, yaw_rate=30.0):
    """A log whose heading turns yaw_rate deg/s while 'recording', and the video:
    every third frame blurred, so the choice has something to choose."""
    log = FlightLog(tmp_path / "flight.csv")
    t = Telemetry(
        lat=38.9,
        lon=-92.3,
        alt_amsl=257.0,
        alt_rel=17.0,
        roll=0.0,
        pitch=0.0,
        battery_pct=80.0,
        mode="MISSION",
        utc_offset_ms=1.8e12,
    )
    for k in range(int((seconds + 4) * 10)):
        ts = k / 10
        t.time_boot_ms = int(20_000 + 1000 * ts)
        t.yaw = (yaw_rate * max(ts - 1.0, 0.0)) % 360
        if k == 10:
            log.event("video_start")
        if k == int((seconds + 1) * 10):
            log.event("video_stop")
        log.sample(t)
    log.close()
    path = tmp_path / "VID_0001.MP4"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (160, 90))
    rng = np.random.default_rng(1)
    base = (rng.random((90, 160, 3)) * 200 + 20).astype(np.uint8)
    for k in range(int(seconds * fps)):
        img = np.roll(base, k, axis=1)
        if k % 3:
            img = cv2.GaussianBlur(img, (7, 7), 2.5)
        w.write(img)
    w.release()
    return read_flight_log(tmp_path / "flight.csv"), path


def test_one_sharp_frame_per_bin_with_its_pose(tmp_path):
    track, video = _flight(tmp_path)
    keys = select(video, track, tmp_path / "out", spacing_deg=9.0)
    # 12 s at 30 deg/s = 360 deg: 40 bins of 9 deg, 3 frames each, one of them sharp
    assert 38 <= len(keys) <= 41
    assert np.mean([k.index % 3 == 0 for k in keys]) > 0.9  # the sharp ones
    k = keys[10]
    assert k.vehicle_time_s == pytest.approx(21.0 + k.index / 10)
    assert k.yaw == pytest.approx((30.0 * k.index / 10) % 360, abs=0.6)
    assert k.gimbal_pitch != k.gimbal_pitch  # not logged here: NaN, not invented
    with open(tmp_path / "out" / "frames.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(keys) and rows[0]["image"] == keys[0].image
    assert (tmp_path / "out" / "frames" / keys[0].image).exists()


def test_a_video_longer_than_the_recording_is_refused(tmp_path):
    track, video = _flight(tmp_path, seconds=12.0)
    short, _ = (
        _flight(tmp_path / "b", seconds=3.0)
        if (tmp_path / "b").mkdir() is None
        else None
    )
    with pytest.raises(VideoError, match="not this flight's video"):
        select(video, short, tmp_path / "out")


def test_the_lead_in_and_blurred_stretches_give_no_key_frame(tmp_path):
    """The camera films from before the orbit: the lead-in (turning, off the circle)
    is left out where the log marks the orbit, and a stretch blurred in every frame
    (a gust) leaves its bins empty rather than filled with the least bad frame."""
    log = FlightLog(tmp_path / "flight.csv")
    t = Telemetry(
        lat=38.9, lon=-92.3, alt_amsl=257.0, alt_rel=17.0, utc_offset_ms=1.8e12
    )
    for k in range(160):  # 16 s at 10 Hz
        ts = k / 10
        t.time_boot_ms = int(20_000 + 1000 * ts)
        # lead-in: swinging from 100 deg; on the orbit from 3.5 s: 40 deg/s
        t.yaw = (100 - 20 * ts) if ts < 3.5 else (30.0 + 40.0 * (ts - 3.5)) % 360
        for at, name in ((10, "video_start"), (35, "orbit_start"), (125, "orbit_end")):
            if k == at:
                log.event(name)
        if k == 135:
            log.event("video_stop")
        log.sample(t)
    log.close()
    track = read_flight_log(tmp_path / "flight.csv")
    video = tmp_path / "VID_0001.MP4"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10, (160, 90))
    rng = np.random.default_rng(2)
    base = (rng.random((90, 160, 3)) * 200 + 20).astype(np.uint8)
    for k in range(125):
        img = np.roll(base, 2 * k, axis=1)
        if 70 <= k < 80:  # 1 s blurred through
            img = cv2.GaussianBlur(img, (15, 15), 6.0)
        w.write(img)
    w.release()
    keys = select(video, track, tmp_path / "out", spacing_deg=8.0)
    times = np.array([k.vehicle_time_s for k in keys])
    assert times.min() >= 23.5 - 0.5 - 1e-6  # orbit_start 23.5 s, less the pad
    assert times.max() <= 32.5 + 0.5 + 1e-6
    assert not any(70 <= k.index < 80 for k in keys)
    # 10 s on the orbit with the pads at 40 deg/s in 8-degree bins (50), 1 s of
    # them blurred (5)
    assert 42 <= len(keys) <= 46
