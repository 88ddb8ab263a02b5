"""Camera and airframe models."""

import math

import pytest
from mavsdk.plugins.camera import Information

from mission.camera import (
    CAMERAS,
    CameraError,
    camera,
    from_camera_information,
    vehicle,
)


def test_presets_have_sane_fields_of_view():
    for c in CAMERAS.values():
        assert 40 < c.hfov_deg < 100 and 25 < c.vfov_deg < c.hfov_deg
        assert c.width_px / c.height_px == pytest.approx(16 / 9, rel=0.01)
    sitl = camera("sitl")
    assert sitl.gsd_m(20.0) == pytest.approx(20.0 * (6.17 / 1280) / 4.5)
    assert sitl.fx_px == pytest.approx(sitl.fy_px, rel=0.01)  # square pixels


def test_model_from_the_vehicles_camera_information():
    mavsdk_info = Information(100, "sim", "SimCam 1", 4.5, 6.17, 3.47, 1280, 720)
    c = from_camera_information(mavsdk_info, fps=25)
    assert (c.name, c.width_px, c.fps) == ("SimCam 1", 1280, 25)
    assert c.hfov_deg == pytest.approx(camera("sitl").hfov_deg)
    raw = {
        "model_name": b"Cam\x00\x00",
        "sensor_size_h": 13.2,
        "sensor_size_v": 8.8,
        "focal_length": 8.8,
        "resolution_h": 5472,
        "resolution_v": 3648,
    }
    assert from_camera_information(raw).name == "Cam"
    with pytest.raises(CameraError):
        from_camera_information({"model_name": "x"})
    with pytest.raises(CameraError):
        from_camera_information({**raw, "focal_length": 0.0})


def test_unknown_names_list_the_known_ones():
    with pytest.raises(CameraError, match="sitl"):
        camera("gopro")
    with pytest.raises(CameraError, match="x500"):
        vehicle("blimp")
    assert math.isfinite(vehicle("x500").battery_wh)
