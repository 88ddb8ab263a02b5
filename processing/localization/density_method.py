"""The ToF paper's way of finding stems (Vázquez-Arellano et al. 2018), on the same
ground, rows and soil stages as the voting method: a bivariate point-density
histogram of the plant points, its regional maxima, a radius filter on the closest
Euclidean distance between maxima, and per plant a cylinder of points whose height
over the soil is the plant's height.

It needs no stalk evidence near the soil, so it suits clouds where the stems are
not resolved (photogrammetry of video from altitude) and the plant is seen as the
mass of its leaves around the whorl.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from processing.cloud import PointCloud
from processing.errors import LocateError
from processing.localization import voting_method as vm
from processing.localization.config import LocateConfig
from processing.localization.stems import Stem
from processing.plants import PlantMap

CELL_M = 0.01
SIGMA_M = 0.02  # histogram smoothing
UPPER = 0.3  # of the canopy height: the histogram counts the plant above this
MIN_PEAK = 0.2  # of the strong (90th percentile) maxima's density


def maxima(xy: np.ndarray, cell: float, sigma: float, window: float):
    """Regional maxima of the smoothed density of ``xy``: (x, y, density), densest
    first."""
    lo = xy.min(0)
    ij = ((xy - lo) / cell).astype(int)
    shape = ij.max(0) + 1
    h = np.zeros((shape[1], shape[0]))
    np.add.at(h, (ij[:, 1], ij[:, 0]), 1.0)
    g = ndimage.gaussian_filter(h, sigma / cell)
    size = max(3, int(window / cell) | 1)
    pk = (g == ndimage.maximum_filter(g, size=size)) & (g > 0)
    iy, ix = np.nonzero(pk)
    v = g[iy, ix]
    o = np.argsort(-v, kind="stable")
    return np.column_stack(
        [lo[0] + (ix[o] + 0.5) * cell, lo[1] + (iy[o] + 0.5) * cell, v[o]]
    )


def radius_filter(peaks: np.ndarray, radius: float) -> np.ndarray:
    """Densest first, drop a maximum whose closest kept maximum is within radius."""
    kept: list[int] = []
    for i, (x, y, _) in enumerate(peaks):
        if kept:
            k = peaks[kept]
            if np.min(np.hypot(k[:, 0] - x, k[:, 1] - y)) < radius:
                continue
        kept.append(i)
    return np.array(kept, int)


def locate(cloud: PointCloud, cfg: LocateConfig, progress=None) -> PlantMap:
    cfg.validate()
    if len(cloud) < vm.MIN_POINTS:
        raise LocateError(
            f"only {len(cloud)} points: a plot needs at least {vm.MIN_POINTS}"
        )
    rng = np.random.default_rng(cfg.seed)
    timer = vm._Timer(progress)
    plane, rs, rot, upm = vm._find_frame(cloud.xyz, cfg, rng, timer)
    with timer.stage("align"):
        al, frame, row_y = vm._align(cloud.xyz, plane, rs, rot, upm)
    with timer.stage("soil"):
        sl = vm._separate_soil(al, cfg, rng)
    p = sl.plants_xyz
    with timer.stage("votes"):  # the density histogram and its maxima
        upper = p[p[:, 2] >= UPPER * sl.canopy_m]
        if len(upper) < 100:
            raise LocateError("too few plant points above the soil to find plants")
        peaks = maxima(upper[:, :2], CELL_M, SIGMA_M, cfg.seed_spacing_m / 2)
    with timer.stage("extract"):
        tol = max(cfg.row_tolerance_m, 0.16 * cfg.row_spacing_m)
        d_row = np.min(np.abs(peaks[:, 1, None] - row_y[None, :]), axis=1)
        on_row = peaks[d_row <= tol]
        if not len(on_row):
            raise LocateError("rows were found but no plant stands on them")
        strong = np.percentile(on_row[:, 2], 90)
        on_row = on_row[on_row[:, 2] >= MIN_PEAK * strong]
        kept = on_row[radius_filter(on_row, cfg.seed_spacing_m / 2)]
    with timer.stage("stems"):  # each plant's cylinder: its height over the soil
        from scipy.spatial import cKDTree

        tree = cKDTree(p[:, :2])
        measured, votes = [], []
        for x, y, v in kept:
            idx = tree.query_ball_point([x, y], cfg.seed_spacing_m / 2)
            z = p[idx, 2] if idx else np.zeros(1)
            measured.append(
                Stem(
                    float(x),
                    float(y),
                    (0.0, 0.0),
                    float(np.percentile(z, 98)),
                    len(idx),
                    len(idx),
                    1.0,
                )
            )
            votes.append(v)
        votes = np.array(votes)
        ok = np.ones(len(kept), bool)
        doubles = np.zeros(len(kept), bool)
    with timer.stage("output"):
        plants, row_summaries = vm._plant_records(
            measured, votes, ok, doubles, sl, frame, row_y, cfg
        )
        canopy, extent = vm._canopy_raster(al, sl.plant_mask)
    stats = {
        "points": len(cloud),
        "plant_points": int(sl.plant_mask.sum()),
        "soil_points": sl.soil_points,
        "ground_plane_inliers": round(plane.inlier_fraction, 4),
        "soil_sigma_m": round(sl.surface.sigma_m, 4) if sl.surface else None,
        "hough_contrast": round(rs.hough_contrast, 4),
        "row_tolerance_m": round(tol, 4),
        "density_maxima": len(peaks),
        "canopy_height_p95_m": round(sl.canopy_m, 4),
        "height_m": vm._describe(np.array([q.height_m for q in plants])),
        "timings_s": timer.timings,
    }
    return PlantMap(
        plants=plants,
        rows=row_summaries,
        frame=frame,
        row_azimuth_deg=None,
        row_angle_input_deg=float(np.degrees(np.arctan2(rot[0, 1], rot[0, 0]))),
        measured_row_spacing=float(rs.spacing),
        units_note=vm._units_note(upm, cfg.units),
        stats=stats,
        canopy=canopy,
        canopy_extent=extent,
    )
