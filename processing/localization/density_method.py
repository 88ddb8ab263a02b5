"""The ToF paper's method (Vázquez-Arellano et al. 2018), on the same ground, rows
and soil stages as the voting method:

1. a bivariate point-density histogram of the plant points (those of the stalks'
   zone, the lowest STALK_ZONE_M) and its regional maxima;
2. a radius filter on the closest Euclidean distance between maxima (densest first,
   none closer than half the seed spacing to a kept one), and the row check;
3. single-plant segmentation: a cylinder of points around each maximum;
4. a local RANSAC plane through the lowest points in and around the cylinder strips
   the soil under the plant;
5. DBSCAN keeps the plant's own cluster (the one at the axis that reaches down to
   the soil); a maximum without one is a leaf of a neighbour, not a plant, unless
   the clusters on its axis (a stalk seen in pieces) reach the soil, which the row
   prior then weighs;
6. the stem at the middle of that cluster's lowest part, the height its top over
   the local soil plane (or the top of its stalk followed up from the stem, where
   the plant leans out of the cylinder);
7. the row tolerance from the field's strong plants, and the planter's spacing as
   a prior along each row (rowdp), as for the voting method.

Every point then carries the id of the plant it belongs to (``PlantMap.labels``).
It needs no stalk evidence beyond a plant that stands on the soil, so it also suits
clouds where stems are not resolved (photogrammetry of video from altitude).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from processing.cloud import PointCloud
from processing.errors import LocateError
from processing.fusion import voxel_keys
from processing.localization import field_frame as ff
from processing.localization import height_profile, row_search, rowdp, stems, validate
from processing.localization import map_output as mo
from processing.localization import row_refit as refit
from processing.localization.config import LocateConfig
from processing.localization.stems import Stem
from processing.plants import PlantMap

CELL_M = 0.005
SIGMA_M = 0.01  # histogram smoothing
MIN_PEAK = 0.1  # of the strong (90th percentile) maxima's density
EPS_SPACINGS = 5.0  # DBSCAN reach, in median point spacings
REACH = 0.35  # the cluster must come down to this share of the plant's height
FALLBACK = 0.6  # more maxima than this not on the soil: the stems are not resolved
# without stems: the density of the canopy above CANOPY_UPPER of its height, finer
# than with stems (CANOPY_SIGMA_M), its maxima within the lean of a plant's top
# from its row (field_frame.LEAN_DEG at canopy height) and no closer than
# CANOPY_RADIUS of half the seed spacing (the tops of neighbours leaning together
# come closer)
CANOPY_UPPER = 0.3
CANOPY_SIGMA_M = 0.015
CANOPY_RADIUS = 0.8
# The ToF paper's plants were V1-V4 seedlings (under 40 cm): the whole plant makes
# its histogram, densest at the stalk and whorl. A taller plant's leaves spread
# over its neighbours' places and fill the histogram there, so only the points of
# the stalks' zone count: the lowest 45 cm, where the stalk stands among the
# lowest leaves (the height the voting method caps its votes at)
STALK_ZONE_M = 0.45
# A stalk seen in pieces (holes, a sparse ToF return) breaks into several DBSCAN
# clusters, and the one nearest the axis may be the leaves above it. The clusters
# with a point this close to the maximum's axis are then the plant: a maize
# stalk's radius (1-3 cm across) and a centimetre of range noise
AXIS_M = 0.02
# open3d's DBSCAN lists every point's neighbours: a seedling scanned close holds
# thousands of points within the reach (held-out 1043: 14 k of a call's 17 k, 9 s a
# call, minutes a map). Where the points, binned in cells a quarter of the reach
# across (a cell's diagonal is 0.43 of the reach, so the cells keep the points'
# neighbours), hold DENSE_SHARE or more a cell on average, the cells are clustered
# instead, each weighted by its points
DENSE_CELLS = 4
DENSE_SHARE = 4  # below four points a cell, binning saves little of the work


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


def local_plane(pts: np.ndarray, rng, iters: int = 100, tol: float = 0.01):
    """RANSAC plane z = a x + b y + c through the lowest points: (a, b, c)."""
    low = pts[pts[:, 2] <= np.percentile(pts[:, 2], 30)]
    if len(low) < 3:
        return np.array([0.0, 0.0, float(np.min(pts[:, 2], initial=0.0))])
    best, best_n = None, -1
    a1 = np.column_stack([low[:, :2], np.ones(len(low))])
    for _ in range(iters):
        s = low[rng.choice(len(low), 3, replace=False)]
        try:
            coef = np.linalg.solve(np.column_stack([s[:, :2], np.ones(3)]), s[:, 2])
        except np.linalg.LinAlgError:
            continue
        if np.hypot(*coef[:2]) > 0.5:  # steeper than 27°: not soil
            continue
        n = int(np.sum(np.abs(a1 @ coef - low[:, 2]) < tol))
        if n > best_n:
            best, best_n = coef, n
    if best is None:
        return np.array([0.0, 0.0, float(np.median(low[:, 2]))])
    inl = np.abs(a1 @ best - low[:, 2]) < tol
    return np.linalg.lstsq(a1[inl], low[inl, 2], rcond=None)[0]


def dbscan(pts: np.ndarray, eps: float, min_points: int = 5) -> np.ndarray:
    """DBSCAN: a cluster label per point, -1 for noise. open3d's on the points;
    on a call denser than the reach can tell apart, scikit-learn's on cells of
    ``eps / DENSE_CELLS``, each cell weighted by its points (so a cell's core test
    counts what the points' would) and each point labelled as its cell."""
    keys = voxel_keys(pts, eps / DENSE_CELLS)
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    if len(counts) * DENSE_SHARE <= len(pts):
        from sklearn.cluster import DBSCAN

        centres = np.zeros((len(counts), pts.shape[1]))
        np.add.at(centres, inverse, pts)
        centres /= counts[:, None]
        fit = DBSCAN(eps=eps, min_samples=min_points).fit(centres, sample_weight=counts)
        return fit.labels_[inverse]
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts.astype(float)))
    return np.asarray(pc.cluster_dbscan(eps, min_points, print_progress=False))


def _segment(al_plane, h_soil, tree_all, x, y, r, band, rng, eps, axis_m=0.0):
    """The plant's points at (x, y): indices into the cloud, stem x, y, height.
    ``al_plane``: aligned points, z over the plane; ``h_soil``: z over the soil
    surface. With ``axis_m``, the plant is every cluster with a point that close
    to the axis, and its stem the middle of those points' lowest part."""
    idx = np.array(tree_all.query_ball_point([x, y], 2.0 * r), int)
    if len(idx) < 10:
        return None
    around = al_plane[idx]
    coef = local_plane(around, rng)  # the soil under and around the plant
    h_local = around[:, 2] - (around[:, :2] @ coef[:2] + coef[2])
    h = h_soil[idx]
    inside = np.hypot(around[:, 0] - x, around[:, 1] - y) <= r
    sel = inside & (h_local > band) & (h > band)  # soil stripped, both ways
    if sel.sum() < 8:
        return None
    pts = np.column_stack([around[sel, :2], h[sel]])
    lab = dbscan(pts, eps)
    if (lab < 0).all():
        return None
    # the plant's own cluster: the one holding the points nearest the axis
    d = np.hypot(pts[:, 0] - x, pts[:, 1] - y)
    near = lab[(lab >= 0) & (d <= np.percentile(d[lab >= 0], 20))]
    own = (
        np.bincount(near).argmax() if len(near) else np.bincount(lab[lab >= 0]).argmax()
    )
    mine = lab == own
    if axis_m > 0:
        on_axis = np.unique(lab[(lab >= 0) & (d <= axis_m)])
        if len(on_axis):
            mine = np.isin(lab, on_axis)
    top = float(np.percentile(pts[mine, 2], 99))
    low = mine & (pts[:, 2] <= band + REACH * top)
    if axis_m > 0:
        low &= d <= axis_m
    base = pts[low]
    if len(base) < 3 or pts[mine, 2].min() > band + REACH * top:
        return None  # it does not come down to the soil: a neighbour's leaf
    sx, sy = np.median(base[:, 0]), np.median(base[:, 1])
    return idx[np.flatnonzero(sel)[mine]], float(sx), float(sy), top, len(base)


def locate(cloud: PointCloud, cfg: LocateConfig, progress=None) -> PlantMap:
    cfg.validate()
    if len(cloud) < ff.MIN_POINTS:
        raise LocateError(
            f"only {len(cloud)} points: a plot needs at least {ff.MIN_POINTS}"
        )
    return ff.soil_fallback(_locate, cloud, cfg, progress)


def _locate(cloud: PointCloud, cfg: LocateConfig, progress=None) -> PlantMap:
    return refit.with_refits(_in_frame, cloud, cfg, progress)


def _in_frame(cloud, cfg, rng, timer, plane, rs, rot, upm, notes):
    """The map in this frame, and the stems the rows' refit reads (none where the
    cloud resolves no stems: the canopy's maxima are tops, carried off by lean)."""
    with timer.stage("align"):
        al, frame, row_y = ff.align(cloud.xyz, plane, rs, rot, upm)
    with timer.stage("soil"):
        sl = ff.separate_soil(al, cfg, rng, row_y)
    p = sl.plants_xyz
    half = cfg.seed_spacing_m / 2
    with timer.stage("votes"):  # the density histogram and its maxima
        low = p[p[:, 2] <= STALK_ZONE_M, :2]
        if not len(low):  # no plant point stands in the stalks' zone
            raise LocateError(ff.NONE_ON_ROWS)
        peaks = maxima(low, CELL_M, SIGMA_M, half)
    with timer.stage("extract"):  # the row check, then the radius filter
        tol = max(cfg.row_tolerance_m, 0.16 * cfg.row_spacing_m)
        kept = _on_rows(peaks, row_y, tol, half)
        if not len(kept):
            raise LocateError(ff.NONE_ON_ROWS)
    with timer.stage("stems"):  # segmentation, local soil, DBSCAN, height
        ground_z = sl.ground_z(al[:, 0], al[:, 1])
        al_soil = al.copy()
        al_soil[:, 2] = al[:, 2] + ground_z  # heights back over the aligned plane
        tree_all = cKDTree(al_soil[:, :2])
        spacing = _spacing(p)
        eps = float(np.clip(EPS_SPACINGS * spacing, 0.01, 0.05))
        measured, votes, members, penalty = [], [], [], []
        rejected = 0
        for x, y, v in kept:
            args = (al_soil, al[:, 2], tree_all, x, y, 0.8 * half, sl.band_m, rng, eps)
            seg, pen = _segment(*args), 0.0
            if seg is None and cfg.row_prior:  # a stalk in pieces, weighed by it
                seg, pen = _segment(*args, AXIS_M), rowdp.RULE_LOG_ODDS
            if seg is None:
                rejected += 1
                continue
            idx, sx, sy, top, nb = seg
            top = max(top, _tracked_top(al, tree_all, sx, sy, half, sl, cfg))
            measured.append(Stem(sx, sy, (0.0, 0.0), top, nb, len(idx), 1.0))
            votes.append(v)
            members.append(idx)
            penalty.append(pen)
        unresolved = rejected > FALLBACK * len(kept)
        if unresolved:  # stems not in the cloud: the canopy's own maxima
            measured, votes, members = _canopy_maxima(p, row_y, tol, half, sl)
        if not measured:
            raise LocateError("no plant stands on the soil under the density maxima")
        votes = np.array(votes)
        ok = np.ones(len(measured), bool)
        dropped, stem_tol = {"off_row": 0, "row_prior": 0}, tol
        xy = np.array([[m.x_m, m.y_m] for m in measured])
        if not unresolved and cfg.adaptive_row_tolerance:
            ok, stem_tol = validate.near_row_lines(
                xy, votes, np.array(penalty), row_y, tol, cfg
            )
            dropped["off_row"] = int((~ok).sum())
        if not unresolved and cfg.row_prior and ok.any():
            ev = rowdp.local_evidence(xy, votes, ok, row_y, cfg.seed_spacing_m)
            ok, dropped["row_prior"] = rowdp.keep_on_rows(
                xy, ev, ok, row_y, cfg.seed_spacing_m, np.array(penalty)
            )
        measured = [m for m, k in zip(measured, ok) if k]
        members = [m for m, k in zip(members, ok) if k]
        votes = votes[ok]
        ok = np.ones(len(measured), bool)
        doubles = np.zeros(len(measured), bool)
    with timer.stage("output"):
        plants, row_summaries, across = mo.plant_records(
            measured, votes, ok, doubles, sl, frame, row_y, cfg
        )
        labels = mo.point_labels(len(cloud), plants, measured, members, frame)
        prof = height_profile.profile(
            al_soil, sl.plant_mask, row_y, tol, segmented=labels >= 0
        )
        canopy, extent = mo.canopy_raster(al, sl.plant_mask)
    stats = {
        "points": len(cloud),
        "plant_points": int(sl.plant_mask.sum()),
        "soil_points": sl.soil_points,
        "ground_plane_inliers": round(plane.inlier_fraction, 4),
        "soil_sigma_m": round(sl.surface.sigma_m, 4) if sl.surface else None,
        "height_base": sl.base,
        "hough_contrast": round(rs.hough_contrast, 4),
        "hough_slices_agreeing": rs.slices_agreeing,
        "row_tolerance_m": round(stem_tol, 4),
        "density_maxima": len(peaks),
        "after_radius_filter": len(kept),
        "rejected": {"not_on_the_soil": rejected, **dropped},
        "stems_resolved": not unresolved,
        "stems_across_rows": across,
        "canopy_height_p95_m": round(sl.canopy_m, 4),
        "segmented_points": int((labels >= 0).sum()),
        "height_m": mo.describe(np.array([q.height_m for q in plants])),
        "timings_s": timer.timings,
        "rows_refitted": notes,
    }
    pm = mo.plant_map(
        plants,
        row_summaries,
        frame,
        rot,
        rs,
        upm,
        cfg,
        stats,
        canopy,
        extent,
        labels=labels,
        profile=prof,
    )
    xy = np.array([[m.x_m, m.y_m] for m in measured]).reshape(-1, 2)
    return pm, (xy, votes, np.full(len(xy), not unresolved), row_y)


def _on_rows(peaks: np.ndarray, row_y: np.ndarray, tol: float, radius: float):
    """The maxima within ``tol`` of a row, not too faint against the strong ones
    (MIN_PEAK of their 90th percentile), through the radius filter."""
    d_row = np.min(np.abs(peaks[:, 1, None] - row_y[None, :]), axis=1)
    on_row = peaks[d_row <= tol]
    if not len(on_row):
        return on_row
    on_row = on_row[on_row[:, 2] >= MIN_PEAK * np.percentile(on_row[:, 2], 90)]
    return on_row[radius_filter(on_row, radius)]


def _tracked_top(al, tree_all, sx, sy, half: float, sl, cfg: LocateConfig) -> float:
    """The top of the stalk followed up from the stem (stems' track, as the voting
    method measures it). A plant whose top leans out of its cylinder (15 degrees
    at 2 m is half a metre) leaves its segment's top low; the track follows the
    lean up to a quarter of the canopy's height off the stem."""
    reach = 0.8 * half + 0.25 * sl.canopy_m
    idx = np.array(tree_all.query_ball_point([sx, sy], reach), int)
    wide = al[idx] if len(idx) else np.zeros((0, 3))
    wide = wide[wide[:, 2] > sl.band_m]
    radius = max(0.04, cfg.stalk_diameter_m)  # the voting method's height radius
    return stems.stalk_top(wide, sx, sy, radius, sl.canopy_m)


def _canopy_maxima(p, row_y, tol, half, sl):
    """Where the cloud holds leaves but not stems (photogrammetry from altitude):
    maxima of the upper canopy's density (the plant is the mass of leaves round
    its whorl), unvalidated; heights from a cylinder round each. A maximum is the
    plant's top, which stands within its lean of the row: leaves of neighbours
    lying across the row make maxima further out (measured on a video's cloud:
    the true ones a median 2 cm from the row's line, the false ones 10 cm)."""
    upper = p[p[:, 2] >= CANOPY_UPPER * sl.canopy_m]
    if len(upper) < 100:
        return [], [], []
    lean = 0.01 + sl.canopy_m * np.tan(np.radians(row_search.LEAN_DEG))
    kept = _on_rows(
        maxima(upper[:, :2], 0.01, CANOPY_SIGMA_M, half),
        row_y,
        min(tol, lean),
        CANOPY_RADIUS * half,
    )
    plant_idx = np.flatnonzero(sl.plant_mask)
    tree = cKDTree(p[:, :2])
    measured, votes, members = [], [], []
    for x, y, v in kept:
        idx = np.array(tree.query_ball_point([x, y], half), int)
        z = p[idx, 2] if len(idx) else np.zeros(1)
        measured.append(
            Stem(
                float(x),
                float(y),
                (0.0, 0.0),
                float(np.percentile(z, 98)),
                0,
                len(idx),
                0.0,
            )
        )
        votes.append(v)
        members.append(plant_idx[idx])
    return measured, votes, members


def _spacing(p: np.ndarray) -> float:
    """Median nearest-neighbour distance of (a sample of) the plant points."""
    s = p[:: max(1, len(p) // 20000)]
    d, _ = cKDTree(s).query(s, k=2)
    return float(np.median(d[:, 1])) * np.sqrt(max(1, len(p) // 20000))
