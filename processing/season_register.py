"""Two flights' maps of one plot put onto each other, rigidly in the plane: the GPS
puts each flight's map somewhere else by a metre or two, and turns it a little. The
turn comes from the rows' directions; the shift from a vote of every pair of plants
within ``SEARCH_M`` (the true shift is the one most plants agree on: a shift by a
row or a seed spacing loses the plot's edge rows and the seeding's irregular
spacing), refined by least squares on the pairs it matches one-to-one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SEARCH_M = 3.0  # the largest shift between two flights' maps: twice a single-
# frequency GPS's common error (1-1.5 m) plus the plot's own placement
VOTE_BIN_M = 0.02  # the shift vote's resolution: a stem position's error
CANDIDATES = 16  # the vote's strongest peaks refined: the true shift and the
# lattice's around it (a row either way, two seeds either way: 3 x 5), where a
# map's stem error blurs them into one another
HEIGHT_TIE = 0.8  # a motion matching this share of the best's plants is as good
# by the pairs alone: where a map misses plants, a seed spacing off loses only the
# rows' end plants


@dataclass(frozen=True)
class Registration:
    rotation_deg: float
    shift_m: tuple[float, float]
    matched: int
    plants: int


def row_angle(xy: np.ndarray, row: np.ndarray) -> float:
    """The rows' direction (radians, modulo pi): the median of each row's principal
    axis."""
    angles, weights = [], []
    for r in np.unique(row):
        p = xy[row == r]
        if len(p) < 3:
            continue
        c = p - p.mean(axis=0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        angles.append(math.atan2(vt[0, 1], vt[0, 0]) % math.pi)
        weights.append(len(p))
    if not angles:
        c = xy - xy.mean(axis=0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        return math.atan2(vt[0, 1], vt[0, 0]) % math.pi
    a = np.array(angles)
    ref = a[np.argmax(weights)]
    a = ref + (a - ref + math.pi / 2) % math.pi - math.pi / 2  # about one row's
    return float(np.median(a))


def _rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _vote_shifts(ref: np.ndarray, moved: np.ndarray, sep_m: float) -> list[np.ndarray]:
    """The shifts that most pairs (ref - moved, within SEARCH_M) agree on: the vote's
    CANDIDATES strongest peaks at least ``sep_m`` apart, strongest first."""
    from scipy.ndimage import maximum_filter, uniform_filter
    from scipy.spatial import cKDTree

    tree = cKDTree(ref)
    diffs = []
    for i, nb in enumerate(tree.query_ball_point(moved, SEARCH_M)):
        if nb:
            diffs.append(ref[nb] - moved[i])
    if not diffs:
        return [np.zeros(2)]
    d = np.concatenate(diffs)
    n = int(math.ceil(2 * SEARCH_M / VOTE_BIN_M))
    h, xe, ye = np.histogram2d(
        d[:, 0], d[:, 1], bins=n, range=[[-SEARCH_M, SEARCH_M]] * 2
    )
    h = uniform_filter(h, size=3, mode="constant")  # a stem's error spans bins
    size = max(3, 2 * int(sep_m / VOTE_BIN_M) + 1)
    peak = (h == maximum_filter(h, size=size, mode="constant")) & (h > 0)
    i, j = np.nonzero(peak)
    order = np.argsort(h[i, j])[::-1][:CANDIDATES]
    cx, cy = (xe[:-1] + xe[1:]) / 2, (ye[:-1] + ye[1:]) / 2
    return [np.array([cx[i[k]], cy[j[k]]]) for k in order]


def _rank_corr(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's correlation (0 where it cannot be told)."""
    from scipy.stats import spearmanr

    if len(a) < 5 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return 0.0
    return float(spearmanr(a, b).statistic)


def pairs(a: np.ndarray, b: np.ndarray, gate: float):
    """One-to-one pairs of ``a`` and ``b`` nearer than ``gate``: the most pairs,
    then the least distance (Hungarian, on each cluster of plants within the gate
    of each other; a plant with one candidate that has no other is paired as it
    is)."""
    from scipy.optimize import linear_sum_assignment
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    none = np.zeros(0, int), np.zeros(0, int)
    if not len(a) or not len(b):
        return none
    d = cKDTree(a).sparse_distance_matrix(cKDTree(b), gate, output_type="coo_matrix")
    if d.nnz == 0:
        return none
    na = len(a)
    graph = coo_matrix(
        (np.ones(d.nnz), (d.row, na + d.col)), shape=(na + len(b), na + len(b))
    )
    _, label = connected_components(graph, directed=False)
    comp = label[d.row]
    edges = np.bincount(comp)
    single = edges[comp] == 1
    ia, ib = [d.row[single]], [d.col[single]]
    rest = np.flatnonzero(~single)
    rest = rest[np.argsort(comp[rest], kind="stable")]  # each cluster's edges
    big = 1e6
    for idx in np.split(rest, np.flatnonzero(np.diff(comp[rest])) + 1):
        if not len(idx):
            continue
        ra, ua = np.unique(d.row[idx], return_inverse=True)
        rb, ub = np.unique(d.col[idx], return_inverse=True)
        cost = np.full((len(ra), len(rb)), big)
        cost[ua, ub] = d.data[idx]
        r, c = linear_sum_assignment(cost)
        ok = cost[r, c] < big
        ia.append(ra[r[ok]])
        ib.append(rb[c[ok]])
    ia, ib = np.concatenate(ia), np.concatenate(ib)
    order = np.argsort(ia)
    return ia[order], ib[order]


def register(
    ref_xy: np.ndarray,
    ref_angle: float,
    xy: np.ndarray,
    angle: float,
    gate: float,
    ref_h: np.ndarray | None = None,
    h: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, Registration]:
    """The rigid motion (R, t) that puts ``xy`` onto ``ref_xy``: x' = R x + t.

    Each of the vote's strongest shifts is refined; the one matching the most
    plants wins, unless another matching nearly as many (HEIGHT_TIE) pairs the
    plants' heights (``ref_h``, ``h``) clearly better. A plant's vigour stays with
    it, so a plant taller than its neighbours on one date is taller on the next;
    a motion one seed spacing along the rows off pairs each plant with its
    neighbour, whose height is not its own. Where a map finds few of its plants,
    the pairs alone cannot tell the two apart (the rows' lattice repeats), the
    heights can."""
    found = []
    centre = xy.mean(axis=0)
    for flip in (0.0, math.pi):  # a row's direction has no sign
        theta = ref_angle - angle + flip
        R = _rot(theta)
        moved = (xy - centre) @ R.T + ref_xy.mean(axis=0)
        for t in _vote_shifts(ref_xy, moved, gate):
            R_all, t_all = R, ref_xy.mean(axis=0) - R @ centre + t
            for _ in range(3):  # least squares on the matched pairs
                cur = xy @ R_all.T + t_all
                ia, ib = pairs(ref_xy, cur, gate)
                if len(ia) < 3:
                    break
                R_all, t_all = _kabsch(xy[ib], ref_xy[ia])
            ia, ib = pairs(ref_xy, xy @ R_all.T + t_all, gate)
            rho = (
                _rank_corr(ref_h[ia], h[ib])
                if ref_h is not None and h is not None
                else 0.0
            )
            found.append((len(ia), rho, R_all, t_all))
    best = max(found, key=lambda f: f[0])
    close = []  # the distinct motions matching nearly as many
    for f in found:
        if f[0] >= HEIGHT_TIE * best[0] and f[0] >= 5:
            if not any(np.allclose(f[3], g[3], atol=gate) for g in close):
                close.append(f)
    others = [f for f in close if not np.allclose(f[3], best[3], atol=gate)]
    if others:
        from scipy.stats import norm

        tall = max(others, key=lambda f: f[1])
        # clearly better: two rank correlations over m pairs differ by chance with
        # a standard error of about sqrt(2 / m); the best of several tries must
        # beat the most pairs' by that at 5 % over them all (Bonferroni), or the
        # heights tell nothing
        z = float(norm.isf(0.025 / len(others)))
        if tall[1] - best[1] > z * math.sqrt(2.0 / tall[0]):
            best = tall
    m, _, R, t = best
    deg = math.degrees(math.atan2(R[1, 0], R[0, 0]))
    return (
        R,
        t,
        Registration(round(deg, 3), (round(t[0], 3), round(t[1], 3)), m, len(xy)),
    )


def _kabsch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    R = vt.T @ np.diag([1.0, d]) @ u.T
    return R, cd - R @ cs
