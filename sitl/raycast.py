"""The reference renderer: open3d's RaycastingScene casts a primary and a shadow
ray through every pixel (about 10 times slower than `sitl.raster` at 1080p; the
rasteriser is checked against it), with the soil's value-noise texture computed at
each hit in world metres, exposure noise and the motion-blur streak.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.camera_model import (
    OVERCAST_GAIN,
    SKY,
    Intrinsics,
    Look,
    Pose,
    albedo_of,
    camera_rotation,
)
from sitl.world import GRASS, SOIL, World


def _value_noise(x: np.ndarray, y: np.ndarray, cell: float, seed: int) -> np.ndarray:
    """Smooth hash noise in 0..1 on a grid of ``cell`` metres (bilinear)."""
    gx, gy = x / cell, y / cell
    ix, iy = np.floor(gx), np.floor(gy)
    fx, fy = gx - ix, gy - iy

    def h(a, b):
        v = np.sin(a * 127.1 + b * 311.7 + seed * 74.7) * 43758.5453
        return v - np.floor(v)

    sx, sy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    top = h(ix, iy) * (1 - sx) + h(ix + 1, iy) * sx
    bot = h(ix, iy + 1) * (1 - sx) + h(ix + 1, iy + 1) * sx
    return top * (1 - sy) + bot * sy


def _texture(kind: int, p: np.ndarray, world: World) -> np.ndarray:
    """Brightness of the ground textures at ENU points: clods, furrows, tufts."""
    x, y = p[:, 0], p[:, 1]
    n = (
        0.5 * _value_noise(x, y, 0.015, 1)
        + 0.3 * _value_noise(x, y, 0.06, 2)
        + 0.2 * _value_noise(x, y, 0.3, 3)
    )
    if kind == SOIL:
        u = world.to_enu(np.array([[0.0, 1.0, 0.0]]))[0, :2]  # across the rows
        phase = 2 * np.pi * (x * u[0] + y * u[1]) / world.field.spec.row_spacing_m
        return 0.65 + 0.6 * n + 0.12 * np.cos(phase)
    return 0.7 + 0.6 * n


def rays(intr: Intrinsics, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """Origins and unit directions (H*W, 3) through each pixel, undistorting it."""
    u, v = np.meshgrid(np.arange(intr.width_px) + 0.5, np.arange(intr.height_px) + 0.5)
    xd = (u.ravel() - intr.cx) / intr.fx
    yd = (v.ravel() - intr.cy) / intr.fy
    x, y = xd, yd
    for _ in range(4 if intr.k1 else 0):  # invert x_d = x (1 + k1 r^2)
        f = 1 + intr.k1 * (x * x + y * y)
        x, y = xd / f, yd / f
    d = np.column_stack([x, y, np.ones_like(x)])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    R = camera_rotation(pose.yaw_deg, pose.pitch_deg, pose.roll_deg)
    dirs = d @ R.T
    orig = np.broadcast_to(np.asarray(pose.position_enu_m, np.float32), dirs.shape)
    return orig.astype(np.float32), dirs.astype(np.float32)


def render(
    world: World,
    intr: Intrinsics,
    pose: Pose,
    look: Look,
    rng: np.random.Generator | None,
) -> np.ndarray:
    """The reference renderer: a primary and a shadow ray per pixel."""
    import open3d as o3d

    scene = world.scene
    orig, dirs = rays(intr, pose)
    hit = scene.cast_rays(o3d.core.Tensor(np.hstack([orig, dirs])))
    t = hit["t_hit"].numpy()
    gid = hit["geometry_ids"].numpy()
    pid = hit["primitive_ids"].numpy()
    normal = hit["primitive_normals"].numpy()
    ok = np.isfinite(t)
    rgb = np.tile(SKY, (len(t), 1)) * (0.85 + 0.15 * (dirs[:, 2:3].clip(0, 1)))
    pts = orig[ok] + dirs[ok] * t[ok, None]
    sun_a, sun_e = (
        math.radians(look.sun_azimuth_deg),
        math.radians(look.sun_elevation_deg),
    )
    sun = np.array(
        [
            math.sin(sun_a) * math.cos(sun_e),
            math.cos(sun_a) * math.cos(sun_e),
            math.sin(sun_e),
        ],
        np.float32,
    )
    n = normal[ok]
    facing = np.sign(np.sum(n * -dirs[ok], axis=1, keepdims=True))  # two-sided leaves
    lam = np.clip(np.sum(n * facing * sun, axis=1), 0, 1)
    if look.overcast:  # the sky dome: what a surface facing up sees of it
        lam = OVERCAST_GAIN * (0.5 + 0.5 * (n * facing)[:, 2])
    elif look.shadows:
        sh_o = pts + n * facing * 0.003
        sh = scene.test_occlusions(
            o3d.core.Tensor(
                np.hstack([sh_o, np.broadcast_to(sun, sh_o.shape)]).astype(np.float32)
            )
        ).numpy()
        lam = np.where(sh, 0.0, lam)
    base = np.zeros((ok.sum(), 3), np.float32)
    g_ok, p_ok = gid[ok], pid[ok]
    albedo = albedo_of(world)
    for g in np.unique(g_ok):
        sel = g_ok == g
        mesh = world.mesh_of_geometry(int(g))
        alb = np.array(albedo[mesh.kind], np.float32)
        if mesh.kind in (SOIL, GRASS):
            b = _texture(mesh.kind, pts[sel], world)
        else:
            b = mesh.tint[p_ok[sel]]
        base[sel] = alb * b[:, None]
    rgb[ok] = base * (0.38 + 0.9 * lam[:, None])
    img = rgb.reshape(intr.height_px, intr.width_px, 3)
    rng = rng or np.random.default_rng(0)
    img = img * (1 + rng.normal(0, look.gain_jitter))
    if look.noise_sd:
        img = img + rng.normal(0, look.noise_sd, img.shape)
    img = _blur(img, intr, pose, look)
    srgb = np.clip(img, 0, 1) ** (1 / 2.2)
    return (srgb[..., ::-1] * 255 + 0.5).astype(np.uint8)


def _blur(img: np.ndarray, intr: Intrinsics, pose: Pose, look: Look) -> np.ndarray:
    """Motion blur of a turning camera: a horizontal streak as long as the image
    moves during the exposure."""
    length = abs(math.radians(pose.yaw_rate_dps)) * look.exposure_s * intr.fx
    k = int(round(length))
    if k < 2:
        return img
    import cv2

    kernel = np.full((1, k), 1.0 / k, np.float32)
    return cv2.filter2D(img.astype(np.float32), -1, kernel)
