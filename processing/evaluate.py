"""Scores of a plant map against the truth: the drone paper's Tables II and III.

Expected plants count a double seeding once; detections and expected plants are
matched one to one (Hungarian) within a gate of half the seed spacing.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from processing.errors import EvaluationError


@dataclass(frozen=True)
class Scores:
    truth_plants: int
    doubles: int
    expected: int
    detections: int
    matched: int
    found: float  # matched / expected
    precision: float  # matched / detections
    f1: float
    stem_error_mean_cm: float
    stem_error_median_cm: float
    stem_error_max_cm: float
    height_mae_cm: float | None
    mean_offset_cm: tuple[float, float]  # detections minus truth, averaged (x, y)
    gate_cm: float
    # doubles: of the matched double seedings, how many the map flags, and how many
    # of its flags fall on a double (None when the map carries no flags)
    doubles_flagged_recall: float | None = None
    doubles_flagged_precision: float | None = None
    common_offset_m: tuple[float, float] | None = None  # removed before scoring

    def as_dict(self) -> dict:
        return asdict(self)


def _groups(double_of: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """Group index per truth plant: a plant and its twins share one group."""
    pos = {int(i): k for k, i in enumerate(ids)}
    root = np.arange(len(ids))
    for k in range(len(double_of)):
        j = k
        seen = 0
        while int(double_of[j]) >= 0 and int(double_of[j]) in pos and seen < len(ids):
            j = pos[int(double_of[j])]
            seen += 1
        root[k] = j
    _, grp = np.unique(root, return_inverse=True)
    return grp


def evaluate(
    det_xy: np.ndarray,
    det_h: np.ndarray | None,
    truth_xy: np.ndarray,
    truth_h: np.ndarray | None,
    truth_ids: np.ndarray,
    double_of: np.ndarray,
    gate: float,
    units_per_m: float = 1.0,
    det_double: np.ndarray | None = None,
) -> Scores:
    """All positions in one frame and unit; ``units_per_m`` converts to metres."""
    if len(truth_xy) == 0:
        raise EvaluationError("the truth holds no plants")
    grp = _groups(double_of, truth_ids)
    n_groups = int(grp.max()) + 1
    big = 1e12
    d = (
        np.hypot(
            det_xy[:, None, 0] - truth_xy[None, :, 0],
            det_xy[:, None, 1] - truth_xy[None, :, 1],
        )
        if len(det_xy)
        else np.zeros((0, len(truth_xy)))
    )
    # distance of each detection to each group: its nearest member
    cost = np.full((len(det_xy), n_groups), big)
    member = np.zeros((len(det_xy), n_groups), dtype=int)
    for gi in range(n_groups):
        idx = np.flatnonzero(grp == gi)
        if len(det_xy):
            j = np.argmin(d[:, idx], axis=1)
            cost[:, gi] = d[np.arange(len(det_xy)), idx[j]]
            member[:, gi] = idx[j]
    c = np.where(cost <= gate, cost, big)
    ri, ci = (
        linear_sum_assignment(c)
        if len(det_xy)
        else (np.array([], int), np.array([], int))
    )
    ok = c[ri, ci] < big
    ri, ci = ri[ok], ci[ok]
    err = cost[ri, ci] / units_per_m * 100
    tm = member[ri, ci]
    matched = len(ri)
    found = matched / n_groups
    precision = matched / len(det_xy) if len(det_xy) else 0.0
    f1 = 2 * found * precision / (found + precision) if matched else 0.0
    h_mae = None
    if det_h is not None and truth_h is not None and matched:
        h_mae = float(np.mean(np.abs(det_h[ri] - truth_h[tm])) * 100)
    off = (
        (det_xy[ri] - truth_xy[tm]).mean(axis=0) / units_per_m * 100
        if matched
        else np.zeros(2)
    )
    dbl_recall = dbl_precision = None
    if det_double is not None and matched:
        sizes = np.bincount(grp, minlength=n_groups)
        is_double = sizes[ci] >= 2  # matched group is a double seeding
        flagged = np.asarray(det_double, bool)[ri]
        if is_double.any():
            dbl_recall = round(float(np.mean(flagged[is_double])), 4)
        if flagged.any():
            dbl_precision = round(float(np.mean(is_double[flagged])), 4)
    return Scores(
        truth_plants=len(truth_xy),
        doubles=len(truth_xy) - n_groups,
        expected=n_groups,
        detections=len(det_xy),
        matched=matched,
        found=round(found, 4),
        precision=round(precision, 4),
        f1=round(f1, 4),
        stem_error_mean_cm=round(float(err.mean()), 3) if matched else float("nan"),
        stem_error_median_cm=round(float(np.median(err)), 3)
        if matched
        else float("nan"),
        stem_error_max_cm=round(float(err.max()), 3) if matched else float("nan"),
        height_mae_cm=round(h_mae, 3) if h_mae is not None else None,
        mean_offset_cm=(round(float(off[0]), 3), round(float(off[1]), 3)),
        gate_cm=round(gate / units_per_m * 100, 3),
        doubles_flagged_recall=dbl_recall,
        doubles_flagged_precision=dbl_precision,
    )


def common_offset(
    det_xy: np.ndarray, truth_xy: np.ndarray, gate: float, search: float
) -> np.ndarray:
    """The shift (x, y) that best lays the detections on the truth: a map made from
    GPS-georegistered imagery carries the GPS's common error. Chosen by the most
    detections within half the gate over a grid of shifts up to ``search``, then
    refined by the mean of the matched pairs."""
    from scipy.spatial import cKDTree

    if len(det_xy) == 0:
        return np.zeros(2)
    tree = cKDTree(truth_xy)
    step = gate / 4
    grid = np.arange(-search, search + 1e-9, step)
    best, best_n = np.zeros(2), -1.0
    for dx in grid:
        for dy in grid:
            if dx * dx + dy * dy > search * search:
                continue
            d, _ = tree.query(det_xy - (dx, dy), distance_upper_bound=gate / 2)
            n = float(np.sum(np.isfinite(d))) - 1e-3 * float(np.hypot(dx, dy))
            if n > best_n:
                best, best_n = np.array([dx, dy]), n
    for _ in range(3):
        d, j = tree.query(det_xy - best, distance_upper_bound=gate / 2)
        ok = np.isfinite(d)
        if not ok.any():
            break
        best = (det_xy[ok] - truth_xy[j[ok]]).mean(axis=0)
    return best


def score_map(
    plants, truth: list[dict], gate: float, units_per_m: float = 1.0
) -> Scores:
    """A plant map (PlantDetection list) against truth rows (truth.csv columns), both
    in the cloud's frame; ``gate`` in cloud units."""

    def col(rows, key):
        return np.array([r[key] for r in rows])

    return evaluate(
        np.array([[p.x, p.y] for p in plants]).reshape(-1, 2),
        np.array([p.height_m for p in plants]),
        np.column_stack([col(truth, "x"), col(truth, "y")]),
        col(truth, "height_m"),
        col(truth, "plant_id"),
        col(truth, "double_of"),
        gate,
        units_per_m,
        det_double=np.array([p.probable_double for p in plants], bool),
    )
