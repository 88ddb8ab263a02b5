"""The height profile along each row (the ToF paper): plant and soil points are
rasterized separately, each with its own cell width (fine for the plants, coarse for
the sparse soil under them), the soil raster is meshed (a Delaunay triangulation of
its cells, linear over each triangle), and every plant cell's top is measured to the
soil mesh below it. Along each row the profile is the tallest plant cell in each
step of the row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PLANT_CELL_M = 0.01
SOIL_CELL_M = 0.05


@dataclass(frozen=True)
class Profile:
    row: np.ndarray  # (N,) row index
    x_m: np.ndarray  # along the row, aligned frame
    height_m: np.ndarray  # tallest plant over the soil mesh there (NaN: no plant)

    def at(self, row: int, x: float, half_width: float) -> float:
        sel = (self.row == row) & (np.abs(self.x_m - x) <= half_width)
        h = self.height_m[sel]
        return float(np.nanmax(h)) if np.isfinite(h).any() else float("nan")


def _raster(xy, z, cell, lo, shape, how):
    ij = ((xy - lo) / cell).astype(int)
    ok = (ij >= 0).all(1) & (ij[:, 0] < shape[0]) & (ij[:, 1] < shape[1])
    out = np.full(shape, np.nan)
    flat = ij[ok, 0] * shape[1] + ij[ok, 1]
    vals = z[ok]
    if how == "max":
        o = np.full(shape[0] * shape[1], -np.inf)
        np.maximum.at(o, flat, vals)
    else:  # median per cell: robust soil
        o = np.full(shape[0] * shape[1], np.nan)
        order = np.argsort(flat, kind="stable")
        f, v = flat[order], vals[order]
        starts = np.flatnonzero(np.r_[True, np.diff(f) > 0])
        ends = np.r_[starts[1:], len(f)]
        for s, e in zip(starts, ends):
            o[f[s]] = np.median(v[s:e])
    o = o.reshape(shape)
    out[np.isfinite(o)] = o[np.isfinite(o)]
    return out


def soil_mesh(soil_xyz: np.ndarray, cell: float = SOIL_CELL_M):
    """The soil raster meshed: f(x, y) -> soil z (linear over Delaunay triangles of
    the cells, nearest cell outside their hull)."""
    # imported here: scipy.interpolate takes a quarter second, and only the
    # density method's profile needs it
    from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator

    lo = soil_xyz[:, :2].min(0)
    shape = tuple(((soil_xyz[:, :2].max(0) - lo) / cell).astype(int) + 1)
    r = _raster(soil_xyz[:, :2], soil_xyz[:, 2], cell, lo, shape, "median")
    ii, jj = np.nonzero(np.isfinite(r))
    pts = np.column_stack([lo[0] + (ii + 0.5) * cell, lo[1] + (jj + 0.5) * cell])
    lin = LinearNDInterpolator(pts, r[ii, jj])
    near = NearestNDInterpolator(pts, r[ii, jj])

    def f(x, y):
        q = np.column_stack([x, y])
        z = lin(q)
        bad = ~np.isfinite(z)
        if bad.any():
            z[bad] = near(q[bad])
        return z

    return f


def profile(
    al: np.ndarray,
    plant_mask: np.ndarray,
    row_y: np.ndarray,
    tolerance_m: float,
    plant_cell: float = PLANT_CELL_M,
    soil_cell: float = SOIL_CELL_M,
    segmented: np.ndarray | None = None,
) -> Profile:
    """``al``: aligned points (x along the rows, z over any plane); the profile of
    each row in steps of ``plant_cell``. The soil is what ``plant_mask`` leaves;
    the plants, where ``segmented`` is given, only the points of a plant's own
    cluster (no floating blob or outlier)."""
    soil = al[~plant_mask]
    plants = al[plant_mask if segmented is None else segmented]
    ground = soil_mesh(soil, soil_cell)
    lo = plants[:, :2].min(0)
    shape = tuple(((plants[:, :2].max(0) - lo) / plant_cell).astype(int) + 1)
    top = _raster(plants[:, :2], plants[:, 2], plant_cell, lo, shape, "max")
    # a cell's top needs company: a lone point (a floating outlier) is not a plant
    ij = ((plants[:, :2] - lo) / plant_cell).astype(int)
    count = np.zeros(shape)
    np.add.at(count, (ij[:, 0], ij[:, 1]), 1)
    top[count < 3] = np.nan
    ii, jj = np.nonzero(np.isfinite(top))
    cx, cy = lo[0] + (ii + 0.5) * plant_cell, lo[1] + (jj + 0.5) * plant_cell
    h = top[ii, jj] - ground(cx, cy)
    rows, xs, hs = [], [], []
    for r, y in enumerate(row_y):
        sel = np.abs(cy - y) <= tolerance_m
        steps = (
            np.arange(cx[sel].min(), cx[sel].max() + plant_cell, plant_cell)
            if sel.any()
            else []
        )
        best = np.full(len(steps), np.nan)
        if len(steps):
            k = np.clip(
                ((cx[sel] - steps[0]) / plant_cell).round().astype(int),
                0,
                len(steps) - 1,
            )
            np.fmax.at(best, k, h[sel])
        if len(steps) >= 3:  # single-step spikes off: a median of three steps
            from scipy.ndimage import median_filter

            filled = np.nan_to_num(best, nan=0.0)
            med = median_filter(filled, size=3, mode="nearest")
            best = np.where(
                np.isfinite(best), np.minimum(best, np.maximum(med, 0)), np.nan
            )
        rows.append(np.full(len(steps), r))
        xs.append(np.asarray(steps, float))
        hs.append(best)
    return Profile(np.concatenate(rows), np.concatenate(xs), np.concatenate(hs))
