"""The stems' positions across their rows, read against the planter's lines.

A planter drops its seeds on a line: a stem stands off its row's line by the
planter's own scatter. A stem is measured there from its stalk; where the cloud
shows too little of the stalk, the axis is fitted to what rises beside it (a
seedling's leaf base, the lower leaves of a plant whose stalk the cloud lost), and
the stem is placed off the line by more than any seed fell. The two kinds show as
two widths in the stems' distances from their row lines: the field's own planter
scatter, and a wider one of misplaced stems. Both are read from the map's stems (a
two-component zero-mean Gaussian mixture by EM) and each stem is moved toward its
row's line by its posterior: a stem that is likely of the wide kind keeps only the
share of its offset that the planter's scatter explains (core / wide variance, the
posterior mean of a normal prior under a normal error). Where the field's stems
show one width, or where the wide ones show as much of their stalks as the others
(a planter that threw some seeds wide: the cloud placed them right), nothing moves:
misplaced stems are those the cloud shows less of.

A stem whose stalk the cloud shows on every level from the soil to its top is a
measurement, not a guess: it stays where it was measured, however far off its line
(a seed the planter threw aside).
"""

from __future__ import annotations

import numpy as np

# fewer stems than this fix no two widths: a variance read from n points has a
# relative standard error of sqrt(2 / n), a quarter at 30
MIN_STEMS = 30
EM_ITERATIONS = 200
# a row's line is refitted on its stems within this many robust standard
# deviations of the first fit (the misplaced ones lie on either side)
LINE_SIGMAS = 2.5


def _robust_sd(r: np.ndarray) -> float:
    return float(1.4826 * np.median(np.abs(r - np.median(r))))


def row_lines(xy: np.ndarray, row_of: np.ndarray, row_y: np.ndarray) -> np.ndarray:
    """Each stem's row line across the rows at its place along them: a line fitted
    through the row's own stems (a planter's pass sows along its own line; rows are
    not all parallel), robustly; the row's comb offset where it has under three."""
    line = np.asarray(row_y, float)[row_of].copy()
    for r in np.unique(row_of):
        mine = row_of == r
        x, y = xy[mine, 0], xy[mine, 1]
        if mine.sum() < 3 or np.ptp(x) <= 0:
            continue
        b, a = np.polyfit(x, y, 1)
        res = y - (a + b * x)
        keep = np.abs(res) <= LINE_SIGMAS * _robust_sd(res) + 1e-12
        if keep.sum() >= 3 and np.ptp(x[keep]) > 0:
            b, a = np.polyfit(x[keep], y[keep], 1)
        line[mine] = a + b * x
    return line


def two_widths(r: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(core variance, wide variance, each point's posterior of the wide one) of a
    zero-mean two-component normal mixture fitted to ``r`` by EM. A sample of one
    normal splits into two close widths by chance: ``onto_rows`` moves nothing
    unless the wide stems also show less of their stalks."""
    v = np.asarray(r, float) ** 2
    tiny = 1e-12 + 1e-9 * float(v.mean())
    s1, s2, pi = float(np.median(v)) + tiny, float(np.percentile(v, 90)) + tiny, 0.2
    w = np.zeros(len(v))
    for _ in range(EM_ITERATIONS):
        l1 = (1 - pi) * np.exp(-v / (2 * s1)) / np.sqrt(s1)
        l2 = pi * np.exp(-v / (2 * s2)) / np.sqrt(s2)
        w_new = l2 / np.maximum(l1 + l2, 1e-300)
        pi = float(np.clip(w_new.mean(), 1e-6, 1 - 1e-6))
        s1 = float(((1 - w_new) * v).sum() / max((1 - w_new).sum(), 1e-9)) + tiny
        s2 = float((w_new * v).sum() / max(w_new.sum(), 1e-9)) + tiny
        if s1 > s2:  # the core is the narrow one
            s1, s2, w_new, pi = s2, s1, 1 - w_new, 1 - pi
        done = np.abs(w_new - w).max() < 1e-6
        w = w_new
        if done:
            break
    return s1, s2, w


def _less_stalk(cont: np.ndarray, w: np.ndarray) -> bool:
    """Whether the stems of the wide kind (posterior ``w``) show less of their
    stalks (``cont``: the share of height levels with stalk points) than the
    others, by over two standard errors of the difference of the two means."""
    n_w, n_c = float(w.sum()), float((1 - w).sum())
    if n_w < 1 or n_c < 1:
        return False
    m_w = float((w * cont).sum() / n_w)
    m_c = float(((1 - w) * cont).sum() / n_c)
    v_w = float((w * (cont - m_w) ** 2).sum() / n_w)
    v_c = float(((1 - w) * (cont - m_c) ** 2).sum() / n_c)
    se = np.sqrt(v_w / n_w + v_c / n_c)
    return m_c - m_w > 2 * se


def onto_rows(
    xy: np.ndarray, row_of: np.ndarray, row_y: np.ndarray, continuity: np.ndarray
) -> tuple[np.ndarray, dict]:
    """``xy`` (row-aligned, m: x along the rows, y across) with each stem moved
    toward its row's line by its posterior (module doc), and what was read."""
    xy = np.array(xy, float)
    if len(xy) < MIN_STEMS:
        return xy, {"stems": len(xy), "moved": 0}
    line = row_lines(xy, row_of, row_y)
    res = xy[:, 1] - line
    s1, s2, w = two_widths(res)
    cont = np.asarray(continuity, float)
    if w.any() and not _less_stalk(cont, w):
        # the wide stems show their stalks as well as the others: the planter
        # threw them wide, the cloud did not misplace them
        s2, w = s1, np.zeros(len(w))
    keep = (1 - w) + w * s1 / s2  # the share of its offset a stem keeps
    whole = cont >= 1.0
    keep = np.where(whole, 1.0, keep)
    new = xy.copy()
    new[:, 1] = xy[:, 1] - (1 - keep) * res
    shift = np.abs(new[:, 1] - xy[:, 1])
    moved = shift > 0.001  # a millimetre: moved at all
    return new, {
        "stems": len(xy),
        "core_sd_cm": round(100 * float(np.sqrt(s1)), 2),
        "wide_sd_cm": round(100 * float(np.sqrt(s2)), 2),
        "wide_share": round(float(w.mean()), 3),
        # placed more by their row's line than by the cloud: likelier misplaced
        "placed": int(np.count_nonzero((w > 0.5) & ~whole)),
        "moved": int(moved.sum()),
        "moved_median_cm": round(100 * float(np.median(shift[moved])), 2)
        if moved.any()
        else 0.0,
    }
