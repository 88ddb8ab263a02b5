"""Plot definitions: a GeoJSON Feature whose Polygon is the plot and whose properties
are the planter's a-priori values (DESIGN.md, "Plot")."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pyproj import Geod

LIMITS = {  # metres: what a row-crop planter can be set to
    "row_spacing_m": (0.15, 3.0),
    "seed_spacing_m": (0.02, 2.0),
    "stalk_diameter_m": (0.002, 0.15),
}


class PlotError(ValueError):
    """A plot file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class Plot:
    name: str
    crop: str
    boundary_lon_lat_deg: tuple[tuple[float, float], ...]  # closed ring
    row_spacing_m: float
    seed_spacing_m: float
    stalk_diameter_m: float
    row_azimuth_deg: float | None = None
    rows: int | None = None
    planted: str | None = None
    crop_height_m: float | None = None  # the tallest the crop will be (planning)

    @property
    def centre_lat_lon_deg(self) -> tuple[float, float]:
        ring = np.array(self.boundary_lon_lat_deg[:-1])
        return float(ring[:, 1].mean()), float(ring[:, 0].mean())

    @property
    def area_m2(self) -> float:
        ring = np.array(self.boundary_lon_lat_deg)
        area, _ = Geod(ellps="WGS84").polygon_area_perimeter(ring[:, 0], ring[:, 1])
        return abs(area)


def _segments_cross(p1, p2, p3, p4) -> bool:
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    return (
        orient(p1, p2, p3) * orient(p1, p2, p4) < 0
        and orient(p3, p4, p1) * orient(p3, p4, p2) < 0
    )


def parse_plot(data: dict, source: str = "plot") -> Plot:
    """Validate a plot given as parsed GeoJSON; PlotError naming the problem."""
    if data.get("type") == "FeatureCollection":
        feats = data.get("features") or []
        if len(feats) != 1:
            raise PlotError(
                f"{source}: a plot file holds exactly one Feature, found {len(feats)}"
            )
        data = feats[0]
    if data.get("type") != "Feature" or not isinstance(data.get("geometry"), dict):
        raise PlotError(f"{source}: not a GeoJSON Feature with a geometry")
    geom = data["geometry"]
    if geom.get("type") != "Polygon" or not geom.get("coordinates"):
        raise PlotError(
            f"{source}: the plot's geometry must be a Polygon, got {geom.get('type')}"
        )
    try:
        ring = [(float(c[0]), float(c[1])) for c in geom["coordinates"][0]]
    except (TypeError, ValueError, IndexError) as exc:
        raise PlotError(
            f"{source}: polygon coordinates are not [lon, lat] numbers"
        ) from exc
    if len(ring) < 4 or ring[0] != ring[-1]:
        raise PlotError(
            f"{source}: the polygon ring must be closed (first point = last) with at least 3 corners"
        )
    for lon, lat in ring:
        if not (-180 <= lon <= 180 and -90 <= lat <= 90):
            raise PlotError(
                f"{source}: coordinate ({lon}, {lat}) is not longitude, latitude in degrees"
            )
    n = len(ring) - 1
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            if _segments_cross(ring[i], ring[i + 1], ring[j], ring[j + 1]):
                raise PlotError(
                    f"{source}: the polygon crosses itself (edges {i} and {j})"
                )
    props = data.get("properties") or {}
    values = {}
    for key, (lo, hi) in LIMITS.items():
        if key not in props:
            raise PlotError(f"{source}: property {key} is missing")
        try:
            v = float(props[key])
        except (TypeError, ValueError):
            raise PlotError(
                f"{source}: property {key} is not a number: {props[key]!r}"
            ) from None
        if not lo <= v <= hi:
            raise PlotError(f"{source}: {key} = {v} is outside {lo}..{hi} m")
        values[key] = v
    if values["stalk_diameter_m"] >= values["seed_spacing_m"]:
        raise PlotError(
            f"{source}: stalk_diameter_m must be smaller than seed_spacing_m"
        )
    plot = Plot(
        name=str(props.get("name", Path(source).stem)),
        crop=str(props.get("crop", "maize")),
        boundary_lon_lat_deg=tuple(ring),
        row_azimuth_deg=float(props["row_azimuth_deg"])
        if props.get("row_azimuth_deg") is not None
        else None,
        rows=int(props["rows"]) if props.get("rows") is not None else None,
        planted=props.get("planted"),
        crop_height_m=_crop_height(props, source),
        **values,
    )
    if not 1.0 <= plot.area_m2 <= 1e6:
        raise PlotError(
            f"{source}: plot area {plot.area_m2:.1f} m² is outside 1 m²..100 ha"
        )
    return plot


def _crop_height(props: dict, source: str) -> float | None:
    v = props.get("crop_height_m")
    if v is None:
        return None
    try:
        h = float(v)
    except (TypeError, ValueError):
        raise PlotError(
            f"{source}: property crop_height_m is not a number: {v!r}"
        ) from None
    if not 0.05 <= h <= 6.0:
        raise PlotError(f"{source}: crop_height_m = {h} is outside 0.05..6 m")
    return h


def read_plot(path: str | Path) -> Plot:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise PlotError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlotError(f"{path}: not a JSON file ({exc})") from exc
    if not isinstance(data, dict):
        raise PlotError(f"{path}: not a GeoJSON object")
    return parse_plot(data, str(path))


def plot_geojson(plot: Plot) -> dict:
    props = {
        "name": plot.name,
        "crop": plot.crop,
        "row_spacing_m": plot.row_spacing_m,
        "seed_spacing_m": plot.seed_spacing_m,
        "stalk_diameter_m": plot.stalk_diameter_m,
    }
    for k in ("row_azimuth_deg", "rows", "planted", "crop_height_m"):
        if getattr(plot, k) is not None:
            props[k] = getattr(plot, k)
    return {
        "type": "Feature",
        "properties": props,
        "geometry": {
            "type": "Polygon",
            "coordinates": [[list(c) for c in plot.boundary_lon_lat_deg]],
        },
    }


def write_plot(plot: Plot, path) -> Path:
    """The plot as a GeoJSON Feature file, written atomically."""
    from processing.atomic import write_text

    return write_text(path, json.dumps(plot_geojson(plot), indent=2) + "\n")
