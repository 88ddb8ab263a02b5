"""Cylinder voting on an XY grid and iterative extraction (the paper's Step 5).

All in the aligned, metric frame: x along the rows, y across, z over the soil (m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from processing.localization.config import thread_pool


@dataclass(frozen=True)
class VoteGrid:
    votes: np.ndarray  # (ny, nx) float32
    x0: float
    y0: float
    cell_m: float
    z_cap_m: float  # votes come from points below this height

    def xy(self, iy: np.ndarray, ix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.x0 + (ix + 0.5) * self.cell_m, self.y0 + (iy + 0.5) * self.cell_m


def _disk(radius_cells: float) -> np.ndarray:
    r = int(np.ceil(radius_cells))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return (xx * xx + yy * yy <= radius_cells**2 + 1e-9).astype(np.float32)


def cast_votes(
    xyz: np.ndarray,
    cell_m: float,
    stalk_diameter_m: float,
    z_cap_m: float,
    occupancy: bool,
) -> VoteGrid:
    """Every plant point votes for each stalk location (a cylinder of the stalk's
    diameter) that could have produced it.

    occupancy=False is the paper's count of points. occupancy=True counts the height
    levels at which the cylinder holds points: a stalk is tall and thin, a leaf is
    wide and flat, so leaves no longer outvote stems.
    """
    x0, y0 = xyz[:, 0].min() - stalk_diameter_m, xyz[:, 1].min() - stalk_diameter_m
    ix = ((xyz[:, 0] - x0) / cell_m).astype(np.int64)
    iy = ((xyz[:, 1] - y0) / cell_m).astype(np.int64)
    pad = int(np.ceil(stalk_diameter_m / cell_m)) + 1
    nx, ny = int(ix.max()) + pad, int(iy.max()) + pad
    flat = iy * nx + ix
    radius = stalk_diameter_m / 2 / cell_m
    low = xyz[:, 2] < z_cap_m
    if not occupancy:
        hist = (
            np.bincount(flat[low], minlength=nx * ny).reshape(ny, nx).astype(np.float32)
        )
        votes = ndimage.convolve(hist, _disk(radius), mode="constant")
        return VoteGrid(votes, float(x0), float(y0), cell_m, z_cap_m)
    dz = float(np.clip(z_cap_m / 24, 0.004, 0.02))
    iz = (xyz[low, 2] / dz).astype(np.int64)
    fl = flat[low]
    order = np.argsort(iz, kind="stable")
    iz, fl = iz[order], fl[order]
    bounds = np.searchsorted(iz, np.arange(iz.max() + 2 if len(iz) else 1))
    side = max(
        1, int(round(2 * radius * np.sqrt(np.pi) / 2))
    )  # square of the disk's area

    def level(k: int) -> np.ndarray | None:
        """The cells whose cylinder holds points at height level ``k``."""
        sl = fl[bounds[k] : bounds[k + 1]]
        if len(sl) == 0:
            return None
        occ = np.zeros(nx * ny, np.float32)
        occ[sl] = 1.0
        return ndimage.uniform_filter(occ.reshape(ny, nx), side, mode="constant") > 1e-6

    votes = np.zeros((ny, nx), np.float32)
    with thread_pool() as pool:  # the levels are filtered side by side, summed in order
        for k, held in enumerate(pool.map(level, range(len(bounds) - 1))):
            if held is not None:
                weight = (
                    2.0 - 1.5 * (k + 0.5) * dz / z_cap_m
                )  # stems stand on the soil; leaves float
                votes += weight * held
    return VoteGrid(votes, float(x0), float(y0), cell_m, z_cap_m)


@dataclass(frozen=True)
class Candidate:
    x_m: float
    y_m: float
    votes: float


def candidates(
    grid: VoteGrid, stalk_diameter_m: float, min_fraction: float = 0.05
) -> list[Candidate]:
    """Local maxima of the votes, strongest first."""
    size = max(3, int(round(stalk_diameter_m / grid.cell_m)) | 1)
    v = grid.votes
    peak = (v == ndimage.maximum_filter(v, size=size, mode="constant")) & (
        v > min_fraction * v.max()
    )
    iy, ix = np.nonzero(peak)
    order = np.argsort(-v[iy, ix], kind="stable")
    xs, ys = grid.xy(iy[order], ix[order])
    return [
        Candidate(float(x), float(y), float(s))
        for x, y, s in zip(xs, ys, v[iy, ix][order])
    ]


def extract(
    cands: list[Candidate],
    row_y_m: np.ndarray,
    row_tolerance_m: float,
    suppress_m: float,
) -> tuple[list[Candidate], list[list[Candidate]]]:
    """The paper's loop: strongest first; keep it if within the row tolerance of a
    row and not within ``suppress_m`` of a plant already kept.

    Returns the kept plants and, per plant, the candidates it suppressed.
    """
    kept: list[Candidate] = []
    suppressed: list[list[Candidate]] = []
    kx = np.empty(0)
    ky = np.empty(0)
    ys = np.array([c.y_m for c in cands])
    on_row = (
        np.min(np.abs(ys[:, None] - row_y_m[None, :]), axis=1) <= row_tolerance_m
        if len(cands)
        else []
    )
    for c, ok in zip(cands, on_row):
        if not ok:
            continue
        if len(kept):
            d2 = (kx - c.x_m) ** 2 + (ky - c.y_m) ** 2
            j = int(np.argmin(d2))
            if d2[j] < suppress_m**2:
                suppressed[j].append(c)
                continue
        kept.append(c)
        suppressed.append([])
        kx = np.append(kx, c.x_m)
        ky = np.append(ky, c.y_m)
    return kept, suppressed


# A stalk's base lies within this of its row's line (a planter's lateral scatter,
# 1-2.5 cm, and a lean over the votes' low window), and the votes between plants
# on the line itself are what a leaf or the soil's clutter gives
STALK_BAND_M = 0.05
LINE_BAND_M = 0.01
# The votes' window is at most this tall (the stalks' zone of maize a metre tall
# and more); only a canopy over twice that loses its stalks under the leaves above
# them, and only its window moves up
MAX_WINDOW_M = 0.45
# A window over the soil's loses what the cloud shows of the stalks below it (and
# of the plants shorter than it) and sees a leaning stalk off its base: it is
# taken only where its stalks stand out half again as clearly as at the soil
RAISE_CONTRAST = 1.5
# Where the soil's window already shows its peaks three times over the votes
# between them on the rows' lines, the stalks are seen at the soil, and measured
# there better than followed down a lean: the window stays
SEEN_AT_SOIL = 3.0
# the windows are read on at most this many points: a window's votes are a
# comparison between heights, which a sample of a dense cloud keeps
WINDOW_POINTS = 600_000


def stalk_window(
    xyz: np.ndarray,
    row_y_m: np.ndarray,
    cell_m: float,
    stalk_diameter_m: float,
    z_cap_m: float,
    seed_spacing_m: float,
    canopy_m: float,
) -> float:
    """The height (over the soil) from which the votes are cast: where the field's
    stalks stand out most clearly from what lies between them on the rows.

    An SfM cloud of tall maize loses its stalks low down, under the canopy that
    shades them (and a ToF camera sees none under a leaf): cylinders voted there
    hold leaves' points, not stalks'. Windows of the votes' height, starting at
    the soil and moved up half a window at a time while their middle stays in the
    lower half of the canopy (higher up, leaves fill the row and a leaning stalk
    stands off its base), are each judged by the median of their strongest peaks
    on the rows (as many as 0.9 of the seeds the rows hold: a tenth of seeds give
    no plant) against the median vote on the rows' lines; the clearest is taken
    where it is RAISE_CONTRAST times as clear as the soil's, and only where the
    soil's window does not show its stalks clearly (SEEN_AT_SOIL). Only a canopy
    over twice the tallest window is searched. 0.0 for most fields: their stalks show
    most clearly at the soil."""
    if z_cap_m < MAX_WINDOW_M or 2 * z_cap_m > canopy_m or len(xyz) == 0:
        return 0.0  # a shorter canopy's one window spans its lower half already
    starts = np.arange(0.0, 0.5 * canopy_m - 0.5 * z_cap_m + 1e-9, 0.5 * z_cap_m)
    sub = xyz[:: max(1, len(xyz) // WINDOW_POINTS)]
    cell = max(cell_m, stalk_diameter_m / 3)  # a comparison: a stalk three cells wide
    length = float(np.ptp(sub[:, 0]))
    n_plants = max(3, int(0.9 * len(row_y_m) * length / seed_spacing_m))
    best, best_contrast, at_soil = 0.0, -np.inf, 0.0
    for z0 in starts:
        w = sub[(sub[:, 2] >= z0) & (sub[:, 2] < z0 + z_cap_m)]
        if len(w) < 100:
            break
        w = w - np.array([0.0, 0.0, z0], dtype=w.dtype)
        g = cast_votes(w, cell, stalk_diameter_m, z_cap_m, True)
        c = _stalk_contrast(g, row_y_m, seed_spacing_m, n_plants)
        if z0 == 0.0:
            at_soil = c
            if c >= SEEN_AT_SOIL:
                return 0.0
        if c > best_contrast:
            best, best_contrast = float(z0), c
    return best if best_contrast >= RAISE_CONTRAST * at_soil else 0.0


def _stalk_contrast(
    g: VoteGrid, row_y_m: np.ndarray, seed_spacing_m: float, n_plants: int
) -> float:
    """The median of the ``n_plants`` strongest peaks within STALK_BAND_M of the
    rows (at most one per half seed spacing along a row) over the median nonzero
    vote within LINE_BAND_M of the rows' lines."""
    ys = g.y0 + (np.arange(g.votes.shape[0]) + 0.5) * g.cell_m
    dist = np.min(np.abs(ys[:, None] - np.asarray(row_y_m)[None, :]), axis=1)
    line = g.votes[dist < LINE_BAND_M]
    line = line[line > 0]
    if len(line) == 0:
        return 0.0
    size = max(3, int(round(0.5 * seed_spacing_m / g.cell_m)))
    peaks = []
    for r in np.asarray(row_y_m):
        band = np.abs(ys - r) < STALK_BAND_M
        if not band.any():
            continue
        profile = g.votes[band].max(axis=0)
        top = (profile == ndimage.maximum_filter1d(profile, size)) & (profile > 0)
        peaks.append(profile[top])
    if not peaks:
        return 0.0
    v = np.sort(np.concatenate(peaks))[::-1][:n_plants]
    return float(np.median(v) / np.median(line))
