"""The rows of the crop over a ground plane: which points are crop, the Hough comb
of them (all, low down, the tops, agreeing height slices), a grid's rows told from
its seed lines by the planter, and the clearest comb over the plane."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from processing.errors import LocateError
from processing.localization import ground, rows
from processing.localization.config import UNITS_PER_M, LocateConfig

log = logging.getLogger("processing")

NO_PLANTS = "no plants stand above the soil"
NO_ROWS = "no crop rows found: the plants show no evenly spaced parallel rows"
ROWS_WITHOUT_SOIL = NO_ROWS + " above a soil, and its lowest points lie on rows"
MIN_COMB = 0.06  # a comb less clear than this is no rows
TOPS_PCT = 70  # the plants' tops: their points above this percentile of height
LEAN_DEG = 6.0  # how far a plant's top leans off its row, at most
GRID_RATIO = 0.5  # seeds at least half as far apart as the rows make a grid of
# plants whose lines along the seeds can comb as clearly as the rows (closer, the
# seeds' own spacing varies by more than their lines can hold)
CROP_SIGMAS = 4.0  # a normal soil point stands this far over the soil 3 times in 1e5
LOW_CUT = 0.7  # the soil's own cut is tried where it is this much lower, or more
CLEAR_COMB = 0.25  # a comb this clear needs no second look low or high in the canopy


def _no_rows(rs) -> bool:
    return (
        rs is None
        or len(rs.offsets) < 2
        or (rs.hough_contrast < MIN_COMB and rs.slices_agreeing < rows.MIN_AGREEING)
    )


def _rows_not_seeds(rs, uv: np.ndarray, s_range, cfg: LocateConfig):
    """``rs``, or the rows across it where ``rs`` lies along the seeds. Where the
    seeds stand nearly as far apart as the rows, the plants make a grid, and its
    lines along the seeds can make the clearer comb. The planter tells the two
    apart: along a row the plants repeat at the seed spacing, so the comb across the
    rows' comb measures seed / row spacing times it; across the seeds' lines, row /
    seed spacing times it. The rows across are taken when their comb is half as
    clear as ``rs`` or more (the same plants draw a grid's two sets of lines; one a
    fifth as clear is chance) and their ratio is the nearer one (on a log scale)."""
    ratio = cfg.seed_spacing_m / cfg.row_spacing_m
    if not GRID_RATIO <= ratio < 1.0:  # seeds this much closer make no grid
        return rs
    other = rows.find_rows(uv, s_range, angle=rs.angle_rad + np.pi / 2)
    if other is None or _no_rows(other) or other.hough_contrast < rs.hough_contrast / 2:
        return rs
    r = other.spacing / rs.spacing
    if abs(np.log(r * ratio)) < abs(np.log(r / ratio)):
        log.info(
            "rows: the comb at %.4g lies along the seeds (the one across, at %.4g, "
            "is %.2f of it, as rows to seeds); the rows are across",
            rs.spacing,
            other.spacing,
            r,
        )
        return other
    return rs


def _clearer(rs, uv: np.ndarray, part: np.ndarray, s_range, seen: list):
    """``rs``, or the rows of the points in ``part`` where their comb is clearer;
    looked for only while ``rs`` is unclear (under CLEAR_COMB) and ``part`` holds
    over 1000 points. The comb read is added to ``seen``."""
    if part.sum() <= 1000 or (rs is not None and rs.hough_contrast >= CLEAR_COMB):
        return rs
    other = rows.find_rows(uv[part], s_range, uv_count=uv)
    seen.append(other)
    if other is not None and (rs is None or other.hough_contrast > rs.hough_contrast):
        return other
    return rs


def _stalks_comb(uv: np.ndarray, hk: np.ndarray, s_range, seen: list):
    """The rows of the crop's stalks alone, or None. Under a closed canopy the
    leaves fill the rows' gaps at every height and comb faintly, but the stalks
    stand on the rows only. Their comb must be clear by itself, hold rows enough
    to be no outline, and be one of the faint combs already ``seen`` (the crop,
    a part or a slice of it at the same angle and spacing): where the stalks
    are too few to comb the rows, their comb is chance, and no reading of the
    crop's own points bears it out."""
    stalks = rows.stalk_points(np.column_stack([uv, hk]))
    if stalks.sum() < 300:
        return None
    rs = rows.find_rows(uv[stalks], s_range)
    if rs is None or rs.hough_contrast < MIN_COMB or len(rs.offsets) < rows.AGREE_ROWS:
        return None
    if not any(
        r is not None
        and len(r.offsets) >= rows.AGREE_ROWS
        and rows.same_rows(r, rs.angle_rad, rs.spacing)
        for r in seen
    ):
        return None
    log.info(
        "rows: the stalks (%d points standing upright in lines) comb at %.4g, "
        "%.2f clear, as the crop's faint comb does",
        stalks.sum(),
        rs.spacing,
        rs.hough_contrast,
    )
    return rs


def spacing_range(uv: np.ndarray, cfg: LocateConfig) -> tuple[float, float]:
    """The row spacings to search, in cloud units."""
    span = np.ptp(np.percentile(uv, [0.5, 99.5], axis=0), axis=0).max()
    if cfg.units == "auto":  # at least three rows, at most forty
        return span / 40, span / 2.2
    s = cfg.row_spacing_m * UNITS_PER_M[cfg.units]
    if s > span / 1.5:
        raise LocateError(
            f"the cloud spans {span:.3g} {cfg.units}, less than two rows at "
            f"{cfg.row_spacing_m} m: check --units or --row-spacing"
        )
    return 0.85 * s, 1.15 * s


def _comb(uv: np.ndarray, hk: np.ndarray, s_range, cfg: LocateConfig):
    """The rows of crop points ``uv`` (heights ``hk``), or None."""
    # rows may show best low down, where stalks stand apart and a closed canopy
    # does not fill the space between rows: try both, keep the clearer comb
    rs = rows.find_rows(uv, s_range)
    seen = [rs]
    rs = _clearer(rs, uv, hk < np.percentile(hk, 50), s_range, seen)
    # and the plants' tops, where the plants are short enough for their tops to
    # stand on the rows (a lean of LEAN_DEG at canopy height within a seventh
    # of the spacing) and the leaves between rows do not: a video's cloud from
    # the air, with the stalks hidden, shows its rows there and nowhere else.
    # And, whatever their height, last before refusing: a closed canopy (or
    # one of unknown units) whose leaves meet between the rows still holds its
    # plants' whorls, the tops, over the rows; a lean that carries them off
    # the rows only blurs their comb, which must then be clear by itself
    canopy = np.percentile(hk, 95)
    spacing = (s_range[0] + s_range[1]) / 2
    short = cfg.units != "auto" and canopy * np.tan(np.radians(LEAN_DEG)) <= spacing / 7
    if short or _no_rows(rs):
        rs = _clearer(rs, uv, hk >= np.percentile(hk, TOPS_PCT), s_range, seen)
    if _no_rows(rs):
        slices = rows.slice_combs(uv, hk, s_range)
        rs = rows.agreeing_slices(uv, hk, s_range, slices) or rs
        seen += [c for c, _ in slices]
    if _no_rows(rs):
        rs = _stalks_comb(uv, hk, s_range, seen) or rs
    if not _no_rows(rs):
        rs = _rows_not_seeds(rs, uv, s_range, cfg)
    return rs


def rows_over(plane: ground.Plane, sample: np.ndarray, cfg: LocateConfig):
    """The rows of the crop over ``plane``, and their comb's power."""
    e1, e2 = plane_basis(plane.normal)
    h = plane.heights(sample)
    uv_all = np.column_stack([sample @ e1, sample @ e2])
    top = h < np.percentile(h, 99.9)
    # crop is what stands over the soil: three RANSAC thresholds (a fraction of
    # the plot's size, blind to the soil) or, where the soil is flatter than
    # that, CROP_SIGMAS of its own spread: seedlings shorter than a plot's
    # hundredth fall under the first. The lower cut lets more soil and weeds
    # through, so both are combed and the clearer rows kept
    cuts = [3 * plane.threshold]
    if CROP_SIGMAS * plane.soil_sigma < LOW_CUT * cuts[0]:
        cuts.append(CROP_SIGMAS * plane.soil_sigma)
    keeps = [(h > cut) & top for cut in cuts]
    # the crop's spread bounds the spacings searched; before any cut is read,
    # the cloud's (a local relief's cells are sized to it)
    big = [k for k in keeps if k.sum() >= 300]
    s_range = spacing_range(uv_all[big[0] if big else top], cfg)
    # and over the soil's local relief: where it keeps more than the plane's
    # lowest cut, the relief (ridges, a slope's bends) hid crop under that cut
    local = _over_local_soil(uv_all, h, s_range) & top
    if local.sum() > keeps[-1].sum():
        keeps.append(local)
        if not big:
            s_range = spacing_range(uv_all[local], cfg)
    if max(k.sum() for k in keeps) < 300:
        raise LocateError(NO_PLANTS + ": the cloud looks like bare ground")
    # the combs are weighed on the same points, all that any cut keeps: a
    # handful of points (blobs, a few plants) combs clearly by chance
    common = uv_all[np.logical_or.reduce(keeps)]
    tried = []
    for keep in keeps:
        if keep.sum() < 300:
            continue
        found = _comb(uv_all[keep], h[keep], s_range, cfg)
        if not _no_rows(found):
            tried.append((rows.comb_power(common, found), found, keep))
    if not tried:
        raise LocateError(NO_ROWS)
    best, rs, keep = max(tried, key=lambda t: t[0])
    # the rows are those of all the crop that combs alike: a cut that keeps the
    # plants a slope lifts, or the tall ones, holds a few rows of the field's
    # (within the fine angle search's step and the comb's own 3 % window)
    same = [
        k
        for _, f, k in tried
        if rows.same_rows(f, rs.angle_rad, rs.spacing, deg=1.0, rel=0.03)
    ]
    if not np.isfinite(plane.soil_sigma):
        # no soil under the plane: every point over it is crop, the lowest the
        # stalks' bases. A cut over the plane loses the seedlings of the rows a
        # slope leaves lowest, so all the points count the rows found; they do
        # not choose the comb (weeds' bases and what the soil's cut left comb at
        # chance steps)
        same.append((h > 0.0) & top)
    if len(same) > 1:
        union = np.logical_or.reduce(same)
        recount = rows.find_rows(
            uv_all[keep],
            s_range,
            uv_count=uv_all[union],
            angle=rs.angle_rad,
            place_on_count=True,
        )
        if not _no_rows(recount) and len(recount.offsets) > len(rs.offsets):
            rs = recount
    if np.isfinite(plane.soil_sigma):
        rs = _outer_rows_on_crop(rs, uv_all[local])
    return rs, best


def _outer_rows_on_crop(rs, crop_uv: np.ndarray):
    """``rs`` less the outer rows that carry no crop over the soil's local
    relief. A cut over one plane keeps the soil where the field curves up from
    it, and at the plot's edges that soil lines up with the rows' comb one
    spacing past the outer rows, as a row would. Only outer rows are dropped:
    an inner row between rows of crop is a row whatever it holds."""
    n = np.array([np.cos(rs.angle_rad), np.sin(rs.angle_rad)])
    r = crop_uv @ n
    counts = np.array(
        [np.count_nonzero(np.abs(r - o) < rs.spacing / 4) for o in rs.offsets], float
    )
    if len(counts) < 3 or counts.max() <= 0:
        return rs
    ok = np.flatnonzero(rows.carries_crop(counts))
    lo, hi = ok[0], ok[-1] + 1
    if hi - lo == len(counts) or hi - lo < 2:
        return rs
    log.info(
        "rows: %d outer row(s) hold no crop over the soil's local relief (soil "
        "curving up at the plot's edge); %d rows",
        len(counts) - (hi - lo),
        hi - lo,
    )
    offsets = rs.offsets[lo:hi]
    # the common step over the rows kept (the soil's lines stood off the comb)
    return dataclasses.replace(
        rs,
        spacing=rows.common_step(offsets, rs.spacing),
        offsets=offsets,
        row_weights=rs.row_weights[lo:hi],
    )


# a soil cell's level is its points' trimmed mean (ground.fit_soil_surface):
# some thirty points hold it to a fifth of the soil's own noise
CELL_POINTS = 30


def _over_local_soil(uv: np.ndarray, h: np.ndarray, s_range) -> np.ndarray:
    """The points standing over the soil's local relief: over the soil's level
    in cells a quarter of the closest row spacing searched (tillage ridges repeat
    at the rows' spacing, so cells this size follow them), or wider where it
    takes that to hold CELL_POINTS points, by CROP_SIGMAS of the soil's spread
    about it. Most points are soil wherever a soil is seen at all, so a cell's
    level is its soil's; under a closed canopy it is the leaves', and this keeps
    less than a cut over the plane does."""
    area = float(np.prod(np.ptp(uv, axis=0)))
    cell = max(s_range[0] / 4, np.sqrt(CELL_POINTS * area / max(len(uv), 1)))
    pts = np.column_stack([uv, h])
    surf = ground.fit_soil_surface(pts, cell_m=cell)
    r = h - surf.height_at(uv[:, 0], uv[:, 1])
    # the points under the median are soil: their spread below it is a
    # half-normal's, as the plane's soil_sigma is read
    mid = float(np.median(r))
    below = mid - r[r < mid]
    sigma = ground.half_normal_sigma(below) if len(below) else 0.0
    return r > mid + CROP_SIGMAS * sigma


# Read without soil, every point of the cloud is crop. A real soil lies spread
# between the rows and dilutes the comb of all the points by its share; a comb
# this clear says under half of them lie spread like soil: the cloud's lowest
# points are the plants' own (soil cut away), not a soil the crop hides in
SOILLESS_COMB = 0.5


def rows_without_soil(plane: ground.Plane, sample: np.ndarray, cfg: LocateConfig):
    """Whether a cloud with no rows over a soil (``plane``) shows them clearly when
    read as one without soil."""
    for p in ground.without_soil(sample, plane):
        try:
            rs, _ = rows_over(p, sample, cfg)
        except LocateError:
            continue
        if rs.hough_contrast >= SOILLESS_COMB:
            return True
    return False


def plane_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.eye(3)[int(np.argmin(np.abs(n)))]
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)
