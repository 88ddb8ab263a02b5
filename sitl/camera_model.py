"""The simulated camera as a model: its lens (a pinhole with radial distortion),
its pose, the day's light and the materials it sees. Both renderers (`sitl.raster`,
`sitl.raycast`) draw from these; `sitl.camera` chooses between them.

Frames: world ENU metres about the plot centre; camera x right, y down, z forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.world import GRASS, LEAF, RESIDUE, SOIL, STALK, WEED, World


class RendererUnavailable(RuntimeError):
    """The chosen renderer cannot run on this machine (the message says why)."""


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
