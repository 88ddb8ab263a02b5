"""The plant map: what localization hands to the outputs, the report and evaluation."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class PlantDetection:
    """One plant. x, y, z: stem base in the input cloud's frame and units."""

    plant_id: int
    row: int
    x: float
    y: float
    z: float
    height_m: float
    score: float  # votes relative to the median plant
    probable_double: bool = False
    lat: float | None = None
    lon: float | None = None


@dataclass(frozen=True)
class RowSummary:
    row: int
    offset_m: float  # across-row position in the aligned frame
    length_m: float
    plants: int
    gaps: int  # missing plants inferred from long spacings
    doubles: int
    mean_spacing_m: float | None


@dataclass(frozen=True)
class Frame:
    """input = units_per_m * R.T @ aligned + t   (aligned: x along rows, y across, z up, m)."""

    rotation: np.ndarray  # 3x3, rows: row direction, across-row, up (input frame)
    translation: np.ndarray  # 3, input units
    units_per_m: float

    def to_input(self, aligned: np.ndarray) -> np.ndarray:
        return (
            self.units_per_m * np.atleast_2d(aligned) @ self.rotation + self.translation
        )

    def to_aligned(self, xyz: np.ndarray) -> np.ndarray:
        return (
            (np.atleast_2d(xyz) - self.translation) @ self.rotation.T / self.units_per_m
        )


@dataclass(frozen=True)
class PlantMap:
    plants: tuple[PlantDetection, ...]
    rows: tuple[RowSummary, ...]
    frame: Frame
    row_azimuth_deg: float | None  # compass bearing of the rows when georeferenced
    row_angle_input_deg: float  # angle of the rows in the input frame's XY plane
    measured_row_spacing: float  # in input units
    units_note: str
    stats: dict = field(default_factory=dict)  # clusters, counts, timings, heights
    canopy: np.ndarray | None = None  # top-view height raster (aligned), for the report
    canopy_extent: tuple[float, float, float, float] = (0, 0, 0, 0)
    # per input point: the plant_id it belongs to, -1 for none (methods that
    # segment the plants say so; None otherwise)
    labels: np.ndarray | None = None
    # the height profile along each row (localization.height_profile.Profile)
    profile: object | None = None
