"""The simulated camera: a pinhole with radial distortion that renders the world
from a pose, on the CPU, with sun light and shadows, textured soil and grass,
exposure noise and motion blur. Holds no physics: a pose and the world in, an
image out.

Two renderers draw the same model: "raster" (the default, `sitl.raster`: OpenGL
on Mesa's llvmpipe, about 7 frames a second at 1920x1080 on two cores) and
"raycast" (here: open3d's RaycastingScene, exact per-pixel shadow rays, about
0.4 frames a second), the reference the rasteriser is checked against.

Frames: world ENU metres about the plot centre; camera x right, y down, z forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.world import GRASS, LEAF, RESIDUE, SOIL, STALK, WEED, World

ALBEDO = {  # linear RGB
    SOIL: (0.40, 0.30, 0.21),
    GRASS: (0.30, 0.34, 0.15),  # a late-season sward, greyer than the crop
    STALK: (0.22, 0.50, 0.12),
    LEAF: (0.12, 0.40, 0.08),
    WEED: (0.30, 0.52, 0.16),
    RESIDUE: (0.55, 0.47, 0.32),  # last season's straw, dry
}


def albedo_of(world: World) -> dict[int, tuple[float, float, float]]:
    """The materials of this world: its soil as its day has it."""
    return {**ALBEDO, SOIL: tuple(world.day.soil_rgb)}


def look_of(world: World, shadows: bool = True, **changes) -> Look:
    """The light of the world's day (sun or overcast), as a camera sees it."""
    d = world.day
    return Look(
        sun_azimuth_deg=d.sun_azimuth_deg,
        sun_elevation_deg=d.sun_elevation_deg,
        shadows=shadows and not d.overcast,
        overcast=d.overcast,
        **changes,
    )


SKY = np.array([0.62, 0.74, 0.90])
# Under cloud the diffuse sky replaces the sun: a surface facing up gets about 0.6
# of a sunlit one's direct light, one facing sideways half that.
OVERCAST_GAIN = 0.6


@dataclass(frozen=True)
class Intrinsics:
    """The simulator's camera (mission.camera's "sitl" preset): 1/2.3" sensor's
    16:9 crop, 4.5 mm lens; any frame size keeps the field of view."""

    width_px: int = 640
    height_px: int = 360
    sensor_w_mm: float = 6.17
    sensor_h_mm: float = 3.47
    focal_mm: float = 4.5
    k1: float = 0.0  # radial distortion (x_d = x (1 + k1 r^2))

    @property
    def fx(self) -> float:
        return self.focal_mm * self.width_px / self.sensor_w_mm

    @property
    def fy(self) -> float:
        return self.focal_mm * self.height_px / self.sensor_h_mm

    @property
    def cx(self) -> float:
        return self.width_px / 2.0

    @property
    def cy(self) -> float:
        return self.height_px / 2.0

    def project(self, pts_cam: np.ndarray) -> np.ndarray:
        """Camera-frame points to distorted pixel coordinates (N, 2)."""
        x = pts_cam[:, 0] / pts_cam[:, 2]
        y = pts_cam[:, 1] / pts_cam[:, 2]
        f = 1 + self.k1 * (x * x + y * y)
        return np.column_stack([self.fx * x * f + self.cx, self.fy * y * f + self.cy])


def camera_rotation(
    yaw_deg: float, pitch_deg: float, roll_deg: float = 0.0
) -> np.ndarray:
    """Camera-to-ENU rotation for an optical axis with this compass heading and pitch
    (negative: below the horizon), rolled about itself."""
    y, p, r = (math.radians(a) for a in (yaw_deg, pitch_deg, roll_deg))
    fwd = np.array([math.sin(y) * math.cos(p), math.cos(y) * math.cos(p), math.sin(p)])
    right = np.array([math.cos(y), -math.sin(y), 0.0])
    down = np.cross(fwd, right)
    cr, sr = math.cos(r), math.sin(r)
    right, down = cr * right + sr * down, -sr * right + cr * down
    return np.column_stack([right, down, fwd])


@dataclass(frozen=True)
class Pose:
    position_enu_m: tuple[float, float, float]
    yaw_deg: float  # of the optical axis (gimbal yaw included)
    pitch_deg: float
    roll_deg: float = 0.0
    yaw_rate_dps: float = 0.0  # for motion blur
    time_s: float = 0.0  # the frame's instant (the wind's gusts; raster only)


@dataclass(frozen=True)
class Look:
    """Realism knobs."""

    sun_azimuth_deg: float = 200.0
    sun_elevation_deg: float = 55.0
    shadows: bool = True
    noise_sd: float = 0.01  # exposure noise, of full scale
    exposure_s: float = 1 / 500
    gain_jitter: float = 0.03  # frame-to-frame exposure change
    overcast: bool = False  # light from the whole sky, no sun, no cast shadows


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


RENDERERS = ("raster", "raycast")


class RendererUnavailable(RuntimeError):
    """The chosen renderer cannot run on this machine (the message says why)."""


def render(
    world: World,
    intr: Intrinsics,
    pose: Pose,
    look: Look = Look(),
    rng: np.random.Generator | None = None,
    renderer: str = "raster",
) -> np.ndarray:
    """The frame as 8-bit BGR (OpenCV's order), H x W x 3."""
    if renderer == "raycast":
        return _raycast(world, intr, pose, look, rng)
    if renderer != "raster":
        raise ValueError(f"renderer {renderer!r}: expected one of {RENDERERS}")
    return rasteriser(world).render(intr, pose, look, rng)


def rasteriser(world: World):
    """The world's OpenGL renderer in this process (made on first use)."""
    r = getattr(world, "_raster", None)
    if r is None:
        from sitl.raster import Raster, check_available

        check_available()
        r = world._raster = Raster(world)
    return r


def _raycast(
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
