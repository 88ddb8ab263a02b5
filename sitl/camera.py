"""The simulated camera: renders the world from a pose, on the CPU, with sun light
and shadows (or an overcast sky), textured soil and grass, exposure noise and
motion blur. Holds no physics: a pose and the world in, an image out.

The model (lens, pose, light, materials) is `sitl.camera_model`. Two renderers
draw it: "raster" (the default, `sitl.raster`: OpenGL on Mesa's llvmpipe, about 6
frames a second at 1920x1080 on two cores) and "raycast" (`sitl.raycast`: open3d's
RaycastingScene, exact per-pixel shadow rays, about 0.6 frames a second), the
reference the rasteriser is checked against.
"""

from __future__ import annotations

import numpy as np

from sitl.camera_model import (  # noqa: F401  (the camera's API, re-exported)
    ALBEDO,
    OVERCAST_GAIN,
    SKY,
    Intrinsics,
    Look,
    Pose,
    RendererUnavailable,
    albedo_of,
    camera_rotation,
    look_of,
)
from sitl.world import World

RENDERERS = ("raster", "raycast")


def render(
    world: World,
    intr: Intrinsics,
    pose: Pose,
    look: Look | None = None,
    rng: np.random.Generator | None = None,
    renderer: str = "raster",
) -> np.ndarray:
    """The frame as 8-bit BGR (OpenCV's order), H x W x 3."""
    look = look or Look()
    if renderer == "raycast":
        from sitl import raycast

        return raycast.render(world, intr, pose, look, rng)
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
