"""The simulated world and camera: a seeded field inside the plot, truth files that
agree, and frames in which the truth plants are where the camera model says."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.path import Path as Polygon

from mission.orbit import LocalFrame
from mission.plot import read_plot
from sitl.camera import (
    Intrinsics,
    Look,
    Pose,
    RendererUnavailable,
    camera_rotation,
    render,
)
from sitl.world import World, write_truth

EXAMPLE = Path(__file__).resolve().parents[2] / "flightplans" / "example_plot.geojson"


@pytest.fixture(scope="module")
def world():
    return World(read_plot(EXAMPLE), seed=3)


def test_field_fills_the_plot_from_its_crop_values(world):
    plot = world.plot
    rows = world.truth_rows()
    frame = LocalFrame(*plot.centre_lat_lon_deg)
    ring = np.array(
        [frame.to_local(lat, lon) for lon, lat in plot.boundary_lon_lat_deg]
    )
    a = math.radians(plot.row_azimuth_deg)
    uv = np.array(
        [[math.sin(a), math.cos(a)], [math.cos(a), -math.sin(a)]]
    )  # along, across
    box = ring @ uv.T
    pts = np.array([(r["x"], r["y"]) for r in rows])
    local = pts @ uv.T
    assert (local >= box.min(axis=0) - 0.05).all() and (
        local <= box.max(axis=0) + 0.05
    ).all()
    assert Polygon(ring).contains_points(pts).mean() > 0.97
    assert len({r["row"] for r in rows}) == plot.rows
    heights = [r["height_m"] for r in rows]
    assert (
        max(heights) <= plot.crop_height_m + 1e-9
        and min(heights) > 0.5 * plot.crop_height_m
    )
    # rows run along the plot's azimuth: one row's plants lie on a line at 20 deg
    r0 = np.array([(r["x"], r["y"]) for r in rows if r["row"] == 0])
    az = math.degrees(math.atan2(*(r0[-1] - r0[0]))) % 180
    assert az == pytest.approx(plot.row_azimuth_deg, abs=1.0)
    assert any(r["double_of"] >= 0 for r in rows)


def test_same_seed_same_field(world):
    again = World(read_plot(EXAMPLE), seed=3)
    assert again.truth_rows() == world.truth_rows()
    assert World(read_plot(EXAMPLE), seed=4).truth_rows() != world.truth_rows()


def test_truth_files_agree(world, tmp_path):
    paths = write_truth(world, tmp_path)
    with open(paths["truth_csv"]) as f:
        rows = list(csv.DictReader(f))
    feats = json.loads(paths["truth_geojson"].read_text())["features"]
    assert len(rows) == len(feats) == len(world.field.plants)
    for r, ft in zip(rows, feats):
        p = ft["properties"]
        assert (int(r["plant_id"]), int(r["row"]), int(r["double_of"])) == (
            p["plant_id"],
            p["row"],
            p["double_of"],
        )
        assert float(r["height_m"]) == pytest.approx(p["height_m"], abs=1e-4)
        lon, lat = ft["geometry"]["coordinates"]
        e, n = world.frame.to_local(lat, lon)
        assert (e, n) == pytest.approx((float(r["x"]), float(r["y"])), abs=0.01)


def _green(img_bgr, uv) -> np.ndarray:
    """Plant-coloured: green well above red (grass is greyer, soil is brown)."""
    u = np.clip(uv[:, 0].astype(int), 0, img_bgr.shape[1] - 1)
    v = np.clip(uv[:, 1].astype(int), 0, img_bgr.shape[0] - 1)
    px = img_bgr[v, u].astype(float)
    return px[:, 1] > 1.35 * px[:, 2] + 5


def project(intr: Intrinsics, pose: Pose, pts_enu: np.ndarray):
    R = camera_rotation(pose.yaw_deg, pose.pitch_deg, pose.roll_deg)
    cam = (pts_enu - np.asarray(pose.position_enu_m)) @ R
    uv = intr.project(cam)
    ok = (
        (cam[:, 2] > 0)
        & (uv[:, 0] >= 0)
        & (uv[:, 0] < intr.width_px)
        & (uv[:, 1] >= 0)
        & (uv[:, 1] < intr.height_px)
    )
    return uv, ok


@pytest.mark.parametrize(
    "k1,renderer", [(0.0, "raster"), (-0.08, "raster"), (-0.08, "raycast")]
)
def test_truth_plants_land_on_plant_pixels(world, k1, renderer):
    """From orbit poses, every plant's upper stalk projects through the camera model
    onto plant-coloured pixels, and the same points 6 m off do not (both renderers)."""
    intr = Intrinsics(640, 360, k1=k1)
    tops = np.array(
        [
            world.to_enu(
                (
                    p.base_xyz_m[0] + 0.8 * p.height_m * p.lean_xy[0],
                    p.base_xyz_m[1] + 0.8 * p.height_m * p.lean_xy[1],
                    p.base_xyz_m[2] + 0.8 * p.height_m,
                )
            )
            for p in world.field.plants
        ]
    )
    a = math.radians(world.plot.row_azimuth_deg)
    off = tops + 9.0 * np.array([math.cos(a), -math.sin(a), 0.0])  # beside the plot
    off[:, 2] = 0.0
    for ang in (0, 120, 240):
        a = math.radians(ang)
        pos = (16 * math.sin(a), 16 * math.cos(a), 17.0)
        yaw = math.degrees(math.atan2(-pos[0], -pos[1])) % 360
        pose = Pose(pos, yaw, -math.degrees(math.atan2(17.0 - 1.25, 16.0)))
        img = render(world, intr, pose, renderer=renderer)
        uv, ok = project(intr, pose, tops)
        assert ok.mean() > 0.95
        assert _green(img, uv[ok]).mean() > 0.9
        uv, ok = project(intr, pose, off)
        assert _green(img, uv[ok]).mean() < 0.1


def test_render_is_a_frame_of_the_right_size_with_light_and_shade(world):
    intr = Intrinsics(320, 180)
    img = render(world, intr, Pose((0.0, -20.0, 15.0), 0.0, -35.0))
    assert img.shape == (180, 320, 3) and img.dtype == np.uint8
    assert img.std() > 10  # texture, shadows: not a flat colour


def _orbit_pose(ang_deg: float, yaw_rate_dps: float = 0.0) -> Pose:
    a = math.radians(ang_deg)
    pos = (16 * math.sin(a), 16 * math.cos(a), 17.0)
    yaw = math.degrees(math.atan2(-pos[0], -pos[1])) % 360
    return Pose(pos, yaw, -45.0, yaw_rate_dps=yaw_rate_dps)


def test_the_rasteriser_draws_what_the_ray_caster_draws(world):
    """Without noise, the two renderers agree pixel by pixel on what is plant,
    how bright the frame is and where the shadows fall; only the soil's texture
    hash differs (a few levels of 255)."""
    intr, look = Intrinsics(640, 360), Look(noise_sd=0.0, gain_jitter=0.0)
    for ang in (30, 200):
        pose = _orbit_pose(ang)
        g = render(world, intr, pose, look).astype(float)
        r = render(world, intr, pose, look, renderer="raycast").astype(float)
        plant = [im[..., 1] > 1.35 * im[..., 2] + 5 for im in (g, r)]
        assert (plant[0] == plant[1]).mean() > 0.995
        assert abs(g.mean() - r.mean()) < 2.0
        shade = [(im.mean(axis=2) < 80).mean() for im in (g, r)]
        assert shade[1] > 0.01 and abs(shade[0] - shade[1]) < 0.2 * shade[1]
        assert np.median(np.abs(g - r).mean(axis=2)) < 8


def test_raster_frames_carry_noise_blur_and_the_seed(world):
    intr, pose = Intrinsics(320, 180), _orbit_pose(90)
    rng = np.random.default_rng
    a = render(world, intr, pose, rng=rng(1)).astype(float)
    assert np.array_equal(a, render(world, intr, pose, rng=rng(1)))  # seeded
    b = render(world, intr, pose, rng=rng(2)).astype(float)
    assert 0.5 < np.abs(a - b).mean() < 15  # fresh exposure noise, same scene
    flat = render(world, intr, pose, Look(noise_sd=0.0, gain_jitter=0.0))
    fast = render(
        world,
        intr,
        _orbit_pose(90, yaw_rate_dps=600.0),
        Look(noise_sd=0.0, gain_jitter=0.0),
    )

    def grad(im):
        return np.abs(np.diff(im.astype(float), axis=1)).mean()

    assert grad(fast) < 0.7 * grad(flat)  # a 5-pixel streak along the turn


def test_without_opengl_the_rasteriser_says_what_to_install(world, monkeypatch):
    import moderngl

    def no_gl(*a, **k):
        raise RuntimeError("no EGL display")

    monkeypatch.setattr(moderngl, "create_standalone_context", no_gl)
    fresh = World(read_plot(EXAMPLE), seed=3)
    with pytest.raises(RendererUnavailable, match="libegl1 libegl-mesa0"):
        render(fresh, Intrinsics(64, 36), _orbit_pose(0))
