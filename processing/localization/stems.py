"""Per-plant measurements: the stem base from the fitted stalk axis, and the height.

Aligned metric frame (x along rows, y across, z over the local soil, metres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_LEAN = np.tan(np.radians(25.0))
# A standing stalk leans under 15 degrees (lodging is scored from 30): an axis
# leaning more that carries the base far from its votes' peak follows a leaf
STANDING_LEAN = np.tan(np.radians(15.0))
# a quarter of the height climbed: two or three internodes of a maize plant
GAP_SHARE = 0.25
GAP_POINTS = 5.0  # points strewn evenly leave a gap five spacings long once in 150


@dataclass(frozen=True)
class Stem:
    x_m: float
    y_m: float
    lean_xy: tuple[float, float]  # axis drift per metre of height
    height_m: float
    base_points: int  # points near the soil along the axis (stem evidence)
    axis_points: int
    continuity: float  # share of height levels, soil to its top, with stalk points
    # the third-highest point over its base, within the continuity's disc: how high
    # anything stands in its column, a leaf over it or its stalk beyond a gap
    column_top_m: float = 0.0


class PlantPoints:
    """The plant points binned on an XY grid, for per-plant queries: each grid
    row's cells lie together, so a disc's points are a few slices, where a k-d
    tree's lists of indices took most of the stems' time."""

    # a plot of a hectare at most holds a few million cells of a few centimetres
    MAX_CELLS = 4_000_000

    def __init__(self, xyz: np.ndarray, cell_m: float = 0.05):
        xy = xyz[:, :2]
        # column by column: numpy reduces an (N, 3) array over its rows 7x slower
        lo = [xy[:, i].min() for i in (0, 1)] if len(xy) else [0.0, 0.0]
        hi = [xy[:, i].max() for i in (0, 1)] if len(xy) else [0.0, 0.0]
        self.lo = np.array(lo, dtype=xyz.dtype)
        span = np.array(hi, dtype=xyz.dtype) - self.lo
        cell = max(cell_m, float(np.sqrt(np.prod(span + cell_m) / self.MAX_CELLS)))
        self.inv = 1.0 / cell
        self.nx = int(span[0] * self.inv) + 1
        self.ny = int(span[1] * self.inv) + 1
        c = ((xy - self.lo) * self.inv).astype(np.int32)  # >= 0: floor
        np.minimum(c, np.array([self.nx - 1, self.ny - 1], dtype=np.int32), out=c)
        ids = c[:, 1] * np.int32(self.nx) + c[:, 0]
        self.xyz = xyz[np.argsort(ids)]
        counts = np.bincount(ids, minlength=self.nx * self.ny)
        self.starts = np.concatenate([[0], np.cumsum(counts)])

    def near(self, x: float, y: float, r: float) -> np.ndarray:
        """The points within ``r`` of (x, y) in the plane."""
        # a ten-thousandth of a cell wider: the cells were read in float32
        c0 = np.floor((np.array([x - r, y - r]) - self.lo) * self.inv - 1e-4)
        c1 = np.floor((np.array([x + r, y + r]) - self.lo) * self.inv + 1e-4)
        c0, c1 = c0.astype(int), c1.astype(int)
        x0, x1 = max(c0[0], 0), min(c1[0], self.nx - 1)
        y0, y1 = max(c0[1], 0), min(c1[1], self.ny - 1)
        if x0 > x1 or y0 > y1:
            return self.xyz[:0]
        parts = [
            self.xyz[
                self.starts[cy * self.nx + x0] : self.starts[cy * self.nx + x1 + 1]
            ]
            for cy in range(y0, y1 + 1)
        ]
        p = np.concatenate(parts) if len(parts) > 1 else parts[0]
        return p[(p[:, 0] - x) ** 2 + (p[:, 1] - y) ** 2 <= r * r]


def _fit_axis(
    p: np.ndarray, x: float, y: float, z_cap: float, radii: tuple[float, ...]
):
    """Weighted line fit x(z), y(z) through the stalk points, shrinking the radius."""
    ax, ay, bx, by = x, y, 0.0, 0.0
    sel = p[:0]
    for r in radii:
        cx = ax + bx * p[:, 2]
        cy = ay + by * p[:, 2]
        d = np.hypot(p[:, 0] - cx, p[:, 1] - cy)
        m = (d < r) & (p[:, 2] < z_cap)
        if m.sum() < 12:
            break
        sel = p[m]
        w = 1.0 / (1.0 + (d[m] / (0.5 * r)) ** 2)  # Cauchy weights: leaves pull less
        a = np.column_stack([np.ones(len(sel)), sel[:, 2]]) * w[:, None]
        sol_x = np.linalg.lstsq(a, sel[:, 0] * w, rcond=None)[0]
        sol_y = np.linalg.lstsq(a, sel[:, 1] * w, rcond=None)[0]
        if np.ptp(sel[:, 2]) < 0.03:  # too short to measure a lean
            sol_x = [np.average(sel[:, 0], weights=w), 0.0]
            sol_y = [np.average(sel[:, 1], weights=w), 0.0]
        bx = float(np.clip(sol_x[1], -MAX_LEAN, MAX_LEAN))
        by = float(np.clip(sol_y[1], -MAX_LEAN, MAX_LEAN))
        ax = float(sol_x[0] + (sol_x[1] - bx) * np.average(sel[:, 2], weights=w))
        ay = float(sol_y[0] + (sol_y[1] - by) * np.average(sel[:, 2], weights=w))
    return ax, ay, bx, by, len(sel)


def _axis_miss(
    ax: float, ay: float, bx: float, by: float, x: float, y: float, z_cap: float
) -> float:
    """How far the axis passes from (x, y), the votes' peak, at its closest within
    the votes' window: a leaning stalk's base stands off its peak by its lean times
    the height its points were seen at, but it passes through the peak; a
    neighbour's stalk does not."""
    bb = bx * bx + by * by
    z = (
        0.0
        if bb == 0
        else float(np.clip(((x - ax) * bx + (y - ay) * by) / bb, 0, z_cap))
    )
    return float(np.hypot(ax + bx * z - x, ay + by * z - y))


def _drop_floating(zs: np.ndarray, gap_m: float) -> np.ndarray:
    """Drop small clusters above a wide gap (floating blobs over a plant)."""
    while len(zs) > 10:
        gaps = np.diff(zs)
        big = np.flatnonzero(gaps > gap_m)
        if not len(big) or len(zs) - (big[-1] + 1) > max(10, 0.05 * len(zs)):
            break
        zs = zs[: big[-1] + 1]
    return zs


def supported_top(z: np.ndarray, window_m: float = 0.02, min_points: int = 4) -> float:
    """The highest height with ``min_points`` points within ``window_m`` below it:
    a floating outlier above a plant does not count as its top."""
    if len(z) == 0:
        return 0.0
    zs = _drop_floating(np.sort(z), max(0.06, 0.1 * float(np.ptp(z))))
    below = np.arange(len(zs)) - np.searchsorted(zs, zs - window_m) + 1
    ok = np.flatnonzero(below >= min(min_points, len(zs)))
    if not len(ok):
        return float(zs[-1])
    # the top of a noisy surface: a few points below the highest supported one
    return float(zs[max(ok[-1] - 3, 0)])


def unmeasured(x: float, y: float) -> Stem:
    return Stem(x, y, (0.0, 0.0), 0.0, 0, 0, 0.0)


def measure_stem(
    pp: PlantPoints,
    x: float,
    y: float,
    stalk_diameter_m: float,
    z_cap_m: float,
    base_band_m: tuple[float, float],
    refine: bool,
    height_radius_m: float,
    search_m: float,
    canopy_m: float = 1.0,
    with_height: bool = True,
) -> Stem:
    """Measure one plant near the voted location (x, y); without its height (and
    the wider search its leaning top needs) when ``with_height`` is False."""
    reach = search_m + (0.25 * canopy_m if with_height else 0.0)
    wide = pp.near(x, y, reach)  # the top of a leaning plant too
    p = wide[np.hypot(wide[:, 0] - x, wide[:, 1] - y) < search_m]
    if refine and len(p):
        r0 = max(1.2 * stalk_diameter_m, 0.03)
        ax, ay, bx, by, n_axis = _fit_axis(p, x, y, z_cap_m, (r0 * 1.6, r0, 0.7 * r0))
        off = np.hypot(ax - x, ay - y) > search_m * 0.6
        if _axis_miss(ax, ay, bx, by, x, y, z_cap_m) > search_m * 0.6 or (
            off and np.hypot(bx, by) > STANDING_LEAN
        ):
            # ran off to a neighbour, or along a leaf rising from the stalk
            ax, ay, bx, by = x, y, 0.0, 0.0
    else:
        ax, ay, bx, by, n_axis = x, y, 0.0, 0.0, 0
    if len(p) == 0:
        return Stem(x, y, (0.0, 0.0), 0.0, 0, 0, 0.0)
    d = np.hypot(p[:, 0] - (ax + bx * p[:, 2]), p[:, 1] - (ay + by * p[:, 2]))
    lo, hi = base_band_m
    in_disc = d < max(stalk_diameter_m, 0.02)  # the stalk's column about its axis
    column = p[in_disc, 2]
    base = int(np.count_nonzero((column > lo) & (column < hi)))
    top = (
        _track_top(wide, ax, ay, bx, by, z_cap_m, height_radius_m, canopy_m)
        if with_height
        else z_cap_m
    )
    return Stem(
        ax,
        ay,
        (bx, by),
        top,
        base,
        n_axis,
        _continuity(column, lo, min(top, z_cap_m)),
        float(np.partition(column, -3)[-3]) if len(column) >= 3 else 0.0,
    )


def _track_top(
    p: np.ndarray,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    z_cap: float,
    radius: float,
    canopy_m: float,
) -> float:
    """Follow the stalk up from the soil, slice by slice, re-centring on its points
    (a lean that bends is followed), until the plant ends; its supported top.

    Points off the track (a neighbour's leaves, floating outliers) are never seen.
    """
    if len(p) == 0:
        return 0.0
    dz = max(0.01, canopy_m / 40)
    order = np.argsort(p[:, 2])
    p = p[order]
    edges = np.searchsorted(p[:, 2], np.arange(0.0, p[-1, 2] + 2 * dz, dz))
    cx, cy, vx, vy = ax, ay, bx, by
    empty, taken, n_taken = 0, [], 0
    for k in range(len(edges) - 1):
        z = (k + 0.5) * dz
        # a gap the stalk may cross unseen: 12 cm, a share of the height climbed
        # (a leaf that hides the stalk, or a patch the sensor lost, spans a share
        # of the plant's internodes, which grow with it), or GAP_POINTS of the
        # track's own spacing between points (a sparse cloud's stalk is a few
        # points a decimetre), whichever is most
        spacing = z / n_taken if n_taken else 0.0
        gap_m = max(0.12, GAP_SHARE * z, GAP_POINTS * spacing)
        gap_allowed = max(3, int(np.ceil(gap_m / dz)))
        sl = p[edges[k] : edges[k + 1]]
        px, py = ax + bx * z, ay + by * z  # the fitted axis
        if z > z_cap:  # above the fit: follow the points
            px, py = cx + vx * dz, cy + vy * dz
        m = (
            np.hypot(sl[:, 0] - px, sl[:, 1] - py) < radius
            if len(sl)
            else np.zeros(0, bool)
        )
        if not m.any():
            empty += 1 if taken else 0  # gaps count once the stalk has begun
            if empty > gap_allowed:
                break
            cx, cy = px, py
            continue
        empty = 0
        taken.append(sl[m, 2])
        n_taken += len(taken[-1])
        if z > z_cap:
            nx, ny = float(np.mean(sl[m, 0])), float(np.mean(sl[m, 1]))
            nx, ny = 0.5 * (nx + px), 0.5 * (ny + py)  # damped: leaves pull a little
            cx, cy = nx, ny
        else:
            cx, cy = px, py
    return supported_top(np.concatenate(taken)) if taken else 0.0


def stalk_top(p: np.ndarray, x: float, y: float, radius: float, canopy_m: float):
    """The supported top of the stalk standing at (x, y), followed up through the
    points ``p`` (heights over the soil) from the soil, with no fitted axis."""
    return _track_top(p, x, y, 0.0, 0.0, 0.0, radius, canopy_m)


def _continuity(z: np.ndarray, lo: float, hi: float, level_m: float = 0.015) -> float:
    """A stalk stands continuously from the soil up; a leaf crosses a few levels.
    The share of height levels (16, or fewer of 1.5 cm on a small plant) with points."""
    if hi <= lo:
        return 0.0
    levels = int(np.clip((hi - lo) / level_m, 2, 16))
    idx = ((z[(z > lo) & (z < hi)] - lo) / (hi - lo) * levels).astype(int)
    return len(np.unique(idx)) / levels
