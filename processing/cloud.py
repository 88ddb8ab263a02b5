"""The point cloud that crosses stage boundaries."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GeoReference:
    """How the cloud's frame maps to the Earth.

    Either a projected CRS (``crs_wkt``, e.g. UTM from a LAS file), whose units are
    the cloud's, or a local ENU frame in metres about ``origin_lat_lon_alt``.
    """

    crs_wkt: str | None = None
    origin_lat_lon_alt: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class PointCloud:
    """Points in the input file's own frame and units.

    xyz: (N, 3) float64; rgb: (N, 3) uint8 or None.
    """

    xyz: np.ndarray
    rgb: np.ndarray | None = None
    georef: GeoReference | None = None
    source: str = ""

    def __len__(self) -> int:
        return len(self.xyz)
