"""The soil: a RANSAC ground plane (orientation, any units) and a local soil surface.

Pure functions over numpy arrays; no files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class Plane:
    """n . p = d with n the unit up normal (cloud frame); threshold in cloud units."""

    normal: np.ndarray
    d: float
    threshold: float
    inlier_fraction: float
    # the soil's spread about the plane (cloud units), read from below it, where no
    # plant reaches: noise, roughness and ridges lie on both sides of the soil's
    # middle alike. inf where there is no soil to read
    soil_sigma: float = float("inf")
    # the plants' side was not clear: the two sides' reaches within UP_CLEAR of
    # each other (the other side is worth trying: see other_side)
    up_doubtful: bool = False

    def heights(self, xyz: np.ndarray) -> np.ndarray:
        return xyz @ self.normal - self.d


REACH_PCT = 0.5  # % of points at each end left out of the plants' reach
# the plants reach clearly further than the other side when by a quarter more: stray
# points a cloud scatters about its soil reach both sides alike, and where they are
# more than REACH_PCT of the points both reaches are theirs (a seedling field's
# plants stand no higher than an SfM cloud's strays lie below it)
UP_CLEAR = 1.25
# a stalk's bottom holds five points within its window; a stray point, one
SUPPORT_POINTS = 5


def fit_ground_plane(
    sample: np.ndarray, iterations: int, rng: np.random.Generator
) -> Plane:
    """RANSAC for the dominant plane, refined by least squares, oriented so plants are up.

    The inlier threshold is scale-free: a fraction of the plot's size, since the
    cloud may be dimensionless.
    """
    centre = np.median(sample, axis=0)
    q = sample - centre
    evals, evecs = np.linalg.eigh(np.cov(q[:: max(1, len(q) // 50_000)].T))
    n0 = evecs[:, 0]
    size = np.sqrt(12 * evals[2])  # side of a square plot with this variance
    thr = 0.004 * size
    score_set = q[rng.choice(len(q), min(len(q), 20_000), replace=False)]
    idx = rng.integers(0, len(q), (iterations, 3))
    a, b, c = q[idx[:, 0]], q[idx[:, 1]], q[idx[:, 2]]
    normals = np.cross(b - a, c - a)
    norm = np.linalg.norm(normals, axis=1)
    ok = norm > 1e-12
    normals[ok] /= norm[ok, None]
    ok &= np.abs(normals @ n0) > np.cos(np.radians(50))  # the soil is not a wall
    best_n, best_d, best = n0, 0.0, -1
    for n, p in zip(normals[ok], a[ok]):
        dist = np.abs(score_set @ n - p @ n)
        count = int(np.count_nonzero(dist < thr))
        if count > best:
            best, best_n, best_d = count, n, float(p @ n)
    n, d = best_n, best_d
    for _ in range(3):  # least-squares refinement on the inliers
        inl = q[np.abs(q @ n - d) < thr]
        if len(inl) < 3:
            break
        m = inl.mean(axis=0)
        n = np.linalg.svd(inl - m, full_matrices=False)[2][2]
        d = float(m @ n)
    return _oriented(q, centre, n, d, thr, choose=True)


def _oriented(q, centre, n, d, thr, choose: bool) -> Plane:
    """The plane n . q = d (``q`` the sample less ``centre``) as a Plane, its
    normal turned to the plants' side where ``choose``, else kept."""
    # up is the side the plants reach further to: tillage ridges, clods and noise
    # lie on both sides of the soil's middle, the plants on one only and higher than
    # the soil's relief. (Counting the points on each side, as this did, is a coin
    # toss on ridged soil, where the densest plane, the one RANSAC finds, lies along
    # the crests or along the furrows.) The reach is taken from the middle of the
    # soil band, and the 0.5 % of points at each end are left to stray points.
    h = q @ n - d
    band = np.abs(h) < 3 * thr
    h = h - (float(np.median(h[band])) if band.any() else 0.0)
    lo, hi = np.percentile(h, [REACH_PCT, 100 - REACH_PCT])
    if choose and -lo > hi:
        n, d, h, lo, hi = -n, -d, -h, -hi, -lo
    doubtful = bool(0 < -lo and 0 < hi and max(-lo, hi) < UP_CLEAR * min(-lo, hi))
    frac = float(np.mean(np.abs(q @ n - d) < thr))
    below = -h[band & (h < 0)]
    sigma = half_normal_sigma(below) if len(below) >= 100 else float("inf")
    return Plane(
        normal=n,
        d=d + float(centre @ n),
        threshold=thr,
        inlier_fraction=frac,
        soil_sigma=sigma if sigma > 0 else float("inf"),
        up_doubtful=doubtful,
    )


def other_side(sample: np.ndarray, plane: Plane) -> Plane:
    """``plane`` facing the other way, its soil read from that side: where the
    reaches could not tell the plants' side (``up_doubtful``) and the side they
    chose shows no crop in rows, the other side is read."""
    centre = np.median(sample, axis=0)
    n = -plane.normal
    return _oriented(
        sample - centre,
        centre,
        n,
        -plane.d - float(centre @ n),
        plane.threshold,
        choose=False,
    )


def half_normal_sigma(d: np.ndarray) -> float:
    """The sigma of distances ``d`` (>= 0) to one side of a normal's middle: a
    half-normal's median is 0.6745 sigma."""
    return float(np.median(d)) / 0.6745


def without_soil(sample: np.ndarray, plane: Plane) -> list[Plane]:
    """For a cloud without soil (cropped, or a TLS scan with the soil removed):
    planes moved to the cloud's bottom (the stalks' lowest points), pointing up,
    along the fitted plane's axis and along the cloud's +z. Such clouds mostly
    come from levelled sensors (TLS, ToF on a vehicle), whose +z is gravity's
    axis, the one plants stand along; the plane through the stalks' bases
    follows the field's slope instead. Up along the plane's axis is +z's side
    where the axis is near it; otherwise the side the plants stand on, as the
    plane fit found it."""
    n = plane.normal
    if abs(n[2]) >= 0.5 and n[2] < 0:
        n = -n
    axes = [n]
    if n[2] < np.cos(np.radians(0.5)):
        axes.append(np.array([0.0, 0.0, 1.0]))
    return [
        Plane(a, float(np.percentile(sample @ a, 0.5)), plane.threshold, 0.0)
        for a in axes
    ]


@dataclass(frozen=True)
class SoilSurface:
    """Soil height on a grid in the aligned frame (metres): z = grid[iy, ix]."""

    x0: float
    y0: float
    cell_m: float
    grid: np.ndarray
    sigma_m: float  # spread of soil points about the surface

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        fx = (np.asarray(x) - self.x0) / self.cell_m - 0.5  # values sit at cell centres
        fy = (np.asarray(y) - self.y0) / self.cell_m - 0.5
        return ndimage.map_coordinates(self.grid, [fy, fx], order=1, mode="nearest")


def fit_base_surface(xyz: np.ndarray, cell_m: float) -> SoilSurface:
    """Where the soil is absent: the plants' base from their lowest points, the
    lowest of each cell (its 2nd percentile, above the odd stray point), filled
    and smoothed across cells without plants."""
    x0, y0 = xyz[:, 0].min(), xyz[:, 1].min()
    ix = ((xyz[:, 0] - x0) / cell_m).astype(np.int64)
    iy = ((xyz[:, 1] - y0) / cell_m).astype(np.int64)
    nx = int(ix.max()) + 1
    low = xyz[_cell_lows(xyz[:, 2], iy * nx + ix)]
    return fit_soil_surface(low, cell_m, smooth_cells=1.5)


def _by_cell(z: np.ndarray, cell: np.ndarray):
    """The points sorted by cell, then by ``z`` within it: (order, each cell's
    first index into the order, its count)."""
    order = np.lexsort((z, cell))
    c = cell[order]
    starts = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    return order, starts, np.diff(np.r_[starts, len(c)])


def _cell_lows(z: np.ndarray, cell: np.ndarray) -> np.ndarray:
    """Index of each cell's low point: its 2nd percentile of ``z``, above the odd
    stray point; only cells of 5 points or more (a handful tells nothing)."""
    order, starts, counts = _by_cell(z, cell)
    pick = order[starts + (0.02 * (counts - 1)).astype(np.int64)]
    return pick[counts >= 5]


def _supported_lows(z: np.ndarray, cell: np.ndarray, k: int = SUPPORT_POINTS):
    """Index of each cell's lowest supported point: the lowest with ``k`` of the
    cell's points within a window above it, the window 2 cm or, in a cell too
    sparse for that, 1.5 times the span ``k`` of its points take in the middle
    half of its heights (a stray point far below does not widen it). A stray
    point below a stalk (a flying pixel, range noise) has no such support; a
    stalk's bottom does, however many leaves the cell holds over it (a
    percentile of the cell's points climbs the stalk by a share of its height
    when the leaves outnumber it). Only cells of ``k`` points or more."""
    order, starts, counts = _by_cell(z, cell)
    c, zs = cell[order], z[order]
    q1 = zs[starts + ((counts - 1) * 0.25).astype(np.int64)]
    q3 = zs[starts + ((counts - 1) * 0.75).astype(np.int64)]
    window = np.maximum(0.02, 1.5 * k * (q3 - q1) / np.maximum(counts / 2, 1))
    w = np.repeat(window, counts)
    # within a cell z is sorted; cells are far apart on this key
    key = c.astype(np.float64) * (4.0 * (np.ptp(zs) + w.max()) + 1.0) + zs
    n_above = np.searchsorted(key, key + w, side="right") - np.arange(len(key))
    first = np.where(n_above >= k, np.arange(len(key)), len(key))
    pick = np.minimum.reduceat(first, starts)
    ok = (counts >= k) & (pick < np.r_[starts[1:], len(key)])
    return order[pick[ok]]


def fit_row_base(
    xyz: np.ndarray, row_y: np.ndarray, row_spacing_m: float, cell_m: float
) -> SoilSurface | None:
    """Where the soil is absent: the stalks' base along each row, and between the
    rows a straight line from one row's base to the next (soil between two rows
    is as smooth as the rows' bases tell; nothing else in the cloud shows it).

    Along a row, the base of each cell (``cell_m`` long, a quarter spacing to
    either side of the row line) is its lowest supported point
    (``_supported_lows``), above the odd stray point; a cell without a plant holds its
    neighbours' leaves only, so a running median over three cells drops it, and
    cells without points take the line between their neighbours. None where no
    row holds two cells of points."""
    row_y = np.sort(np.asarray(row_y, float))
    x0, x1 = float(xyz[:, 0].min()), float(xyz[:, 0].max())
    y0, y1 = float(xyz[:, 1].min()), float(xyz[:, 1].max())
    nx = int((x1 - x0) / cell_m) + 1
    ix = np.minimum(((xyz[:, 0] - x0) / cell_m).astype(np.int64), nx - 1)
    d = xyz[:, 1:2] - row_y[None, :]
    row_of = np.argmin(np.abs(d), axis=1)
    near = np.abs(d[np.arange(len(xyz)), row_of]) < row_spacing_m / 4
    profiles, spread = [], []
    for r in range(len(row_y)):
        sel = near & (row_of == r)
        z, cells = xyz[sel, 2], ix[sel]
        low = np.full(nx, np.nan)
        if len(z):
            pick = _supported_lows(z, cells)
            low[cells[pick]] = z[pick]
        have = np.flatnonzero(np.isfinite(low))
        if len(have) < 2:
            profiles.append(low)
            continue
        med = ndimage.median_filter(low[have], size=3, mode="nearest")
        spread.append(low[have] - med)
        profiles.append(np.interp(np.arange(nx), have, med))
    good = [i for i, p in enumerate(profiles) if np.isfinite(p).all()]
    if not good:
        return None
    prof = np.array([profiles[i] for i in good])  # (rows, nx)
    ry = row_y[good]
    ny = int((y1 - y0) / cell_m) + 1
    yc = y0 + (np.arange(ny) + 0.5) * cell_m
    grid = np.empty((ny, nx))
    for j in range(nx):
        grid[:, j] = np.interp(yc, ry, prof[:, j])
    res = np.concatenate(spread) if spread else np.zeros(1)
    sigma_m = float(1.4826 * np.median(np.abs(res)))
    return SoilSurface(x0, y0, cell_m, grid, max(sigma_m, 1e-4))


def fit_soil_surface(
    xyz: np.ndarray, cell_m: float, smooth_cells: float = 1.0
) -> SoilSurface:
    """A robust soil surface from soil points: trimmed cell means, gaps filled smoothly."""
    x0, y0 = xyz[:, 0].min(), xyz[:, 1].min()
    ix = ((xyz[:, 0] - x0) / cell_m).astype(np.int64)
    iy = ((xyz[:, 1] - y0) / cell_m).astype(np.int64)
    nx, ny = int(ix.max()) + 1, int(iy.max()) + 1
    flat = iy * nx + ix
    z = xyz[:, 2]
    keep = np.ones(len(z), dtype=bool)
    for _ in range(3):  # trimmed mean: drop points far from their cell's mean
        cnt = np.bincount(flat[keep], minlength=nx * ny)
        s1 = np.bincount(flat[keep], z[keep], minlength=nx * ny)
        s2 = np.bincount(flat[keep], z[keep] ** 2, minlength=nx * ny)
        mean = s1 / np.maximum(cnt, 1)
        sd = np.sqrt(np.maximum(s2 / np.maximum(cnt, 1) - mean**2, 0))
        glob = np.median(sd[cnt > 3]) if np.any(cnt > 3) else 0.01
        keep = np.abs(z - mean[flat]) <= 2.5 * np.maximum(sd[flat], glob) + 1e-9
    cnt = cnt.reshape(ny, nx).astype(float)
    s1 = s1.reshape(ny, nx)
    # normalized convolution fills cells without soil (under plants, holes)
    grid = s1 / np.maximum(cnt, 1e-9)
    filled = cnt > 0
    for sigma in (smooth_cells, 3.0, 8.0, 20.0):
        w = ndimage.gaussian_filter(filled.astype(float), sigma)
        v = ndimage.gaussian_filter(np.where(filled, grid, 0.0), sigma)
        est = v / np.maximum(w, 1e-12)
        if sigma == smooth_cells:
            smooth = np.where(w > 0.05, est, np.nan)
        else:
            smooth = np.where(np.isnan(smooth) & (w > 1e-3), est, smooth)
    smooth = np.where(np.isnan(smooth), np.nanmedian(smooth), smooth)
    sigma_m = float(1.4826 * np.median(np.abs(z[keep] - smooth[iy[keep], ix[keep]])))
    return SoilSurface(float(x0), float(y0), cell_m, smooth, max(sigma_m, 1e-4))
