"""Cameras and airframes as data: what the orbit planner needs to know of them.

A camera is its video mode: the sensor area that mode reads (16:9 of a 4:3 sensor for
most drones), the focal length, the frame size and rate, and the exposure it films at
in daylight (for motion blur). A vehicle is what limits the flight: cruise speed,
climb and descent, hover power and battery energy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


class CameraError(ValueError):
    """An unknown camera name or impossible camera values."""


@dataclass(frozen=True)
class CameraModel:
    name: str
    sensor_w_mm: float
    sensor_h_mm: float
    focal_mm: float
    width_px: int
    height_px: int
    fps: float
    exposure_s: float = 1 / 500  # daylight video
    gimbal_pitch_min_deg: float = -90.0
    gimbal_pitch_max_deg: float = 20.0

    def __post_init__(self):
        vals = (self.sensor_w_mm, self.sensor_h_mm, self.focal_mm, self.fps)
        if not all(v > 0 and math.isfinite(v) for v in vals):
            raise CameraError(f"camera {self.name!r}: sizes and rate must be positive")
        if self.width_px < 16 or self.height_px < 16:
            raise CameraError(f"camera {self.name!r}: frame too small")

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2 * math.atan(self.sensor_w_mm / (2 * self.focal_mm)))

    @property
    def vfov_deg(self) -> float:
        return math.degrees(2 * math.atan(self.sensor_h_mm / (2 * self.focal_mm)))

    @property
    def pixel_mm(self) -> float:
        return self.sensor_w_mm / self.width_px

    @property
    def fx_px(self) -> float:
        return self.focal_mm / self.pixel_mm

    @property
    def fy_px(self) -> float:
        return self.focal_mm / (self.sensor_h_mm / self.height_px)

    def gsd_m(self, distance_m: float) -> float:
        """Ground sample distance of one pixel at this distance (square to the ray)."""
        return distance_m * self.pixel_mm / self.focal_mm


def from_camera_information(info, fps: float = 30.0) -> CameraModel:
    """A model from a camera's own CAMERA_INFORMATION, as MAVSDK's camera plugin
    gives it (focal_length_mm, horizontal_sensor_size_mm, ...) or as the raw message
    has it (focal_length, sensor_size_h, resolution_h, ...); an object or a dict."""

    def get(*names):
        for n in names:
            v = info.get(n) if isinstance(info, dict) else getattr(info, n, None)
            if v is not None:
                return v
        raise CameraError(f"camera information without {names[0]}")

    name = get("model_name")
    if isinstance(name, (bytes, bytearray, list)):
        name = bytes(name).decode(errors="replace").strip("\x00")
    return CameraModel(
        str(name).strip() or "camera",
        float(get("horizontal_sensor_size_mm", "sensor_size_h")),
        float(get("vertical_sensor_size_mm", "sensor_size_v")),
        float(get("focal_length_mm", "focal_length")),
        int(get("horizontal_resolution_px", "resolution_h")),
        int(get("vertical_resolution_px", "resolution_v")),
        fps,
    )


# Video modes of common survey drones (maker's sheets; 4K 16:9 crops of the sensor),
# and the simulator's camera.
CAMERAS: dict[str, CameraModel] = {
    c.name: c
    for c in (
        CameraModel("sitl", 6.17, 3.47, 4.5, 1280, 720, 30.0),
        CameraModel("mavic3e", 17.3, 9.73, 12.29, 3840, 2160, 30.0),
        CameraModel("mavic3m", 17.3, 9.73, 12.29, 3840, 2160, 30.0),
        CameraModel("phantom4rtk", 13.2, 7.43, 8.8, 3840, 2160, 30.0),
        CameraModel("air2s", 13.2, 7.43, 8.38, 3840, 2160, 30.0),
        CameraModel("mini3pro", 9.7, 5.46, 6.72, 3840, 2160, 30.0),
        CameraModel("anafi-ai", 7.4, 4.16, 4.0, 3840, 2160, 30.0),
    )
}


# The 16:9 video modes cameras record, smallest first.
VIDEO_SIZES: tuple[tuple[int, int], ...] = (
    (640, 360),
    (960, 540),
    (1280, 720),
    (1920, 1080),
    (2560, 1440),
    (3840, 2160),
)


def video_size_for(width_px: int) -> tuple[tuple[int, int], bool]:
    """The smallest video mode at least this wide, and whether one is (else the
    largest)."""
    for w, h in VIDEO_SIZES:
        if w >= width_px:
            return (w, h), True
    return VIDEO_SIZES[-1], False


@dataclass(frozen=True)
class VehicleModel:
    name: str
    cruise_ms: float = 5.0
    max_speed_ms: float = 12.0
    climb_ms: float = 3.0
    descent_ms: float = 1.5
    hover_power_w: float = 180.0
    battery_wh: float = 80.0


VEHICLES: dict[str, VehicleModel] = {
    v.name: v
    for v in (
        VehicleModel("sitl"),  # the simulator's airframe (sitl/physics.py)
        VehicleModel("mavic3e", 5.0, 15.0, 6.0, 6.0, 95.0, 77.0),
        VehicleModel("phantom4rtk", 5.0, 14.0, 5.0, 3.0, 200.0, 89.2),
        VehicleModel("x500", 5.0, 12.0, 3.0, 1.5, 320.0, 74.0),  # PX4's reference quad
    )
}


def camera(name: str) -> CameraModel:
    try:
        return CAMERAS[name]
    except KeyError:
        raise CameraError(
            f"--camera {name!r}: unknown; known: {', '.join(sorted(CAMERAS))}"
        ) from None


def vehicle(name: str) -> VehicleModel:
    try:
        return VEHICLES[name]
    except KeyError:
        raise CameraError(
            f"--vehicle {name!r}: unknown; known: {', '.join(sorted(VEHICLES))}"
        ) from None
