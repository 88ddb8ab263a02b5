"""The drone paper's method, end to end: cloud in, plant map out.

RANSAC ground plane -> Hough rows -> scale from the row spacing -> alignment ->
K-means soil clusters (over a local soil surface) -> cylinder voting -> iterative
extraction with the row check and suppression -> stem base and height per plant.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from processing.cloud import PointCloud
from processing.errors import LocateError
from processing.localization import field_frame as ff
from processing.localization import map_output as mo
from processing.localization import (
    row_refit,
    rowdp,
    stems,
    validate,
    voting,
)
from processing.localization.config import LocateConfig, thread_pool
from processing.plants import PlantMap

# Rules that weigh against a candidate in the row prior instead of rejecting it:
# a leaf's peak beside a stronger plant, a base without stem points, a base off
# its row's own line (and, where no leaf reaches the next seed's place, a stalk
# seen in pieces), besides validate.ALWAYS_SOFT (a stalk tracked short under a leaf).
# Failing them counts once, as rowdp.RULE_LOG_ODDS
SOFT_RULES = ("leaf_of_neighbour", "no_stem", "off_own_line")
# A leaf reaches out from its stalk about half its plant's height at most (maize
# leaves run 0.4-0.8 of the plant's height, rising as they go): where the canopy
# stands under 1 / LEAF_REACH seed spacings no leaf reaches the next seed's place,
# so a peak there without a stalk standing continuously from the soil (an SfM
# cloud loses stalks low down) is weighed by the row prior, not rejected
LEAF_REACH = 0.5


def locate(cloud: PointCloud, cfg: LocateConfig, progress=None) -> PlantMap:
    """Locate every plant in ``cloud``. Raises LocateError when the cloud has no field.

    ``progress(stage, index, count)`` is called as each stage starts."""
    cfg.validate()
    if len(cloud) < ff.MIN_POINTS:
        raise LocateError(
            f"only {len(cloud)} points: a plot needs at least {ff.MIN_POINTS}"
        )
    return ff.soil_fallback(_locate, cloud, cfg, progress)


def _locate(cloud: PointCloud, cfg: LocateConfig, progress=None) -> PlantMap:
    return row_refit.with_refits(_in_frame, cloud, cfg, progress)


def _in_frame(cloud, cfg, rng, timer, plane, rs, rot, upm, notes):
    """The map in the frame of ``plane``, ``rs``, ``rot`` and ``upm``, and what the
    rows' refit reads: the stems (aligned), their votes, which are kept, the rows."""
    with timer.stage("align"):
        al, frame, row_y = ff.align(cloud.xyz, plane, rs, rot, upm)
    with timer.stage("soil"):
        sl = ff.separate_soil(al, cfg, rng, row_y)
    with timer.stage("votes"):
        z_cap = float(
            np.clip(0.5 * sl.canopy_m, min(sl.canopy_m, 0.1), voting.MAX_WINDOW_M)
        )
        z0 = 0.0
        if cfg.occupancy_votes:  # where the stalks show (voting.stalk_window)
            z0 = voting.stalk_window(
                sl.plants_xyz,
                row_y,
                cfg.cell_m,
                cfg.stalk_diameter_m,
                z_cap,
                cfg.seed_spacing_m,
                sl.canopy_m,
            )
        seen = _raised(sl, z0)
        grid = voting.cast_votes(
            seen.plants_xyz,
            cfg.cell_m,
            cfg.stalk_diameter_m,
            z_cap,
            cfg.occupancy_votes,
        )
        cands = voting.candidates(grid, cfg.stalk_diameter_m)
    with timer.stage("extract"):
        kept, supp, tol = _extract(cands, row_y, cfg)
    with timer.stage("stems"):
        measured, votes, ok, reasons, doubles = _measure(
            kept, supp, seen, z_cap, row_y, cfg, z0
        )
        measured = [_lowered(m, z0) for m in measured]
    with timer.stage("output"):
        plants, row_list, across = mo.plant_records(
            measured, votes, ok, doubles, sl, frame, row_y, cfg
        )
        canopy, extent = mo.canopy_raster(al, sl.plant_mask)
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
        "hough_slices_agreeing": rs.slices_agreeing,
        "row_tolerance_m": round(tol, 4),
        "vote_height_cap_m": round(z_cap, 4),
        "votes_from_m": round(z0, 4),
        "canopy_height_p95_m": round(sl.canopy_m, 4),
        "candidates": len(cands),
        "stems_across_rows": across,
        "rejected": reasons,
        "height_m": mo.describe(np.array([p.height_m for p in plants])),
        "timings_s": timer.timings,
        "rows_refitted": notes,
    }
    pm = mo.plant_map(plants, row_list, frame, rot, rs, upm, cfg, stats, canopy, extent)
    xy = np.array([[m.x_m, m.y_m] for m in measured]).reshape(-1, 2)
    return pm, (xy, votes, ok, row_y)


def _raised(sl: ff.Soil, z0: float) -> ff.Soil:
    """The plant points from ``z0`` over the soil up, their heights from there: a
    field whose stalks the cloud lost below ``z0`` is voted and measured from
    where they show, as if its soil lay there."""
    if z0 <= 0.0:
        return sl
    p = sl.plants_xyz
    up = p[p[:, 2] >= z0] - np.array([0.0, 0.0, z0], dtype=p.dtype)
    return replace(sl, plants_xyz=up, band_m=0.0, canopy_m=sl.canopy_m - z0)


def _lowered(m: stems.Stem, z0: float) -> stems.Stem:
    """A stem measured from ``z0`` up, put back on the soil: its base followed down
    its fitted axis (the lean), its height from the soil."""
    if z0 <= 0.0:
        return m
    bx, by = m.lean_xy
    return replace(
        m, x_m=m.x_m - bx * z0, y_m=m.y_m - by * z0, height_m=m.height_m + z0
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
        tol = validate.row_tolerance(res, tol, 0.2 * cfg.row_spacing_m)
        kept, supp = voting.extract(cands, row_y, tol, half)
    if not kept:
        raise LocateError(ff.NONE_ON_ROWS)
    return kept, supp, tol


def _stem_measurer(sl: ff.Soil, z_cap: float, cfg: LocateConfig):
    """measure(x, y, with_height=True) -> Stem, for this field's plant points."""
    search_m = 0.4 * cfg.seed_spacing_m
    pp = stems.PlantPoints(sl.plants_xyz, cell_m=search_m / 2)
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
            search_m,
            sl.canopy_m,
            with_height=with_height,
        )

    return measure


def _measure(
    kept,
    supp,
    sl: ff.Soil,
    z_cap: float,
    row_y: np.ndarray,
    cfg: LocateConfig,
    z0: float = 0.0,
):
    """Measure each peak's stem, judge it, merge doubles; flag probable doubles.
    ``sl``'s heights are from ``z0`` over the soil up."""
    measure = _stem_measurer(sl, z_cap, cfg)
    votes = np.array([c.votes for c in kept])
    weak = votes < validate.WEAK * np.percentile(votes, 90)

    def one(c, is_weak) -> stems.Stem:
        if cfg.validate_stems and is_weak:  # rejected anyway: not worth measuring
            return stems.unmeasured(c.x_m, c.y_m)
        return measure(c.x_m, c.y_m)

    with thread_pool() as pool:  # each plant is measured on its own points
        measured = list(pool.map(one, kept, weak))
    ok, reasons = np.ones(len(kept), dtype=bool), {}
    failed = np.zeros(len(kept))
    if cfg.validate_stems:
        ok, reasons, failed = validate.validate_stems(
            measured,
            votes,
            row_y,
            cfg.seed_spacing_m,
            cfg.row_tolerance_m,
            _soft_rules(sl, cfg),
            z0,
        )
    xy_stem = np.array([[m.x_m, m.y_m] for m in measured]).reshape(-1, 2)
    ok, twin = validate.merge_close(xy_stem, votes, ok, cfg.seed_spacing_m / 2)
    reasons["merged_into_double"] = int(twin.sum())
    if cfg.row_prior and ok.any():
        # a candidate failing soft rules is weighed against, once (see SOFT_RULES);
        # its place across the row is weighed on its own (_lateral)
        ok, reasons["row_prior"] = rowdp.keep_on_rows(
            xy_stem,
            votes,
            ok,
            row_y,
            cfg.seed_spacing_m,
            rowdp.RULE_LOG_ODDS * np.minimum(np.asarray(failed), 1.0)
            - _lateral(xy_stem, votes, ok, row_y, sl, cfg, z0),
        )
    doubles = twin | _second_stalks(measure, kept, supp, measured, votes, ok, cfg)
    return measured, votes, ok, reasons, doubles


def _lateral(xy, votes, ok, row_y, sl: ff.Soil, cfg: LocateConfig, z0: float):
    """Log-odds from each candidate's distance to its row's line, where a plant's
    leaves reach its neighbours' places (a peak among them may be a leaf's); none
    where they do not (a leaf beside its own plant is that plant's). ``sl``'s heights
    are from ``z0`` up, so its canopy stands ``z0`` lower than over the soil."""
    if not _leaves_reach(sl.canopy_m + z0, cfg):
        return np.zeros(len(votes))
    return validate.lateral_evidence(xy, votes, ok, row_y, cfg.stalk_diameter_m)


def _soft_rules(sl: ff.Soil, cfg: LocateConfig) -> tuple[str, ...]:
    if not cfg.row_prior:  # nothing weighs them: only the base off its line is
        return ("off_own_line",)  # soft by nature (a lean carries a plant off)
    if not _leaves_reach(sl.canopy_m, cfg):
        return (*SOFT_RULES, "broken")
    return SOFT_RULES


def _leaves_reach(canopy_m: float, cfg: LocateConfig) -> bool:
    """Whether a canopy ``canopy_m`` high reaches the next seed's place (LEAF_REACH)."""
    return canopy_m * LEAF_REACH >= cfg.seed_spacing_m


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
