"""`survey plot` flown against the project's simulator over real UDP: the whole
survey, and each way it can go wrong ending on the ground with the log intact."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mission.flightlog import read_log
from mission.orbit import LocalFrame
from mission.plot import read_plot
from tests.conftest import free_udp_port, wait_file

EXAMPLE = Path(__file__).resolve().parents[2] / "flightplans" / "example_plot.geojson"


def survey(vehicle, out: Path, *extra) -> subprocess.Popen:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mission",
            "plot",
            str(EXAMPLE),
            "--connect",
            vehicle.url,
            "-o",
            str(out),
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def finish(proc: subprocess.Popen, timeout=120, before: str = "") -> tuple[int, str]:
    out, _ = proc.communicate(timeout=timeout)
    return proc.returncode, before + out


def wait_for_line(proc: subprocess.Popen, text: str, timeout=60.0) -> str:
    """Read the survey's output until a line holds ``text``; what was read."""
    seen = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        line = proc.stdout.readline()
        if not line:
            break
        seen.append(line)
        if text in line:
            return "".join(seen)
    raise AssertionError(f"no {text!r} in the output:\n{''.join(seen)}")


def events(rows) -> list[str]:
    return [e for r in rows if r["event"] for e in r["event"].split("|")]


def from_home(rows, row) -> float:
    f = LocalFrame(float(rows[0]["lat"]), float(rows[0]["lon"]))
    return math.hypot(*f.to_local(float(row["lat"]), float(row["lon"])))


def test_survey_flies_the_orbit_and_lands_at_home(sitl_vehicle, tmp_path):
    """Exit 0; a log at 10 Hz of vehicle time with every event; the ring flown around
    the plot centre with the nose on it; landed at home."""
    v = sitl_vehicle("--wind", "3,270,1", "--seed", "2")
    code, out = finish(survey(v, tmp_path))
    assert code == 0, out
    assert "survey flown" in out
    rows = read_log(tmp_path / "flight.csv")
    ev = events(rows)
    for e in (
        "arm",
        "takeoff",
        "video_start",
        "orbit_start",
        "orbit_end",
        "video_stop",
        "return",
        "landed",
    ):
        assert e in ev, (e, ev)
    t = [int(r["time_boot_ms"]) for r in rows]
    dt = [b - a for a, b in zip(t, t[1:])]
    assert max(dt) <= 200 and sorted(dt)[len(dt) // 2] <= 100  # >= 5 Hz, 10 Hz typical
    assert all(r["time_utc"].startswith("2027-01-01") for r in rows)  # vehicle time
    i0 = next(i for i, r in enumerate(rows) if "orbit_start" in r["event"])
    # events land on the first sample after the vehicle reports them (at 10x, a
    # few samples): the last ring leg's end is left out of the heading check
    i1 = next(i for i, r in enumerate(rows) if "orbit_end" in r["event"]) - 5
    assert i1 - i0 > 150
    c = LocalFrame(*read_plot(EXAMPLE).centre_lat_lon_deg)
    radii, errs = [], []
    for r in rows[i0:i1]:
        e, n = c.to_local(float(r["lat"]), float(r["lon"]))
        radii.append(math.hypot(e, n))
        to_centre = math.degrees(math.atan2(-e, -n)) % 360
        errs.append(abs((float(r["yaw"]) - to_centre + 180) % 360 - 180))
    assert max(radii) - min(radii) < 3.0 and max(errs) < 10.0
    swept = 0.0
    ang = [
        math.atan2(*reversed(c.to_local(float(r["lat"]), float(r["lon"]))))
        for r in rows[i0:i1]
    ]
    swept = sum(
        (b - a + math.pi) % (2 * math.pi) - math.pi for a, b in zip(ang, ang[1:])
    )
    assert abs(swept) > 2 * math.pi * 0.9
    assert from_home(rows, rows[-1]) < 1.0 and float(rows[-1]["alt_rel"]) < 0.2
    assert all(rows[k]["gimbal_pitch"] for k in range(i0, i1))
    assert (tmp_path / "flight.plan").exists() and (tmp_path / "plot.geojson").exists()


@pytest.mark.parametrize(
    "sig, stops", [(signal.SIGINT, 1), (signal.SIGTERM, 1), (signal.SIGINT, 2)]
)
def test_ctrl_c_returns_and_a_second_lands(sitl_vehicle, tmp_path, sig, stops):
    """Ctrl-C (or SIGTERM) in the orbit: return; a second one: land where it is."""
    v = sitl_vehicle()
    proc = survey(v, tmp_path)
    log = tmp_path / "flight.csv"
    seen = wait_for_line(proc, "orbit started")
    proc.send_signal(sig)
    if stops == 2:
        seen += wait_for_line(proc, "stop asked")
        proc.send_signal(sig)
    code, out = finish(proc, before=seen)
    assert code == 3, out
    rows = read_log(log)
    ev = events(rows)
    assert "fault:user_abort" in ev and "landed" in ev
    assert ("fault:user_land" in ev) == (stops == 2)
    d = from_home(rows, rows[-1])
    assert (d < 1.0) if stops == 1 else (d > 5.0)
    assert not any("orbit_end" in e for e in ev)


@pytest.mark.parametrize(
    "fault, speedup, expect, home",
    [
        ("link-loss@arm+18:30", 4, "fault:link_lost", True),
        ("battery@arm+20:22", 10, "fault:battery_reserve", True),
        ("gps-loss@arm+20", 10, "fault:gps_lost", False),
    ],
)
def test_failsafes_end_on_the_ground(
    sitl_vehicle, tmp_path, fault, speedup, expect, home
):
    """Link lost (the vehicle returns on its own), battery under the reserve (we
    return), GPS lost (the vehicle lands): exit 3, landed, the log intact."""
    v = sitl_vehicle("--fault", fault, speedup=speedup)
    code, out = finish(survey(v, tmp_path), timeout=180)
    assert code == 3, out
    rows = read_log(tmp_path / "flight.csv")
    ev = events(rows)
    assert expect in ev and "landed" in ev, ev
    assert (from_home(rows, rows[-1]) < 1.5) == home
    if "link" in fault:
        assert "link_back" in ev and "link lost" in out and "its failsafe" in out


@pytest.mark.parametrize(
    "fault, words",
    [("reject:ARM", "arm refused"), ("mission-upload-fail", "mission upload refused")],
)
def test_refusals_never_arm(sitl_vehicle, tmp_path, fault, words):
    v = sitl_vehicle("--fault", fault)
    code, out = finish(survey(v, tmp_path))
    assert code == 3 and words in out and "not armed" in out, out
    ev = events(read_log(tmp_path / "flight.csv"))
    assert "takeoff" not in ev and "arm" not in ev


def test_no_vehicle_and_bad_input_are_user_errors(tmp_path):
    port = free_udp_port()
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "mission",
            "plot",
            str(EXAMPLE),
            "--connect",
            f"udpin://127.0.0.1:{port}",
            "--connect-timeout",
            "2",
            "-o",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "no vehicle answered" in r.stderr
    assert "Traceback" not in r.stderr
    bad = tmp_path / "bad.geojson"
    bad.write_text('{"type": "Feature", "geometry": {"type": "Point"}}')
    for args in (
        ["plot", str(bad), "-o", str(tmp_path)],
        ["plot", str(EXAMPLE), "--connect", "tcp:nowhere", "-o", str(tmp_path)],
        ["plan", str(EXAMPLE), "--margin", "0.7"],
    ):
        r = subprocess.run(
            [sys.executable, "-m", "mission", *args],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 2 and r.stderr.startswith("survey: error:"), r.stderr


def test_the_same_survey_flies_an_ardupilot(sitl_vehicle, tmp_path):
    """Against the ArduCopter personality (silent until asked, item 0 as home, GUIDED
    takeoff, ArduCopter's parameters): the same command flies the whole survey."""
    v = sitl_vehicle("--autopilot", "ardupilot")
    code, out = finish(survey(v, tmp_path))
    assert code == 0, out
    assert "connected: ardupilot" in out and "survey flown" in out
    rows = read_log(tmp_path / "flight.csv")
    ev = events(rows)
    for e in ("arm", "video_start", "orbit_start", "orbit_end", "video_stop", "landed"):
        assert e in ev, (e, ev)
    assert from_home(rows, rows[-1]) < 1.5
    assert "return altitude set to" in out  # RTL_ALT, an integer in centimetres


def test_survey_with_the_camera_leaves_video_and_truth_on_the_card(
    sitl_vehicle, tmp_path
):
    """`survey plot` over the simulated field: the SD card then holds the video the
    mission started and stopped, and the field's truth; truth plants projected
    through the logged pose and the camera model land on plant-coloured pixels."""
    import json

    import cv2
    import numpy as np

    from sitl.camera import Intrinsics, Pose
    from tests.sitl.test_camera import _green, project

    sd = tmp_path / "sd"
    v = sitl_vehicle(
        "--plot",
        str(EXAMPLE),
        "--sd-card",
        str(sd),
        "--fps",
        "5",
        "--frame-size",
        "320x180",
    )
    code, out = finish(survey(v, tmp_path / "survey"))
    assert code == 0, out
    assert "camera: the vehicle's own (SimCam 1" in out
    video = wait_file(sd / "DCIM" / "100MEDIA" / "VID_0001.MP4", 120)
    rows = read_log(tmp_path / "survey" / "flight.csv")
    t_ms = np.array([int(r["time_boot_ms"]) for r in rows])
    start = next(int(r["time_boot_ms"]) for r in rows if "video_start" in r["event"])
    stop = next(int(r["time_boot_ms"]) for r in rows if "video_stop" in r["event"])
    cap = cv2.VideoCapture(str(video))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    assert abs(n - (stop - start) / 1000 * 5) <= 3
    plot = read_plot(EXAMPLE)
    frame = LocalFrame(*plot.centre_lat_lon_deg)
    truth = json.loads((sd / "truth" / "truth.geojson").read_text())["features"]
    assert len(truth) > 500
    plants = []
    for f in truth:
        lon, lat = f["geometry"]["coordinates"]
        plants.append((*frame.to_local(lat, lon), 0.8 * f["properties"]["height_m"]))
    plants = np.array(plants)
    a = math.radians(plot.row_azimuth_deg)
    beside = plants + 9.0 * np.array([math.cos(a), -math.sin(a), 0.0])
    intr = Intrinsics(320, 180)
    on, off = [], []
    ring0 = next(int(r["time_boot_ms"]) for r in rows if "orbit_start" in r["event"])
    k0 = math.ceil((ring0 - start) / 1000 * 5)  # on the ring: the gimbal has settled
    for k in range(k0, n, max(1, (n - k0) // 8)):
        cap.set(cv2.CAP_PROP_POS_FRAMES, k)
        ok, img = cap.read()
        assert ok
        tk = start + 1000.0 * k / 5
        col = {}
        for c in ("lat", "lon", "alt_rel", "gimbal_pitch"):  # gimbal: from the start
            have = [(t, float(r[c])) for t, r in zip(t_ms, rows) if r[c] != ""]
            col[c] = np.interp(tk, [h[0] for h in have], [h[1] for h in have])
        yaws = np.unwrap(np.radians([float(r["yaw"]) for r in rows]))
        yaw = math.degrees(np.interp(tk, t_ms, yaws)) % 360
        e, nn = frame.to_local(col["lat"], col["lon"])
        pose = Pose((e, nn, col["alt_rel"]), yaw, col["gimbal_pitch"])
        uv, vis = project(intr, pose, plants)
        on.append(_green(img, uv[vis]).mean())
        uv, vis = project(intr, pose, beside)
        off.append(_green(img, uv[vis]).mean())
    assert np.mean(on) > 0.85 and np.mean(off) < 0.15, (on, off)
