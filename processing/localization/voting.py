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
