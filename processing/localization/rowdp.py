"""Choosing the plants of a row by dynamic programming, with the planter as a prior.

A planter drops seeds at a nominal spacing ``s``: along a row the plants form a
renewal process. A gap of about ``k * s`` means ``k - 1`` seeds that gave no plant
(a miss); a gap under half the spacing is a double seeding, which is rare and is
reported once (as the drone paper does). So a second plant within a fraction of the
spacing of another must be earned by overwhelming evidence of its own, never by a
leaf's votes, while a weak plant standing where the spacing says a plant should
stand is kept.

Each row's candidates (sorted along the row) are chosen to maximise

    sum over chosen i of  log(v_i / tau)  +  sum over consecutive gaps of  G(gap)

where ``v_i`` is the candidate's evidence (its votes), ``tau`` the level at which a
candidate is as likely a plant as not, and ``G`` the log-prior of the gap. The row's
ends are free: a row may start and stop anywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# The planter's priors. Precision planters place seeds with a coefficient of
# variation of spacing of about 0.2-0.35 (ASABE's uniformity measures); 0.3 covers
# the sloppy end. A seed gives no plant about one time in ten (emergence of 85-95 %),
# and two seeds fall in one place a few times in a hundred.
SPACING_CV = 0.3
MISS_P = 0.10
DOUBLE_P = 0.05
# The field's own miss rate is read against MISS_P as a prior worth this many seed
# slots: emergence differs from field to field (50-98 %), so a row's worth of
# slots outweighs it, and a small plot's few slots do not read as "no misses"
PRIOR_SLOTS = 10
# A row interrupted (a wet spot, a hole in the cloud, a stretch hidden from the
# camera) costs no more than three misses in a row: beyond that a longer gap is no
# less likely, and the plants on either side still stand
BREAK_MISSES = 3
# Evidence against a candidate that is not its votes (a rule of the stalk's it
# fails: few stem points at the soil, a stalk seen in pieces, a leaf's peak beside
# a stronger plant) weighs as the log-odds of a rule right nineteen times in
# twenty, once however many fail: they read one thing, how little of a plant the
# cloud shows there, so a plant whose stalk the cloud lost fails them together
RULE_LOG_ODDS = float(np.log(19.0))
# A candidate with a quarter of the votes of the row's typical plant is, a priori,
# as likely a leaf as a plant: half of a plant's stalk and whorl seen from one side
# gives half its votes, and a leaf's overlap rarely more than a fifth
EVEN_ODDS = 0.25
# a candidate's evidence is weighed against its row's within this many seed
# spacings on either side (local_evidence): five seed slots, the stretch a
# planter's pass sows alike
LOCAL_SLOTS = 2.5
# log-odds per log of the vote ratio: plants' votes spread over about a factor of
# two (lognormal sigma ~0.7 in log), leaf maxima sit about four times lower, so the
# log-likelihood ratio of two such lognormals rises by log(4)/0.7**2 ~ 2.8 per
# unit of log votes; 2 keeps it on the cautious side
EVIDENCE_SLOPE = 2.0


@dataclass(frozen=True)
class RowPrior:
    spacing: float  # nominal seed spacing, the candidates' units
    cv: float = SPACING_CV
    miss_p: float = MISS_P
    double_p: float = DOUBLE_P

    def gap_log_prior(self, g: np.ndarray) -> np.ndarray:
        """log-prior of gaps ``g`` between consecutive plants of a row."""
        s = self.spacing
        g = np.asarray(g, dtype=float)
        k = np.maximum(np.round(g / s), 1.0)
        d = g - k * s
        sigma2 = (self.cv * s) ** 2 * k  # deviations add up over missed seeds
        out = -(d * d) / (2 * sigma2) + (k - 1) * np.log(self.miss_p)
        out = np.maximum(out, BREAK_MISSES * np.log(self.miss_p))
        return np.where(g < 0.5 * s, np.log(self.double_p), out)

    def edge_log_prior(self, d: np.ndarray) -> np.ndarray:
        """log-prior of a row's first (last) plant standing ``d`` from the row's
        start (end): the seed slots before it gave no plant."""
        slots = np.maximum(np.floor(np.asarray(d, float) / self.spacing - 0.5), 0.0)
        return np.maximum(
            slots * np.log(self.miss_p), BREAK_MISSES * np.log(self.miss_p)
        )


def choose_row(
    x: np.ndarray,
    evidence: np.ndarray,
    prior: RowPrior,
    extent: tuple[float, float] | None = None,
) -> np.ndarray:
    """Indices (into ``x``) of the plants chosen in one row. ``evidence`` is each
    candidate's log-odds of being a plant on its own; ``extent`` the row's start
    and end along it (default: its first and last candidate)."""
    n = len(x)
    if n == 0:
        return np.zeros(0, dtype=int)
    order = np.argsort(x, kind="stable")
    xs, ev = np.asarray(x, float)[order], np.asarray(evidence, float)[order]
    lo, hi = extent if extent is not None else (xs[0], xs[-1])
    head = prior.edge_log_prior(xs - lo)
    tail = prior.edge_log_prior(hi - xs)
    best = np.empty(n)
    back = np.full(n, -1)
    for j in range(n):
        start = ev[j] + head[j]  # the row's first plant
        if j:
            cand = best[:j] + prior.gap_log_prior(xs[j] - xs[:j]) + ev[j]
            i = int(np.argmax(cand))
            if cand[i] > start:
                best[j], back[j] = cand[i], i
                continue
        best[j] = start
    # the row's last plant; an empty row: every slot missed
    total = best + tail
    j = int(np.argmax(total))
    if total[j] <= prior.edge_log_prior(np.array([hi - lo]))[0]:
        return np.zeros(0, dtype=int)
    chosen = []
    while j >= 0:
        chosen.append(j)
        j = int(back[j])
    return np.sort(order[np.array(chosen)])


def evidence_from_votes(votes: np.ndarray, typical: float) -> np.ndarray:
    """Log-odds of a candidate being a plant from its votes, against the row's (or
    the field's) typical plant."""
    tau = EVEN_ODDS * max(float(typical), 1e-12)
    return EVIDENCE_SLOPE * np.log(np.maximum(np.asarray(votes, float), 1e-12) / tau)


def _unknown_slots(x, row_of, sure, spacing: float, extent) -> int:
    """The seed slots whose state the candidates leave open: in each gap the sure
    plants of a row leave (its ends too, from a slot before the plot's first
    candidate to one after its last), the free slots that hold doubtful
    candidates (at least half a spacing from the plants on either side; a
    spacing apart, a slot each)."""
    n = 0
    for r in np.unique(row_of):
        mine = row_of == r
        doubt = np.sort(x[mine & ~sure])
        if not len(doubt):
            continue
        anchors = np.concatenate(
            [[extent[0] - spacing], np.sort(x[mine & sure]), [extent[1] + spacing]]
        )
        for a, b in zip(anchors[:-1], anchors[1:]):
            free = int(np.round((b - a) / spacing)) - 1
            inside = doubt[(doubt > a + spacing / 2) & (doubt < b - spacing / 2)]
            if free < 1 or not len(inside):
                continue
            groups = 1 + int(np.count_nonzero(np.diff(inside) >= spacing / 2))
            n += min(free, groups)
    return n


def miss_rate(x, row_of, ev, spacing: float, extent) -> float:
    """This field's share of seed slots without a plant, read from the slots whose
    state is known: a sure plant (positive log-odds on its own) stands there, or no
    candidate does. A slot holding only doubtful candidates is what the prior is
    to judge, so it counts on neither side: counted as a miss, a field whose cloud
    lost some plants' stalks would read misses as cheap and drop those plants.
    Read against MISS_P, worth PRIOR_SLOTS slots; between 2 % and 50 % (a stand
    under half the seeds is replanted)."""
    x, row_of, sure = np.asarray(x, float), np.asarray(row_of), np.asarray(ev) > 0
    slots = len(np.unique(row_of)) * ((extent[1] - extent[0]) / spacing + 1)
    known = max(slots - _unknown_slots(x, row_of, sure, spacing, extent), 1.0)
    missed = max(known - np.count_nonzero(sure), 0.0)
    rate = (missed + MISS_P * PRIOR_SLOTS) / (known + PRIOR_SLOTS)
    return float(np.clip(rate, 0.02, 0.5))


def choose_plants(
    x: np.ndarray,
    row_of: np.ndarray,
    votes: np.ndarray,
    spacing: float,
    typical: float | None = None,
    penalty: np.ndarray | None = None,
) -> np.ndarray:
    """A mask of the candidates kept, row by row. ``typical`` defaults to the
    median votes of the candidates; ``penalty`` is log-odds against each (rules
    it fails)."""
    votes = np.asarray(votes, float)
    keep = np.zeros(len(votes), dtype=bool)
    if not len(votes):
        return keep
    if typical is None:
        typical = float(np.median(votes))
    ev = evidence_from_votes(votes, typical)
    if penalty is not None:
        ev = ev - np.asarray(penalty, float)
    x = np.asarray(x, float)
    extent = (float(x.min()), float(x.max()))  # a plot's rows span about as long
    prior = RowPrior(spacing, miss_p=miss_rate(x, row_of, ev, spacing, extent))
    for r in np.unique(row_of):
        idx = np.flatnonzero(row_of == r)
        keep[idx[choose_row(x[idx], ev[idx], prior, extent)]] = True
    return keep


def nearest_row(y, row_y) -> np.ndarray:
    """The index of the row line (``row_y``, across the rows) nearest each ``y``."""
    y, row_y = np.asarray(y, float), np.asarray(row_y, float)
    if not len(y):
        return np.zeros(0, dtype=int)
    return np.argmin(np.abs(y[:, None] - row_y[None, :]), axis=1)


def from_own_lines(
    xy: np.ndarray, row_of: np.ndarray, fit: np.ndarray, res: np.ndarray
) -> np.ndarray:
    """Each point's distance across its row from a line fitted through the row's
    ``fit`` points (a planter's pass sows along its own line; rows are not all
    parallel); ``res`` where a row has fewer than three of them, which fix no line."""
    res = np.array(res, float)
    for r in np.unique(row_of):
        mine = row_of == r
        on = mine & fit
        if on.sum() >= 3 and np.ptp(xy[on, 0]) > 0:
            b, a = np.polyfit(xy[on, 0], xy[on, 1], 1)
            res[mine] = np.abs(xy[mine, 1] - (a + b * xy[mine, 0]))
    return res


def keep_on_rows(
    xy: np.ndarray,
    votes: np.ndarray,
    ok: np.ndarray,
    row_y: np.ndarray,
    spacing: float,
    penalty: np.ndarray | None = None,
) -> tuple[np.ndarray, int]:
    """``ok`` narrowed to the candidates the planter's spacing makes likely, each
    row on its own (``xy`` in the row-aligned frame: x along the rows, y across;
    ``penalty`` log-odds against each candidate). Returns the mask and how many
    candidates it dropped."""
    idx = np.flatnonzero(ok)
    if not len(idx):
        return ok.copy(), 0
    row_of = nearest_row(xy[idx, 1], row_y)
    pen = None if penalty is None else np.asarray(penalty, float)[idx]
    keep = choose_plants(
        xy[idx, 0], row_of, np.asarray(votes)[idx], spacing, penalty=pen
    )
    out = ok.copy()
    out[idx[~keep]] = False
    return out, int((~keep).sum())


def local_evidence(xy, votes, ok, row_y, spacing: float) -> np.ndarray:
    """Each candidate's density against its row's candidates within
    LOCAL_SLOTS seed spacings of it: a plant's density grows with its size,
    and a stretch of a row that came up late holds small plants, whose place a
    field-wide typical would read as a leaf's."""
    row_of = nearest_row(xy[:, 1], row_y)
    field = float(np.median(votes[ok]))
    local = np.full(len(votes), field)
    for i in np.flatnonzero(ok):
        near = (
            ok
            & (row_of == row_of[i])
            & (np.abs(xy[:, 0] - xy[i, 0]) <= LOCAL_SLOTS * spacing)
        )
        local[i] = np.median(votes[near])
    return votes / np.maximum(local, 1e-12)
