"""From a cloud's frame to WGS84: a projected CRS (LAS) or ENU metres about an origin."""

from __future__ import annotations

import numpy as np
from pyproj import CRS, Transformer

from processing.cloud import GeoReference


def _enu_pipeline(lat: float, lon: float, alt: float) -> str:
    return (
        "+proj=pipeline +step +proj=axisswap +order=2,1 +step +proj=unitconvert "
        "+xy_in=deg +xy_out=rad +step +proj=cart +ellps=WGS84 "
        f"+step +proj=topocentric +ellps=WGS84 +lat_0={lat} +lon_0={lon} +h_0={alt}"
    )


def enu_to_wgs84(xyz: np.ndarray, origin: tuple[float, float, float]) -> np.ndarray:
    """ENU metres about origin (lat, lon, alt) -> (lat, lon, alt)."""
    t = Transformer.from_pipeline(_enu_pipeline(*origin))
    lat, lon, alt = t.transform(xyz[:, 0], xyz[:, 1], xyz[:, 2], direction="INVERSE")
    return np.column_stack([lat, lon, alt])


def wgs84_to_enu(
    lat_lon_alt: np.ndarray, origin: tuple[float, float, float]
) -> np.ndarray:
    t = Transformer.from_pipeline(_enu_pipeline(*origin))
    e, n, u = t.transform(lat_lon_alt[:, 0], lat_lon_alt[:, 1], lat_lon_alt[:, 2])
    return np.column_stack([e, n, u])


def to_lat_lon(xyz: np.ndarray, georef: GeoReference) -> np.ndarray:
    """(N, 3) in the cloud's frame -> (N, 2) latitude, longitude in degrees."""
    if georef.origin_lat_lon_alt is not None:
        return enu_to_wgs84(xyz, georef.origin_lat_lon_alt)[:, :2]
    crs = CRS.from_wkt(georef.crs_wkt)
    t = Transformer.from_crs(crs, CRS.from_epsg(4326), always_xy=True)
    lon, lat = t.transform(xyz[:, 0], xyz[:, 1])
    return np.column_stack([lat, lon])


def is_metric(georef: GeoReference) -> bool:
    if georef.origin_lat_lon_alt is not None:
        return True
    crs = CRS.from_wkt(georef.crs_wkt)
    return crs.is_projected and all(
        a.unit_name in ("metre", "meter") for a in crs.axis_info[:2]
    )
