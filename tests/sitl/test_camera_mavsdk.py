"""The camera and gimbal as MAVSDK's plugins see them, and the video they record
into the simulated SD card."""

from __future__ import annotations

import asyncio
import csv
from pathlib import Path

import cv2
import pytest
from mavsdk.asyncio.plugins.camera import CameraAsync
from mavsdk.asyncio.plugins.gimbal import GimbalAsync
from mavsdk.plugins.gimbal import ControlMode, GimbalMode, SendMode

from tests.conftest import wait_file
from tests.mavsdk_client import Ground

EXAMPLE = Path(__file__).resolve().parents[2] / "flightplans" / "example_plot.geojson"


async def first(agen, pred, timeout_s):
    async def run():
        async for x in agen:
            if pred(x):
                return x

    return await asyncio.wait_for(run(), timeout_s)


def test_camera_and_gimbal_in_mavsdk_and_the_video_on_the_card(sitl_vehicle, tmp_path):
    sd = tmp_path / "sd"
    v = sitl_vehicle(
        "--plot",
        str(EXAMPLE),
        "--sd-card",
        str(sd),
        "--fps",
        "10",
        "--frame-size",
        "320x180",
    )

    async def go():
        async with await Ground.connect(v.url) as g:
            cam = CameraAsync(g.system)
            lst = await first(cam.subscribe_camera_list(), lambda c: c.cameras, 15)
            info = lst.cameras[0]
            assert info.component_id == 100 and info.model_name == "SimCam 1"
            assert (info.horizontal_resolution_px, info.vertical_resolution_px) == (
                320,
                180,
            )
            assert info.focal_length_mm == pytest.approx(4.5)
            gim = GimbalAsync(g.system)
            gl = await first(gim.subscribe_gimbal_list(), lambda x: x.gimbals, 15)
            gid = gl.gimbals[0].gimbal_id
            await gim.take_control(gid, ControlMode.PRIMARY)
            await first(
                gim.subscribe_control_status(),
                lambda c: c.sysid_primary_control == 245,
                10,
            )  # MAVSDK's own
            await gim.set_angles(
                gid, 0.0, -70.0, 0.0, GimbalMode.YAW_FOLLOW, SendMode.ONCE
            )
            att = await first(
                gim.subscribe_attitude(),
                lambda a: abs(a.euler_angle_forward.pitch_deg + 70) < 1.0,
                15,
            )
            assert att.euler_angle_forward.pitch_deg == pytest.approx(-70, abs=1.0)
            await cam.start_video(100)
            await asyncio.sleep(0.6)  # 6 s of vehicle time at 10x
            await cam.stop_video(100)

    asyncio.run(asyncio.wait_for(go(), 90))
    video = wait_file(sd / "DCIM" / "100MEDIA" / "VID_0001.MP4")
    cap = cv2.VideoCapture(str(video))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    assert (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (
        320,
        180,
    )
    assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(10.0)
    frames = 0
    while cap.read()[0]:
        frames += 1
    with open(sd / "truth" / "VID_0001.poses.csv") as f:
        poses = list(csv.DictReader(f))
    assert frames == n == len(poses) and 40 <= n <= 90  # about 6 s at 10 fps
    t = [float(p["vehicle_time_s"]) for p in poses]
    assert (t[-1] - t[0]) / (len(t) - 1) == pytest.approx(0.1, rel=1e-3)
    assert float(poses[0]["pitch_deg"]) == pytest.approx(-70, abs=1.0)
    assert (sd / "truth" / "truth.csv").exists() and (
        sd / "truth" / "truth.geojson"
    ).exists()
