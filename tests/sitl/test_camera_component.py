"""The camera component with pymavlink alone: what it answers, how its gimbal
points, when it takes frames (its own clock), and the file it finalizes."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav

from mission.plot import read_plot
from sitl.autopilot import Autopilot, VehicleConfig
from sitl.camera_component import CameraComponent, CameraConfig
from sitl.world import World
from tests.conftest import wait_file
from tests.sitl.test_autopilot import Gcs

EXAMPLE = Path(__file__).resolve().parents[2] / "flightplans" / "example_plot.geojson"


def test_camera_answers_records_on_its_own_clock_and_finalizes(tmp_path):
    ap = Autopilot(VehicleConfig())
    world = World(read_plot(EXAMPLE), 0)
    cfg = CameraConfig(EXAMPLE, tmp_path, 160, 90, fps=10.0, drift_ppm=1000.0)
    cam = CameraComponent(ap, cfg, world.frame)
    g = Gcs(ap)
    try:

        def ask(cmd, *p):
            p = list(p) + [0.0] * (7 - len(p))
            m = g.dec.parse_buffer(
                mav.MAVLink_command_long_message(1, 100, cmd, 0, *p).pack(g.enc)
            )[0]
            return cam.handle(m)

        info = ask(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_CAMERA_INFORMATION)
        assert (
            info[0].result == 0 and info[1].flags & mav.CAMERA_CAP_FLAGS_CAPTURE_VIDEO
        )
        assert (info[1].resolution_h, info[1].focal_length) == (160, 4.5)
        for mid in (260, 261, 262):
            assert ask(mav.MAV_CMD_REQUEST_MESSAGE, mid)[1].id == mid
        assert (
            ask(mav.MAV_CMD_REQUEST_MESSAGE, 280)[0].result
            == mav.MAV_RESULT_UNSUPPORTED
        )
        assert ap.encode(280).gimbal_device_id == 100  # the autopilot is the manager
        # the gimbal holds the autopilot's ROI: 30 m north, on the ground
        lat, lon, alt = ap.cfg.home.to_global((30.0, 0.0, 0.0))
        g.run(6.0)
        g.command(mav.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, lat, lon, alt)
        for _ in range(100):
            ap.step()
            cam.step()
        assert cam.yaw_deg == pytest.approx(
            0.0, abs=0.5
        ) and cam.pitch_deg == pytest.approx(0.0, abs=0.5)
        start = ask(mav.MAV_CMD_VIDEO_START_CAPTURE)
        assert start[0].result == 0 and start[1].video_status == 1
        assert ask(mav.MAV_CMD_VIDEO_START_CAPTURE)[0].result == mav.MAV_RESULT_DENIED
        t0 = ap.time_s
        for _ in range(150):  # 3 s
            ap.step()
            cam.step()
        assert ask(mav.MAV_CMD_VIDEO_STOP_CAPTURE)[0].result == 0
        # latency 0.25 s, then a frame every 0.1 s of a clock 1000 ppm fast
        assert cam.next_frame == math.floor((ap.time_s - t0 - 0.25) * 10 * 1.001) + 1
        assert (
            ask(mav.MAV_CMD_IMAGE_START_CAPTURE)[0].result == mav.MAV_RESULT_UNSUPPORTED
        )
        video = wait_file(tmp_path / "DCIM" / "100MEDIA" / "VID_0001.MP4", 60)
        assert not list(video.parent.glob(".*"))  # no partial file
    finally:
        cam.close()
