"""The plant map both methods give: plants in the cloud's own frame, ordered by row
then along it, each row's stand, gaps and doubles, and the canopy's top view."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from processing.localization import lateral, rowdp
from processing.localization.config import LocateConfig
from processing.localization.field_frame import Soil, units_note
from processing.plants import Frame, PlantDetection, PlantMap, RowSummary


def plant_map(plants, rows_, frame, rot, rs, upm, cfg, stats, canopy, extent, **extra):
    """The PlantMap both methods return, from what the shared stages found."""
    return PlantMap(
        plants=plants,
        rows=rows_,
        frame=frame,
        row_azimuth_deg=None,
        row_angle_input_deg=float(np.degrees(np.arctan2(rot[0, 1], rot[0, 0]))),
        measured_row_spacing=float(rs.spacing),
        units_note=units_note(upm, cfg.units),
        stats=stats,
        canopy=canopy,
        canopy_extent=extent,
        **extra,
    )


def plant_records(measured, votes, ok, doubles, sl: Soil, frame: Frame, row_y, cfg):
    """Plants in the input frame, ordered by row then along it; the rows' summaries;
    what the stems' places across their rows read (``lateral.onto_rows``, with the
    planter's prior: ``cfg.row_prior``)."""
    sel = np.flatnonzero(ok)
    aligned = np.array([[measured[i].x_m, measured[i].y_m] for i in sel]).reshape(-1, 2)
    row_of = rowdp.nearest_row(aligned[:, 1], row_y)
    across = {}
    if cfg.row_prior:
        cont = np.array([measured[i].continuity for i in sel])
        aligned, across = lateral.onto_rows(aligned, row_of, row_y, cont)
    base_in = frame.to_input(
        np.column_stack([aligned, sl.ground_z(aligned[:, 0], aligned[:, 1])])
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
    rows_out = row_summaries(
        row_y, aligned[order], row_of[order], doubles[sel][order], cfg
    )
    return plants, rows_out, across


def describe(v: np.ndarray) -> dict:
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


def row_summaries(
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


def canopy_raster(al: np.ndarray, plant_mask: np.ndarray, cell: float = 0.01):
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


def point_labels(n, plants, measured, members, frame) -> np.ndarray:
    """Per input point, the plant_id of the plant whose cluster holds it."""
    labels = np.full(n, -1, np.int64)
    # plants are ordered by row and along it; find each one's measured stem
    xy = frame.to_aligned(np.array([[q.x, q.y, q.z] for q in plants]))[:, :2]
    stems = np.array([[m.x_m, m.y_m] for m in measured])
    j = cKDTree(stems).query(xy)[1]
    for q, k in zip(plants, j):
        mem = members[k]
        free = labels[mem] < 0
        labels[mem[free]] = q.plant_id
    return labels
