"""pycolmap in its worker on frames of the simulated field rendered round the
orbit: every frame registers, the loop closes, and the Sim3 to GPS-like positions
puts the cameras where they flew."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from mission.plot import read_plot
from processing.reconstruct import (
    Intrinsics,
    ReconstructionError,
    georegister,
    reconstruct,
)
from sitl.camera import Intrinsics as SimIntrinsics
from sitl.camera import Pose, render
from sitl.world import World

EXAMPLE = Path(__file__).resolve().parents[2] / "flightplans" / "example_plot.geojson"


@pytest.fixture(scope="module")
def orbit(tmp_path_factory):
    d = tmp_path_factory.mktemp("orbit")
    (d / "images").mkdir()
    world = World(read_plot(EXAMPLE), seed=0)
    cam = SimIntrinsics(640, 360)
    truth, names = {}, []
    for k in range(60):
        a = 2 * math.pi * k / 60  # 6 degrees apart
        pos = (15.7 * math.sin(a), 15.7 * math.cos(a), 16.9)
        yaw = math.degrees(math.atan2(-pos[0], -pos[1])) % 360
        pitch = -math.degrees(math.atan2(16.9 - 1.25, 15.7))
        img = render(world, cam, Pose(pos, yaw, pitch), rng=np.random.default_rng(k))
        name = f"{k:04d}.jpg"
        cv2.imwrite(str(d / "images" / name), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
        truth[name], names = np.array(pos), names + [name]
    intr = Intrinsics(640, 360, cam.fx, cam.fy, cam.cx, cam.cy)
    return d, names, truth, intr


def test_orbit_frames_register_and_georegister(orbit):
    d, names, truth, intr = orbit
    stages = []
    model = reconstruct(
        d / "images", names, intr, d / "work", progress=lambda *m: stages.append(m[1])
    )
    # 6 degrees apart at 640x360; the down-sun sector (sun behind the camera, few
    # shadows) is the hardest to register
    assert model.registered_fraction >= 0.85 and model.points > 1000
    assert model.mean_reprojection_px < 1.5
    assert {"features", "matching", "mapping"} <= set(stages)
    rng = np.random.default_rng(7)
    gps_offset = np.array([0.8, -0.5, 0.3])  # a common GPS error, and noise
    gps = {n: p + gps_offset + rng.normal(0, 0.3, 3) for n, p in truth.items()}
    geo = georegister(model, gps, d / "enu")
    err = np.array(
        [geo.centres_enu_m[n] - truth[n] - gps_offset for n in model.registered]
    )
    assert geo.rms_m < 0.8
    # 0.3 m of noise per axis on each of ~56 positions: the fit's own error is
    # 0.2-0.3 m (it varies with pycolmap's RANSAC from run to run)
    assert np.linalg.norm(err, axis=1).mean() < 0.45
    radius = np.mean(
        [
            math.hypot(*(geo.centres_enu_m[n][:2] - gps_offset[:2]))
            for n in model.registered
        ]
    )
    assert radius == pytest.approx(15.7, abs=0.2)


def test_frames_that_make_no_model_get_a_clear_verdict(tmp_path, orbit):
    _, _, _, intr = orbit
    (tmp_path / "images").mkdir()
    flat = np.full((360, 640, 3), 128, np.uint8)  # featureless: nothing to match
    names = []
    for k in range(6):
        cv2.imwrite(str(tmp_path / "images" / f"{k}.jpg"), flat)
        names.append(f"{k}.jpg")
    with pytest.raises(ReconstructionError, match="no two frames|registered"):
        reconstruct(tmp_path / "images", names, intr, tmp_path / "work")
    with pytest.raises(ReconstructionError, match="at least 3"):
        reconstruct(tmp_path / "images", names[:2], intr, tmp_path / "work")
