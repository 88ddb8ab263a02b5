"""The field's frame, shared by both methods: the ground plane (RANSAC), the rows
(the Hough comb) and the scale from their spacing, the row-aligned metric frame,
and the soil (K-means height clusters over a local soil surface) or, in a cloud
without soil, the base through the stalks' lowest points.
"""

from __future__ import annotations

import logging
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from processing.errors import LocateError
from processing.localization import ground, soil
from processing.localization.config import UNITS_PER_M, LocateConfig
from processing.localization.row_search import (
    NO_PLANTS,
    NO_ROWS,
    ROWS_WITHOUT_SOIL,
    plane_basis,
    rows_over,
    rows_without_soil,
)
from processing.plants import Frame

log = logging.getLogger("processing")
MIN_POINTS = 2000
STAGES = ("ground", "rows", "align", "soil", "votes", "extract", "stems", "output")

NONE_ON_ROWS = "rows were found but no plant stands on them"


def soil_missing(exc: LocateError) -> bool:
    """Failures that a cloud without soil gives when read as one with soil. (No
    rows at all is one only where the whole cloud combs clearly into rows: read
    without soil, a tall canopy's hidden rows gave maps of wrong rows, at a wrong
    scale that no self-check can see, from combs of 0.09-0.27.)"""
    return str(exc).startswith((NO_PLANTS, NONE_ON_ROWS, ROWS_WITHOUT_SOIL))


class StageTimer:
    """Times each stage and tells ``progress(stage_name, index, count)`` as one starts."""

    def __init__(self, progress=None):
        self.timings: dict[str, float] = {}
        self.progress = progress

    @contextmanager
    def stage(self, name: str):
        if self.progress is not None:
            self.progress(name, STAGES.index(name), len(STAGES))
        t0 = time.perf_counter()
        yield
        # a stage run again (the map made again in a refitted frame) adds up
        took = time.perf_counter() - t0
        self.timings[name] = round(self.timings.get(name, 0.0) + took, 4)
        log.info("stage %-8s %.2f s", name, self.timings[name])


def units_note(units_per_m: float, given: str) -> str:
    if given != "auto":
        return f"given as {given}"
    for name, upm in UNITS_PER_M.items():
        if abs(units_per_m / upm - 1) < 0.03:
            return f"looks like {name} (measured {units_per_m:.4g} units/m)"
    return f"dimensionless: {units_per_m:.4g} units per metre ({100 / units_per_m:.4g} cm per unit)"


def find_frame(xyz: np.ndarray, cfg: LocateConfig, rng, timer: StageTimer):
    sample = xyz[rng.integers(0, len(xyz), min(len(xyz), cfg.fit_sample))]
    with timer.stage("ground"):
        plane = ground.fit_ground_plane(sample, cfg.ransac_iterations, rng)
        planes = [plane]
        if cfg.soil == "absent":
            # without soil the plane is the stalks' bases, which follow the
            # field's slope; the plants stand along gravity, which a levelled
            # sensor (TLS, a ToF on a vehicle) has as +z. Both are tried, and
            # the axis whose comb explains more of the crop is kept
            planes = ground.without_soil(sample, plane)
    with timer.stage("rows"):
        tried, errors = [], []
        for p in planes:
            try:
                tried.append((p, *rows_over(p, sample, cfg)))
            except LocateError as exc:
                errors.append(exc)
        if not tried and cfg.soil != "absent" and plane.up_doubtful:
            # the reaches did not tell the plants' side, and the side they chose
            # shows no crop in rows: the other side may be the crop's. Only then:
            # a soil's own relief (ridges, the furrows under a plane along their
            # crests) combs into rows too, and a race of the two combs took it
            # for the crop on a field whose first side was right
            log.info("ground: the plants' side was not clear; the other is read")
            other = ground.other_side(sample, plane)
            try:
                tried.append((other, *rows_over(other, sample, cfg)))
            except LocateError:
                pass  # the first side's reason stands
        if not tried:
            no_rows = str(errors[0]) == NO_ROWS
            if no_rows and cfg.soil == "auto" and rows_without_soil(plane, sample, cfg):
                raise LocateError(ROWS_WITHOUT_SOIL)
            raise errors[0]
        plane, rs, _ = max(tried, key=lambda t: t[2])
        n = plane.normal
        e1, e2 = plane_basis(n)
    upm = (
        rs.spacing / cfg.row_spacing_m
        if cfg.units == "auto"
        else UNITS_PER_M[cfg.units]
    )
    if cfg.units != "auto" and abs(rs.spacing / (cfg.row_spacing_m * upm) - 1) > 0.05:
        log.warning(
            "rows measure %.4g %s apart, not the %.4g m given",
            rs.spacing,
            cfg.units,
            cfg.row_spacing_m,
        )
    nr = np.cos(rs.angle_rad) * e1 + np.sin(rs.angle_rad) * e2  # across the rows
    dr = np.cross(nr, n)  # along the rows; [dr, nr, n] is right-handed
    rot = np.vstack([dr, nr, n])
    return plane, rs, rot, upm


@dataclass
class Soil:
    """What the soil stage leaves: heights over the soil, and the plant points."""

    clusters: soil.HeightClusters
    ground_cluster: int
    surface: ground.SoilSurface | None  # None: the paper's single plane
    band_m: float  # plants start this high over the soil
    soil_points: int
    plant_mask: np.ndarray
    plants_xyz: np.ndarray
    canopy_m: float  # 95th percentile of plant heights
    # "soil": heights over the soil; "stalk bases": the cloud had no soil, heights
    # are over the plants' lowest points
    base: str = "soil"

    def ground_z(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self.surface is not None:
            return self.surface.height_at(x, y)
        return np.full(len(x), self.clusters.means_m[self.ground_cluster])


def soil_fallback(fn, cloud, cfg: LocateConfig, *args):
    """``fn(cloud, cfg, *args)`` with ``cfg.soil`` as given; with "auto", read as a
    cloud with soil and, where that finds no plant above any soil, as one without."""
    try:
        return fn(cloud, cfg, *args)
    except LocateError as exc:
        if cfg.soil != "auto" or not soil_missing(exc):
            raise
        log.info("%s: reading the cloud as one without soil", exc)
        try:
            return fn(cloud, cfg.with_(soil="absent"), *args)
        except LocateError:
            raise exc from None


def align(xyz, plane, rs, rot, upm):
    """Into the row-aligned metric frame: x along the rows, y across, z over the
    plane, first quadrant. Returns the points, the frame and the rows' y."""
    al = xyz @ rot.T
    al[:, 2] -= plane.d
    al /= upm
    # column by column: numpy reduces an (N, 3) array over its rows 7x slower
    lo = np.array([al[:, 0].min(), al[:, 1].min(), 0.0])
    frame = Frame(rot, (lo * upm) @ rot + plane.d * rot[2], upm)
    # metres within a plot: float32 keeps 0.01 mm and halves the memory traffic
    out = np.empty(al.shape, dtype=np.float32)
    np.subtract(al, lo, out=out, casting="unsafe")  # in float64, then rounded
    row_y = np.sort(rs.offsets / upm - lo[1])
    _rows_hold_the_cloud(out[:, 1], row_y, rs.spacing / upm)
    return out, frame, row_y


# A cloud is a plot and what the scan took in beside it (headlands, the next
# plot): this many times as wide across its rows as the rows found and a spacing
# at most. Wider, the comb read something finer than the rows (a scan's lines, the
# soil's texture) and the scale it gives puts the plot at hundreds of metres
CLOUD_PER_ROWS = 10.0


def _rows_hold_the_cloud(y: np.ndarray, row_y: np.ndarray, spacing_m: float) -> None:
    span = float(np.ptp(np.percentile(y[:: max(1, len(y) // 200_000)], [1, 99])))
    rows_m = (len(row_y) + 1) * spacing_m
    if span > CLOUD_PER_ROWS * rows_m:
        raise LocateError(
            f"{NONE_ON_ROWS}: the {len(row_y)} rows found span {rows_m:.3g} m with a "
            f"spacing, the cloud {span:.3g} m across them"
        )


# Soil is seen between the rows: over the middle half of the inter-row lies about
# half of it (a uniform soil gives one half there, the canopy's shade near the
# rows more). Without soil the lowest points are the stalks' bases, within a
# quarter spacing of their rows, and under this share of them lie between (leaf
# tips, weeds)
SOIL_BETWEEN_ROWS = 0.15
# Low: within the soil's relief (tillage ridges, clods) of the rows' base
LOW_M = 0.05
# A soil in the cloud lies between the rows as on them: half of its low points in
# the middle half between the rows. Under four fifths of that, a fifth or more of
# the soil between the rows is missing: the base is read on the rows
ROWS_BASE_BETWEEN = 0.4


def _share_between_rows(y: np.ndarray, row_y, row_spacing_m: float) -> float:
    """The share of points (their y across the rows) in the middle half between
    the rows: over a quarter spacing from every row line; 1 with no points."""
    if not len(y):
        return 1.0
    d = np.min(np.abs(np.asarray(y)[:, None] - np.asarray(row_y)[None, :]), axis=1)
    return float(np.mean(d > row_spacing_m / 4))


def separate_soil(al: np.ndarray, cfg: LocateConfig, rng, row_y=None) -> Soil:
    """K-means soil clusters, the soil surface under them; ``al``'s z becomes the
    height over the soil. Without soil: the base under the stalks' lowest points.
    With ``cfg.soil`` "auto", a soil that stands on the rows only is no soil."""
    clusters, labels = soil.cluster_heights(al[:, 2], cfg.height_clusters, rng)
    if cfg.soil == "absent":
        return base_without_soil(al, cfg, clusters, row_y)
    if cfg.soil == "auto" and row_y is not None and len(row_y):
        low = al[clusters.surface[labels]][:: max(1, len(al) // 400_000)]
        between = _share_between_rows(low[:, 1], row_y, cfg.row_spacing_m)
        if between < SOIL_BETWEEN_ROWS:
            raise LocateError(
                f"{NO_PLANTS}: the lowest points stand on the rows only "
                f"({100 * between:.0f} % between them), as in a cloud without soil"
            )
    g = int(np.argmax(clusters.counts))
    soil_pts = clusters.surface[labels]
    surf = None
    if cfg.local_ground:
        idx = np.flatnonzero(soil_pts)
        if len(idx) > 600_000:  # ~50 points per soil cell are plenty
            idx = idx[:: len(idx) // 600_000 + 1]
        surf = ground.fit_soil_surface(
            al[idx], cell_m=max(0.03, cfg.row_spacing_m / 16)
        )
        al[:, 2] -= surf.height_at(al[:, 0], al[:, 1])
        band = max(4 * surf.sigma_m, 0.01)
    else:  # the paper: one plane at the soil clusters' level
        al[:, 2] -= clusters.means_m[g]
        band = max(clusters.soil_top_m - clusters.means_m[g], 0.01)
    plant_mask = al[:, 2] > band
    plants_xyz = al[plant_mask]
    if len(plants_xyz) < 200:
        raise LocateError(NO_PLANTS + ": the cloud looks like bare ground")
    canopy = float(np.percentile(plants_xyz[:, 2], 95))
    return Soil(
        clusters, g, surf, band, int(soil_pts.sum()), plant_mask, plants_xyz, canopy
    )


def base_without_soil(al: np.ndarray, cfg: LocateConfig, clusters, row_y=None) -> Soil:
    """A cloud without soil: every point is plant; heights over the base surface
    through the stalks' lowest points (cells of half a row spacing hold a row's
    stalks; the 2nd percentile of each stands clear of the odd stray point).
    With the rows known, it is also read on them only and drawn straight from
    row to row; where under ROWS_BASE_BETWEEN of the low points lie between the
    rows, that is the base."""
    idx = np.arange(len(al))
    if len(idx) > 2_000_000:
        idx = idx[:: len(idx) // 2_000_000 + 1]
    cell = max(0.05, cfg.row_spacing_m / 2)
    surf, rows_base = None, None
    if row_y is not None and len(row_y):
        # through the rows' stalks, drawn straight between the rows: where
        # nothing low stands between the rows (the soil cut away) the cells
        # there hold leaves only (a metre up in tall maize) or nothing (then
        # smoothed over, off a slope); where something does (the soil, read as
        # absent), the cells' base is taken
        rows_base = ground.fit_row_base(al[idx], row_y, cfg.row_spacing_m, cell)
        if rows_base is not None:
            low = al[idx, 2] - rows_base.height_at(al[idx, 0], al[idx, 1]) < LOW_M
            y_low = al[idx][low, 1]
            if _share_between_rows(y_low, row_y, cfg.row_spacing_m) < ROWS_BASE_BETWEEN:
                surf = rows_base
    if surf is None:
        surf = ground.fit_base_surface(al[idx], cell_m=cell)
        # the low points between the rows were no soil where the cells' base spreads
        # more than a soil's relief: weeds and low leaves stand a decimetre and more
        if rows_base is not None and surf.sigma_m > LOW_M:
            surf = rows_base
    al[:, 2] -= surf.height_at(al[:, 0], al[:, 1])
    band = max(2 * surf.sigma_m, 0.005)
    plant_mask = al[:, 2] > band
    plants_xyz = al[plant_mask]
    if len(plants_xyz) < 200:
        raise LocateError("the cloud holds too few plant points to map")
    canopy = float(np.percentile(plants_xyz[:, 2], 95))
    none = np.zeros(len(clusters.means_m), bool)
    clusters = soil.HeightClusters(clusters.means_m, clusters.counts, none, none)
    return Soil(
        clusters, 0, surf, band, 0, plant_mask, plants_xyz, canopy, "stalk bases"
    )
