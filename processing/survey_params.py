"""What `survey process` is given besides its files: the camera's optics, the plot as
planted, and the settings of each stage. Units in the names (mm, m, deg)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from processing.dense import DenseSettings
from processing.reconstruct import Intrinsics


@dataclass(frozen=True)
class Lens:
    """The camera's optics in its video mode (mission.camera's CameraModel)."""

    sensor_w_mm: float
    sensor_h_mm: float
    focal_mm: float

    def intrinsics(self, width_px: int, height_px: int) -> Intrinsics:
        fx = self.focal_mm * width_px / self.sensor_w_mm
        fy = self.focal_mm * height_px / self.sensor_h_mm
        return Intrinsics(width_px, height_px, fx, fy, width_px / 2, height_px / 2)


@dataclass(frozen=True)
class PlotInfo:
    """What processing needs of the plot (from the plot GeoJSON)."""

    boundary_lat_lon_deg: tuple[tuple[float, float], ...]  # open ring
    row_spacing_m: float
    seed_spacing_m: float
    stalk_diameter_m: float
    crop_height_m: float = 2.5
    row_azimuth_deg: float | None = None  # as planted, when the plot file says

    @property
    def centre_lat_lon_deg(self) -> tuple[float, float]:
        ring = np.array(self.boundary_lat_lon_deg)
        return float(ring[:, 0].mean()), float(ring[:, 1].mean())


@dataclass(frozen=True)
class ProcessSettings:
    spacing_deg: float = 3.0  # key frames round the orbit
    overlap: int = 10  # sequential matching neighbours
    loop: int = 6  # frames matched across the orbit's seam
    min_registered: float = 0.5  # of the key frames, or the run fails
    # SIFT runs on key frames no wider than this (COLMAP scales the keypoints back to
    # the full frame). The poses need the soil's and leaves' texture, which a 720p
    # mode already resolves (every key frame registers there); the stalks need the
    # full frame only in the dense step, which keeps it.
    sfm_max_image_px: int = 1280
    estimate_clock: bool = True
    # the plot's boundary is placed by the drone's GPS, whose common error (1-2 m
    # for a single-frequency receiver) shifts the whole map: the plants are looked
    # for this far round it (and the cloud cropped to where they are, see
    # stages.plant_crop)
    crop_margin_m: float = 2.0
    dense: DenseSettings = field(default_factory=DenseSettings)
    method: str = "auto"
    # a video whose stalks span fewer than STALK_PX_MIN pixels is refused before
    # any work (NoMapError); True runs it anyway, the summary saying so
    allow_unresolved: bool = False
