"""The rows refitted on the plants found: the comb of the cloud gives the rows'
angle and spacing (and from it the scale), but a sparse or tall canopy's comb can
be a few degrees or several per cent off (leaves across the rows, three rows of a
few plants, a hole), and then the row check drops the plants at the rows' ends and
the seed spacing the row prior and the suppression read is off by the scale's
error. The sure plants' stems stand on their rows' lines within the planter's
scatter: the lines through them (one angle for all rows, each row its own offset)
and their step tell the angle and the scale again. Where that moves the rows by
more than the check can absorb, the map is made again in the refitted frame.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from processing.errors import LocateError
from processing.localization import field_frame as ff
from processing.localization.row_search import plane_basis
from processing.localization.rowdp import nearest_row
from processing.localization.validate import STRONG

log = logging.getLogger("processing")

# A row's line is fitted through this many sure plants at least (three fix a
# line and say nothing of its error), and the angle through two such rows or more
MIN_PER_ROW = 4
# A stem this many robust deviations off its row's fitted line is a leaf's peak or
# a plant the lean carried, left out of the fit
OUTLIER_SIGMAS = 3.0
# A correction is made only where it stands this many standard errors clear of
# zero: an angle or a step the stems cannot tell apart from the comb's is no news
SIGNIFICANT = 3.0
# The map is made again in a refitted frame at most this often: a second refit
# moves the rows by what the first left (a comb a few degrees off drops the plants
# at the rows' ends, so the first refit sees only the middle of each row)
REFITS = 2
# A comb whose rows stand half again as far apart as the stems' lines say, or
# half as far, read something else than the rows (a harmonic, the seed lines):
# its map's rows are not the crop's, and their stems' step does not fix them
MAX_RESCALE = 0.5
# A planter's rows stand within about this of their nominal step (row units
# mounted to a centimetre or two, passes joined by RTK guidance to 2.5 cm): one
# row's offset tells the step no better, however many plants stand on it
ROW_PLACEMENT_M = 0.02


@dataclass(frozen=True)
class RowFit:
    """Lines  y = offset[k] + slope * x  through the sure stems (aligned frame, m)."""

    slope: float
    slope_se: float
    rows: np.ndarray  # the row indices fitted (into row_y)
    offsets_m: np.ndarray  # each fitted row's line at x = 0
    offsets_se_m: np.ndarray  # their standard errors (the stems' scatter)
    step_m: float  # the common step between consecutive rows
    step_se_m: float
    extent_m: tuple[float, float]  # the fitted stems' span along the rows


def fit(xy: np.ndarray, row_of: np.ndarray, sure: np.ndarray) -> RowFit | None:
    """The rows' lines through the ``sure`` stems ``xy`` (row ``row_of``); None where
    fewer than two rows hold MIN_PER_ROW of them."""
    rows = np.array(
        [
            r
            for r in np.unique(row_of[sure])
            if (sure & (row_of == r)).sum() >= MIN_PER_ROW
        ]
    )
    if len(rows) < 2:
        return None
    inrow = np.isin(row_of, rows)
    pos = np.searchsorted(rows, row_of)  # each stem's place in ``rows`` (where in one)
    use = sure & inrow
    for _ in range(3):  # refit without the stems far off the lines
        slope, sxx, offsets = _common_slope(xy, row_of, use, rows)
        res = np.full(len(xy), np.inf)
        res[inrow] = np.abs(xy[inrow, 1] - offsets[pos[inrow]] - slope * xy[inrow, 0])
        sigma = max(1.4826 * float(np.median(res[use])), 1e-4)
        nxt = sure & (res <= OUTLIER_SIGMAS * sigma)
        if any((nxt & (row_of == r)).sum() < MIN_PER_ROW for r in rows):
            break
        use = nxt
    slope, sxx, offsets = _common_slope(xy, row_of, use, rows)
    n_k = np.array([(use & (row_of == r)).sum() for r in rows], float)
    sd = np.sqrt(ROW_PLACEMENT_M**2 + sigma**2 / n_k)
    step, step_se = _step(rows.astype(float), offsets, sd)
    return RowFit(
        slope=slope,
        slope_se=sigma / np.sqrt(sxx),
        rows=rows,
        offsets_m=offsets,
        offsets_se_m=sigma / np.sqrt(n_k),
        step_m=step,
        step_se_m=step_se,
        extent_m=(float(xy[use, 0].min()), float(xy[use, 0].max())),
    )


def _common_slope(xy, row_of, use, rows):
    sxx = sxy = 0.0
    means = []
    for r in rows:
        m = use & (row_of == r)
        mx, my = xy[m, 0].mean(), xy[m, 1].mean()
        dx, dy = xy[m, 0] - mx, xy[m, 1] - my
        sxx, sxy = sxx + dx @ dx, sxy + dx @ dy
        means.append((mx, my))
    slope = sxy / max(sxx, 1e-12)
    offsets = np.array([my - slope * mx for mx, my in means])
    return float(slope), float(max(sxx, 1e-12)), offsets


def _step(k: np.ndarray, c: np.ndarray, sd: np.ndarray) -> tuple[float, float]:
    """The common step of offsets ``c`` at row indices ``k`` by weighted least
    squares, and its standard error from the offsets' ``sd`` (``fit`` gives two
    rows or more)."""
    w = 1.0 / sd**2
    kb = (w * k).sum() / w.sum()
    skk = (w * (k - kb) ** 2).sum()
    step = float((w * (k - kb) * c).sum() / skk)
    return step, float(1.0 / np.sqrt(skk))


def material(f: RowFit, row_spacing_m: float, tolerance_m: float, scale_free: bool):
    """(turn, rescale): whether the fit moves the rows enough to map again. A turn
    where it stands clear of its error and moves the rows' ends by more than half
    the row check's tolerance; a new scale (only where the units came from the rows'
    spacing) where the step stands clear of the spacing given."""
    half_len = 0.5 * (f.extent_m[1] - f.extent_m[0])
    turn = (
        abs(f.slope) > SIGNIFICANT * f.slope_se
        and abs(f.slope) * half_len > 0.5 * tolerance_m
    )
    rescale = (
        scale_free
        and abs(f.step_m - row_spacing_m) > SIGNIFICANT * f.step_se_m
        and abs(f.step_m / row_spacing_m - 1) <= MAX_RESCALE
    )
    return bool(turn), bool(rescale)


def refitted(
    f: RowFit, rs, rot, upm: float, frame, ys, x_m: float, turn, rescale, row_spacing_m
):
    """The row set, rotation and units per metre of the refitted frame: the rows'
    normal turned by the lines' slope (with ``turn``), each row at ``ys`` where it
    crosses ``x_m`` (``rows_at``), the spacing and scale from the lines' step (with
    ``rescale``; otherwise as the comb gave them)."""
    n = rot[2]
    e1, e2 = plane_basis(n)
    angle = rs.angle_rad + (float(np.arctan(f.slope)) if turn else 0.0)
    nr = np.cos(angle) * e1 + np.sin(angle) * e2
    new_rot = np.vstack([np.cross(nr, n), nr, n])
    mid = frame.to_input(
        np.column_stack([np.full(len(ys), x_m), ys, np.zeros(len(ys))])
    )
    new_rs = replace(rs, angle_rad=float(angle), offsets=np.sort(mid @ nr))
    if not rescale:
        return new_rs, new_rot, float(upm)
    spacing = f.step_m * upm  # cloud units
    return (
        replace(new_rs, spacing=float(spacing)),
        new_rot,
        float(spacing / row_spacing_m),
    )


def rows_at(f: RowFit, row_y, x_m: float, row_spacing_m: float, tolerance_m: float):
    """Each row's y at ``x_m``: a fitted row on its line; a row with too few sure
    plants where the comb put it, unless that is more than the row check's
    ``tolerance_m`` off where the fitted rows' step puts its row, and clear of that
    place's error (the comb's line drawn to something else, weeds or the plot's
    edge: its plants would all fail the check), then there. And which rows it put
    where their comb line did not stand: a fitted row whose sure stems' line
    stands more than the check off it (against the others' move, and clear of that
    line's error), a row put on the step."""
    ys = np.array(row_y, float)
    fitted = f.offsets_m + f.slope * x_m
    ref = ys[f.rows]
    moves = fitted - ref
    off = np.zeros(len(ys), bool)
    off[f.rows] = np.abs(moves - np.median(moves)) > (
        tolerance_m + SIGNIFICANT * f.offsets_se_m
    )
    for j in np.setdiff1d(np.arange(len(ys)), f.rows):
        i = int(np.argmin(np.abs(ref - ys[j])))  # the nearest fitted row
        k = np.round((ys[j] - ref[i]) / row_spacing_m)  # rows from it, by the comb
        on_lattice = fitted[i] + k * f.step_m
        # where the step puts it, within its error k rows out and a row's placement
        sd = np.hypot(k * f.step_se_m, ROW_PLACEMENT_M)
        if (
            abs(ys[j] - (ref[i] - fitted[i]) - on_lattice)
            > tolerance_m + SIGNIFICANT * sd
        ):
            ys[j], off[j] = on_lattice, True
        else:
            ys[j] += fitted[i] - ref[i]  # moved with its neighbour
    ys[f.rows] = fitted
    return ys, off


def refit_frame(xy, votes, ok, row_y, rs, rot, upm, frame, cfg):
    """The refitted (row set, rotation, units per metre) and what changed, or None
    where the sure plants (``ok``, votes at least validate.STRONG of the 90th
    percentile) leave the rows where the comb put them."""
    if not ok.any():
        return None
    sure = ok & (votes >= STRONG * np.percentile(votes[ok], 90))
    f = fit(xy, nearest_row(xy[:, 1], row_y), sure)
    if f is None:
        return None
    tol = cfg.row_tolerance_m
    turn, rescale = material(f, cfg.row_spacing_m, tol, cfg.units == "auto")
    xm = 0.5 * (f.extent_m[0] + f.extent_m[1])
    ys, misplaced = rows_at(f, row_y, xm, cfg.row_spacing_m, tol)
    if not (turn or rescale or misplaced.any()):
        return None
    new = refitted(f, rs, rot, upm, frame, ys, xm, turn, rescale, cfg.row_spacing_m)
    note = {
        "turned_deg": round(float(np.degrees(np.arctan(f.slope))) if turn else 0.0, 3),
        "scale_change": round(new[2] / upm - 1, 4),
        "sure_plants": int(sure.sum()),
        "rows_moved": int(misplaced.sum()),
    }
    return new, note


def with_refits(in_frame, cloud, cfg, progress=None):
    """A method's map: the field's frame (``field_frame.find_frame``), then
    ``in_frame(cloud, cfg, rng, timer, plane, rs, rot, upm, notes)`` -> (PlantMap,
    (stems xy, votes, kept, rows' y)), made again in the refitted frame while the
    refit moves the rows (at most REFITS times); ``notes`` lists the refits made
    before it."""
    rng = np.random.default_rng(cfg.seed)
    timer = ff.StageTimer(progress)
    plane, rs, rot, upm = ff.find_frame(cloud.xyz, cfg, rng, timer)
    notes: list[dict] = []
    pm, fit_in = in_frame(cloud, cfg, rng, timer, plane, rs, rot, upm, [])
    for _ in range(REFITS if cfg.refit_rows else 0):
        new = refit_frame(*fit_in, rs, rot, upm, pm.frame, cfg)
        if new is None:
            break
        try:  # a frame the refitted map cannot be made in keeps the map before
            pm2, fit2 = in_frame(
                cloud, cfg, rng, timer, plane, *new[0], [*notes, new[1]]
            )
        except LocateError as exc:
            log.info("rows refitted: no map in the refitted frame (%s)", exc)
            break
        (rs, rot, upm), pm, fit_in = new[0], pm2, fit2
        notes.append(new[1])
    return pm
