"""The drone paper's method, end to end: cloud in, plant map out.

RANSAC ground plane -> Hough rows -> scale from the row spacing -> alignment ->
K-means soil clusters (over a local soil surface) -> cylinder voting -> iterative
extraction with the row check and suppression -> stem base and height per plant.
"""

from __future__ import annotations

import logging
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from processing.cloud import PointCloud
from processing.errors import LocateError
from processing.localization import (
    ground,
    rowdp,
    rows,
    soil,
    stems,
    validate,
    voting,
)
from processing.localization.config import UNITS_PER_M, LocateConfig
from processing.plants import Frame, PlantDetection, PlantMap, RowSummary

log = logging.getLogger("processing")
MIN_POINTS = 2000
MIN_COMB = 0.06  # a comb less clear than this is no rows
TOPS_PCT = 70  # the plants' tops: their points above this percentile of height
LEAN_DEG = 6.0  # how far a plant's top leans off its row, at most
CLEAR_COMB = 0.25  # a comb this clear needs no second look low or high in the canopy


# Rules that weigh against a candidate in the row prior instead of rejecting it:
# a leaf's peak beside a stronger plant, a base without stem points; each counts
# as the log-odds of a rule right nineteen times in twenty
SOFT_RULES = ("leaf_of_neighbour", "no_stem")
RULE_LOG_ODDS = float(np.log(19.0))

STAGES = ("ground", "rows", "align", "soil", "votes", "extract", "stems", "output")


class _Timer:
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
        self.timings[name] = round(time.perf_counter() - t0, 4)
        log.info("stage %-8s %.2f s", name, self.timings[name])


def _plane_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.eye(3)[int(np.argmin(np.abs(n)))]
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def _units_note(units_per_m: float, given: str) -> str:
    if given != "auto":
        return f"given as {given}"
    for name, upm in UNITS_PER_M.items():
        if abs(units_per_m / upm - 1) < 0.03:
            return f"looks like {name} (measured {units_per_m:.4g} units/m)"
    return f"dimensionless: {units_per_m:.4g} units per metre ({100 / units_per_m:.4g} cm per unit)"


def _clearer(rs, uv: np.ndarray, part: np.ndarray, s_range):
    """``rs``, or the rows of the points in ``part`` where their comb is clearer;
    looked for only while ``rs`` is unclear (under CLEAR_COMB) and ``part`` holds
    over 1000 points."""
    if part.sum() <= 1000 or (rs is not None and rs.hough_contrast >= CLEAR_COMB):
        return rs
    other = rows.find_rows(uv[part], s_range, uv_count=uv)
    if other is not None and (rs is None or other.hough_contrast > rs.hough_contrast):
        return other
    return rs


def _find_frame(xyz: np.ndarray, cfg: LocateConfig, rng, timer: _Timer):
    sample = xyz[rng.integers(0, len(xyz), min(len(xyz), cfg.fit_sample))]
    with timer.stage("ground"):
        plane = ground.fit_ground_plane(sample, cfg.ransac_iterations, rng)
        if cfg.soil == "absent":
            plane = ground.without_soil(sample, plane)
    with timer.stage("rows"):
        n = plane.normal
        e1, e2 = _plane_basis(n)
        h = plane.heights(sample)
        uv_all = np.column_stack([sample @ e1, sample @ e2])
        keep = (h > 3 * plane.threshold) & (h < np.percentile(h, 99.9))
        if keep.sum() < 300:
            raise LocateError(NO_PLANTS + ": the cloud looks like bare ground")
        uv = uv_all[keep]
        span = np.ptp(np.percentile(uv, [0.5, 99.5], axis=0), axis=0).max()
        if cfg.units == "auto":  # at least three rows, at most forty
            s_range = (span / 40, span / 2.2)
        else:
            s = cfg.row_spacing_m * UNITS_PER_M[cfg.units]
            s_range = (0.85 * s, 1.15 * s)
            if s > span / 1.5:
                raise LocateError(
                    f"the cloud spans {span:.3g} {cfg.units}, less than two rows at "
                    f"{cfg.row_spacing_m} m: check --units or --row-spacing"
                )
        # rows may show best low down, where stalks stand apart and a closed canopy
        # does not fill the space between rows: try both, keep the clearer comb
        hk = h[keep]
        rs = rows.find_rows(uv, s_range)
        rs = _clearer(rs, uv, hk < np.percentile(hk, 50), s_range)
        # and the plants' tops, where the plants are short enough for their tops to
        # stand on the rows (a lean of LEAN_DEG at canopy height within a seventh
        # of the spacing) and the leaves between rows do not: a video's cloud from
        # the air, with the stalks hidden, shows its rows there and nowhere else
        canopy = np.percentile(hk, 95)
        spacing = (s_range[0] + s_range[1]) / 2
        if cfg.units != "auto" and canopy * np.tan(np.radians(LEAN_DEG)) <= spacing / 7:
            rs = _clearer(rs, uv, hk >= np.percentile(hk, TOPS_PCT), s_range)
        if rs is None or len(rs.offsets) < 2 or rs.hough_contrast < MIN_COMB:
            raise LocateError(
                "no crop rows found: the plants show no evenly spaced parallel rows"
            )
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
class _Soil:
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


def locate(cloud: PointCloud, cfg: LocateConfig, progress=None) -> PlantMap:
    """Locate every plant in ``cloud``. Raises LocateError when the cloud has no field.

    ``progress(stage, index, count)`` is called as each stage starts."""
    cfg.validate()
    if len(cloud) < MIN_POINTS:
        raise LocateError(
            f"only {len(cloud)} points: a plot needs at least {MIN_POINTS}"
        )
    return soil_fallback(_locate, cloud, cfg, progress)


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


def _locate(cloud: PointCloud, cfg: LocateConfig, progress=None) -> PlantMap:
    rng = np.random.default_rng(cfg.seed)
    timer = _Timer(progress)
    plane, rs, rot, upm = _find_frame(cloud.xyz, cfg, rng, timer)
    with timer.stage("align"):
        al, frame, row_y = _align(cloud.xyz, plane, rs, rot, upm)
    with timer.stage("soil"):
        sl = _separate_soil(al, cfg, rng, row_y)
    with timer.stage("votes"):
        z_cap = float(np.clip(0.5 * sl.canopy_m, min(sl.canopy_m, 0.1), 0.45))
        grid = voting.cast_votes(
            sl.plants_xyz, cfg.cell_m, cfg.stalk_diameter_m, z_cap, cfg.occupancy_votes
        )
        cands = voting.candidates(grid, cfg.stalk_diameter_m)
    with timer.stage("extract"):
        kept, supp, tol = _extract(cands, row_y, cfg)
    with timer.stage("stems"):
        measured, votes, ok, reasons, doubles = _measure(
            kept, supp, sl, z_cap, row_y, cfg
        )
    with timer.stage("output"):
        plants, row_summaries = _plant_records(
            measured, votes, ok, doubles, sl, frame, row_y, cfg
        )
        canopy, extent = _canopy_raster(al, sl.plant_mask)
    stats = {
        "points": len(cloud),
        "plant_points": int(sl.plant_mask.sum()),
        "soil_points": sl.soil_points,
        "ground_plane_inliers": round(plane.inlier_fraction, 4),
        "height_clusters": [
            {
                "mean_height_m": round(
                    float(m - sl.clusters.means_m[sl.ground_cluster]), 4
                ),
                "points": int(c),
                "soil": bool(s),
            }
            for m, c, s in zip(
                sl.clusters.means_m, sl.clusters.counts, sl.clusters.soil
            )
        ],
        "soil_sigma_m": round(sl.surface.sigma_m, 4) if sl.surface else None,
        "height_base": sl.base,
        "hough_contrast": round(rs.hough_contrast, 4),
        "row_tolerance_m": round(tol, 4),
        "vote_height_cap_m": round(z_cap, 4),
        "canopy_height_p95_m": round(sl.canopy_m, 4),
        "candidates": len(cands),
        "rejected": reasons,
        "height_m": _describe(np.array([p.height_m for p in plants])),
        "timings_s": timer.timings,
    }
    return plant_map(
        plants, row_summaries, frame, rot, rs, upm, cfg, stats, canopy, extent
    )


NO_PLANTS = "no plants stand above the soil"
NONE_ON_ROWS = "rows were found but no plant stands on them"


def soil_missing(exc: LocateError) -> bool:
    """Failures that a cloud without soil gives when read as one with soil."""
    return str(exc).startswith((NO_PLANTS, NONE_ON_ROWS))


def plant_map(plants, rows_, frame, rot, rs, upm, cfg, stats, canopy, extent, **extra):
    """The PlantMap both methods return, from what the shared stages found."""
    return PlantMap(
        plants=plants,
        rows=rows_,
        frame=frame,
        row_azimuth_deg=None,
        row_angle_input_deg=float(np.degrees(np.arctan2(rot[0, 1], rot[0, 0]))),
        measured_row_spacing=float(rs.spacing),
        units_note=_units_note(upm, cfg.units),
        stats=stats,
        canopy=canopy,
        canopy_extent=extent,
        **extra,
    )


def _align(xyz, plane, rs, rot, upm):
    """Into the row-aligned metric frame: x along the rows, y across, z over the
    plane, first quadrant. Returns the points, the frame and the rows' y."""
    al = xyz @ rot.T
    al[:, 2] -= plane.d
    al /= upm
    lo = al.min(axis=0)
    lo[2] = 0.0
    al[:, :2] -= lo[:2]
    frame = Frame(rot, (lo * upm) @ rot + plane.d * rot[2], upm)
    # metres within a plot: float32 keeps 0.01 mm and halves the memory traffic
    return al.astype(np.float32), frame, np.sort(rs.offsets / upm - lo[1])


# Soil is seen between the rows: over the middle half of the inter-row lies about
# half of it (a uniform soil gives one half there, the canopy's shade near the
# rows more). Without soil the lowest points are the stalks' bases, within a
# quarter spacing of their rows, and under this share of them lie between (leaf
# tips, weeds)
SOIL_BETWEEN_ROWS = 0.15


def _separate_soil(al: np.ndarray, cfg: LocateConfig, rng, row_y=None) -> _Soil:
    """K-means soil clusters, the soil surface under them; ``al``'s z becomes the
    height over the soil. Without soil: the base under the stalks' lowest points.
    With ``cfg.soil`` "auto", a soil that stands on the rows only is no soil."""
    clusters, labels = soil.cluster_heights(al[:, 2], cfg.height_clusters, rng)
    if cfg.soil == "absent":
        return _base_without_soil(al, cfg, clusters)
    if cfg.soil == "auto" and row_y is not None and len(row_y):
        low = al[clusters.surface[labels]][:: max(1, len(al) // 400_000)]
        d = np.min(np.abs(low[:, 1:2] - np.asarray(row_y)[None, :]), axis=1)
        between = float(np.mean(d > cfg.row_spacing_m / 4)) if len(d) else 1.0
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
    return _Soil(
        clusters, g, surf, band, int(soil_pts.sum()), plant_mask, plants_xyz, canopy
    )


def _base_without_soil(al: np.ndarray, cfg: LocateConfig, clusters) -> _Soil:
    """A cloud without soil: every point is plant; heights over the base surface
    through the stalks' lowest points (cells of half a row spacing hold a row's
    stalks; the 2nd percentile of each stands clear of the odd stray point)."""
    idx = np.arange(len(al))
    if len(idx) > 2_000_000:
        idx = idx[:: len(idx) // 2_000_000 + 1]
    surf = ground.fit_base_surface(al[idx], cell_m=max(0.05, cfg.row_spacing_m / 2))
    al[:, 2] -= surf.height_at(al[:, 0], al[:, 1])
    band = max(2 * surf.sigma_m, 0.005)
    plant_mask = al[:, 2] > band
    plants_xyz = al[plant_mask]
    if len(plants_xyz) < 200:
        raise LocateError("the cloud holds too few plant points to map")
    canopy = float(np.percentile(plants_xyz[:, 2], 95))
    none = np.zeros(len(clusters.means_m), bool)
    clusters = soil.HeightClusters(clusters.means_m, clusters.counts, none, none)
    return _Soil(
        clusters, 0, surf, band, 0, plant_mask, plants_xyz, canopy, "stalk bases"
    )


def _extract(cands, row_y: np.ndarray, cfg: LocateConfig):
    """The paper's extraction, its 5 cm row check widened to what the field's sure
    plants need. Returns the kept peaks, what each suppressed, the tolerance."""
    tol = cfg.row_tolerance_m
    half = cfg.seed_spacing_m / 2
    kept, supp = voting.extract(cands, row_y, tol, half)
    if cfg.adaptive_row_tolerance and len(kept) >= 8:
        p90 = np.percentile([k.votes for k in kept], 90)
        strong = [c for c in kept if c.votes >= validate.STRONG * p90]
        res = np.array([np.min(np.abs(row_y - c.y_m)) for c in strong])
        tol = float(np.clip(4 * 1.4826 * np.median(res), tol, 0.2 * cfg.row_spacing_m))
        kept, supp = voting.extract(cands, row_y, tol, half)
    if not kept:
        raise LocateError(NONE_ON_ROWS)
    return kept, supp, tol


def _stem_measurer(sl: _Soil, z_cap: float, cfg: LocateConfig):
    """measure(x, y, with_height=True) -> Stem, for this field's plant points."""
    pp = stems.PlantPoints(sl.plants_xyz)
    base_band = (sl.band_m, sl.band_m + max(0.06, 0.25 * z_cap))

    def measure(x: float, y: float, with_height: bool = True) -> stems.Stem:
        return stems.measure_stem(
            pp,
            x,
            y,
            cfg.stalk_diameter_m,
            z_cap,
            base_band,
            cfg.refine_positions,
            max(0.04, cfg.stalk_diameter_m),
            0.4 * cfg.seed_spacing_m,
            sl.canopy_m,
            with_height=with_height,
        )

    return measure


def _measure(kept, supp, sl: _Soil, z_cap: float, row_y: np.ndarray, cfg: LocateConfig):
    """Measure each peak's stem, judge it, merge doubles; flag probable doubles."""
    measure = _stem_measurer(sl, z_cap, cfg)
    votes = np.array([c.votes for c in kept])
    weak = votes < validate.WEAK * np.percentile(votes, 90)
    measured = [
        stems.unmeasured(c.x_m, c.y_m)
        if cfg.validate_stems and w  # rejected anyway: not worth measuring
        else measure(c.x_m, c.y_m)
        for c, w in zip(kept, weak)
    ]
    ok, reasons = np.ones(len(kept), dtype=bool), {}
    failed = np.zeros(len(kept))
    if cfg.validate_stems:
        ok, reasons, failed = validate.validate_stems(
            measured,
            votes,
            row_y,
            cfg.seed_spacing_m,
            cfg.row_tolerance_m,
            SOFT_RULES if cfg.row_prior else (),
        )
    xy_stem = np.array([[m.x_m, m.y_m] for m in measured]).reshape(-1, 2)
    ok, twin = validate.merge_close(xy_stem, votes, ok, cfg.seed_spacing_m / 2)
    reasons["merged_into_double"] = int(twin.sum())
    if cfg.row_prior and ok.any():
        ok, reasons["row_prior"] = _row_prior(xy_stem, votes, ok, row_y, cfg, failed)
    doubles = twin | _second_stalks(measure, kept, supp, measured, votes, ok, cfg)
    return measured, votes, ok, reasons, doubles


def _row_prior(xy, votes, ok, row_y, cfg: LocateConfig, failed=None):
    """Keep, row by row, the plants the planter's spacing makes likely (rowdp);
    each soft rule a candidate fails counts against it."""
    idx = np.flatnonzero(ok)
    row_of = np.argmin(np.abs(xy[idx, 1:2] - row_y[None, :]), axis=1)
    pen = None if failed is None else RULE_LOG_ODDS * np.asarray(failed)[idx]
    keep = rowdp.choose_plants(
        xy[idx, 0], row_of, votes[idx], cfg.seed_spacing_m, penalty=pen
    )
    out = ok.copy()
    out[idx[~keep]] = False
    return out, int((~keep).sum())


def _second_stalks(measure, kept, supp, measured, votes, ok, cfg) -> np.ndarray:
    """A plant is a probable double when a suppressed peak beside it, nearly as
    strong, is a stalk of its own: its fitted base stands apart from the plant's,
    within half the seed spacing, and it stands continuously from the soil."""
    half = cfg.seed_spacing_m / 2
    cont = np.array([m.continuity for m in measured])
    strong = ok & (votes >= validate.STRONG * np.percentile(votes, 90))
    ref_cont = float(np.median(cont[strong])) if strong.any() else 1.0
    out = np.zeros(len(kept), dtype=bool)
    for i in np.flatnonzero(ok):
        c = kept[i]
        rivals = [
            s
            for s in supp[i]
            if s.votes >= 0.6 * c.votes
            and np.hypot(s.x_m - c.x_m, s.y_m - c.y_m) > 0.6 * cfg.stalk_diameter_m
        ]
        if not rivals:
            continue
        r = max(rivals, key=lambda s: s.votes)
        m = measure(r.x_m, r.y_m, with_height=False)
        d = np.hypot(m.x_m - measured[i].x_m, m.y_m - measured[i].y_m)
        out[i] = (
            0.6 * cfg.stalk_diameter_m <= d < half
            and m.continuity >= 0.6 * ref_cont
            and m.base_points >= 0.3 * measured[i].base_points
        )
    return out


def _plant_records(measured, votes, ok, doubles, sl: _Soil, frame: Frame, row_y, cfg):
    """Plants in the input frame, ordered by row then along it; the rows' summaries."""
    sel = np.flatnonzero(ok)
    aligned = np.array([[measured[i].x_m, measured[i].y_m] for i in sel]).reshape(-1, 2)
    base_in = frame.to_input(
        np.column_stack([aligned, sl.ground_z(aligned[:, 0], aligned[:, 1])])
    )
    row_of = np.array(
        [int(np.argmin(np.abs(row_y - y))) for y in aligned[:, 1]], dtype=int
    )
    order = np.lexsort((aligned[:, 0], row_of))
    med = float(np.median(votes))
    plants = tuple(
        PlantDetection(
            plant_id=int(k),
            row=int(row_of[i]),
            x=float(base_in[i, 0]),
            y=float(base_in[i, 1]),
            z=float(base_in[i, 2]),
            height_m=float(measured[sel[i]].height_m),
            score=float(votes[sel[i]] / med),
            probable_double=bool(doubles[sel[i]]),
        )
        for k, i in enumerate(order)
    )
    rows_out = _row_summaries(
        row_y, aligned[order], row_of[order], doubles[sel][order], cfg
    )
    return plants, rows_out


def _describe(v: np.ndarray) -> dict:
    if len(v) == 0:
        return {}
    return {
        k: round(float(f(v)), 4)
        for k, f in (
            ("mean", np.mean),
            ("median", np.median),
            ("min", np.min),
            ("max", np.max),
            ("std", np.std),
        )
    }


def _row_summaries(
    row_y, xy, row_of, doubles, cfg: LocateConfig
) -> tuple[RowSummary, ...]:
    out = []
    for r, y in enumerate(row_y):
        m = row_of == r
        xs = np.sort(xy[m, 0])
        d = np.diff(xs)
        gaps = int(
            np.sum(
                np.maximum(np.round(d / cfg.seed_spacing_m) - 1, 0)[
                    d > 1.5 * cfg.seed_spacing_m
                ]
            )
        )
        length = float(np.ptp(xs) + cfg.seed_spacing_m) if len(xs) else 0.0
        out.append(
            RowSummary(
                r,
                float(y),
                length,
                int(m.sum()),
                gaps,
                int(doubles[m].sum()),
                float(np.mean(d)) if len(d) else None,
            )
        )
    return tuple(out)


def _canopy_raster(al: np.ndarray, plant_mask: np.ndarray, cell: float = 0.01):
    """Top view: the highest plant point per 1 cm cell (NaN where only soil)."""
    p = al[plant_mask]
    x1, y1 = al[:, 0].max(), al[:, 1].max()
    nx, ny = int(x1 / cell) + 1, int(y1 / cell) + 1
    ix = np.clip((p[:, 0] / cell).astype(np.int64), 0, nx - 1)
    iy = np.clip((p[:, 1] / cell).astype(np.int64), 0, ny - 1)
    top = np.full(nx * ny, -np.inf, dtype=np.float32)
    np.maximum.at(top, iy * nx + ix, p[:, 2].astype(np.float32))
    top[~np.isfinite(top)] = np.nan
    return top.reshape(ny, nx), (0.0, nx * cell, 0.0, ny * cell)
