"""Telling stalks from leaf-overlap maxima, beyond the paper's extraction rules.

Every threshold is relative to the field's own strong plants, so a field of small
plants is judged against small plants; a stalk's continuity also against the
field's own leaf peaks, so a cloud that shows leaves without stalks is judged by
what its leaves show.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize, special

from processing.localization.lateral import MIN_STEMS, two_widths
from processing.localization.rowdp import RULE_LOG_ODDS, from_own_lines, nearest_row
from processing.localization.stems import Stem

STRONG = 0.6  # votes above this share of the 90th percentile: surely plants
# the row tolerance from the strong plants' distances from their rows' lines: four
# standard deviations of the planter's scatter (a seed's lateral error is normal:
# one plant in 16,000 lies further)
TOL_SIGMAS = 4.0
MIN_STRONG = 8  # fewer strong plants than this read no spread
WEAK = 0.2  # votes below this share of the strong plants' (90th percentile): no plant
# A maize plant a tenth the height of the field's sure plants is four leaf stages or
# more behind them (V2 at 5-8 cm beside V6 at 40-60 cm): it came up weeks late and is
# no more than a weed to the crop. A "plant" whose column holds nothing that high
# beside a tall crop is what lies on the soil (a leaf's tip, a clod): it rises a
# level or two, so it is full by itself and votes as a stalk's base does where the
# stalks hide. A plant whose stalk the track lost still stands in its column
SHORT = 0.1
# Rules that only ever weigh against a candidate: a stalk the track lost under a
# leaf stands in its column as a leaf's tip under a neighbour's leaf does, and only
# the planter's spacing (the row prior) tells a plant in its seed slot from a leaf
# past the row's end
ALWAYS_SOFT = ("short_top",)


def validate_stems(
    stems: list[Stem],
    votes: np.ndarray,
    row_y_m: np.ndarray,
    seed_spacing_m: float,
    row_tolerance_m: float,
    soft: tuple[str, ...] = (),
    height_from_m: float = 0.0,
):
    """Which detections are plants, why the others were rejected, and how many of
    the ``soft`` rules each fails: those do not reject (evidence against a
    detection, weighed by the row prior with everything else)."""
    n = len(stems)
    if n == 0:
        return np.zeros(0, bool), {}, np.zeros(0)
    ref = float(np.percentile(votes, 90))
    strong = votes >= STRONG * ref  # the plants this field leaves no doubt about
    base = np.array([s.base_points for s in stems])
    cont = np.array([s.continuity for s in stems])
    xy = np.array([[s.x_m, s.y_m] for s in stems])
    row_of = nearest_row(xy[:, 1], row_y_m)
    lat = np.abs(xy[:, 1] - row_y_m[row_of])
    sigma = robust_sigma(lat[strong])
    own = from_own_lines(xy, row_of, strong, lat)
    own_sigma = _planters_scatter(own[strong])
    weak = votes < WEAK * ref
    leafy = dominated(xy, votes, 0.75 * seed_spacing_m)
    # over the soil: measured from ``height_from_m`` up where the stalks show from there
    tops = np.array([[s.height_m, s.column_top_m] for s in stems])
    heights = height_from_m + tops[:, 0]
    column = height_from_m + tops.max(axis=1)
    stalk_at = 0.6 * float(np.median(cont[strong]))
    short_of = SHORT * float(np.median(heights[strong]))  # the sure plants' tenth
    rules = {
        # too few votes to be any plant of this field
        "weak": weak,
        # no stem points near the soil, and votes a leaf could gather
        # (judged only where this field's plants do show their stem bases)
        "no_stem": (np.median(base[strong]) >= 10)
        & (base < 0.1 * float(np.median(base[strong])))
        & (votes < STRONG * ref),
        # a stalk stands continuously from the soil to its top; a leaf does not:
        # under 0.6 of the strong plants' continuity, or under what this field's
        # leaves show where they show less (a stalk seen in patches is more)
        "broken": cont < min(stalk_at, _leaf_continuity(cont, weak | leafy)),
        # the row check on the fitted stem bases, which sit on the row line far more
        # tightly than vote peaks
        "off_row": lat > max(row_tolerance_m, 4 * sigma),
        # further from its row's own line than the planter puts a seed (TOL_SIGMAS
        # of its scatter, read apart from the peaks strewn across the row); soft,
        # so a plant a lean or a hidden base carried off the line keeps an empty
        # seed slot, and a drooped leaf's tip beside a plant does not take one
        "off_own_line": own > max(row_tolerance_m, TOL_SIGMAS * own_sigma),
        # a weak peak closer to a much stronger plant than a planter puts seeds
        # (closer than 3/4 of a seed spacing: one gap in five at a planter's
        # spacing CV of 0.3; farther, the row prior weighs the gap by itself)
        "leaf_of_neighbour": leafy,
        # far shorter than the field's sure plants: no plant a survey maps
        "short": column < short_of,
        # its own stalk, followed up from the soil, ends that low, and only
        # something over its column rises higher (a neighbour's leaf arching over
        # a gap or past the row's end): always soft (ALWAYS_SOFT)
        "short_top": heights < short_of,
    }
    ok = np.ones(n, dtype=bool)
    reasons = {}
    failed = np.zeros(n)
    for name, bad in rules.items():
        if name in soft or name in ALWAYS_SOFT:
            failed += bad
            continue
        reasons[name] = int((ok & bad).sum())
        ok &= ~bad
    return ok, reasons, failed


# the leaf peaks that tell how much of a stalk a leaf shows in this field: a 90th
# percentile of fewer than ten of them is their largest, one stray peak's
LEAF_SAMPLE = 10


def _leaf_continuity(cont: np.ndarray, leafy: np.ndarray) -> float:
    """Just over the continuity that 9 in 10 of this field's leaf peaks show
    (``leafy``: too weak for any plant, or a leaf of a much stronger plant beside
    it); infinite with too few of them to tell. How much of a stalk a leaf's peak
    shows depends on the sensing: a ToF camera sees none under a leaf between
    plants, so a stalk it sees in patches (a third of its levels) is more than a
    leaf; an SfM cloud's floating blobs and its leaves drawn down to the soil
    show half or more."""
    if leafy.sum() < LEAF_SAMPLE:
        return float("inf")
    return float(np.nextafter(np.percentile(cont[leafy], 90), np.inf))


def dominated(
    xy: np.ndarray, votes: np.ndarray, radius_m: float, ratio: float = 0.65
) -> np.ndarray:
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    stronger = votes[None, :] * ratio > votes[:, None]
    return np.any((d < radius_m) & stronger, axis=1)


def merge_close(
    xy: np.ndarray, votes: np.ndarray, ok: np.ndarray, radius_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Suppression again, on the fitted stem bases: strongest first, drop a plant
    within ``radius_m`` of a kept one (one double seeding, reported once); the kept
    one is a probable double when the dropped one had at least 40 % of its votes."""
    ok = ok.copy()
    twin = np.zeros(len(ok), dtype=bool)
    kept: list[int] = []
    for i in np.argsort(-votes, kind="stable"):
        if not ok[i]:
            continue
        if kept:
            d = np.hypot(xy[kept, 0] - xy[i, 0], xy[kept, 1] - xy[i, 1])
            j = int(np.argmin(d))
            if d[j] < radius_m:
                ok[i] = False
                twin[kept[j]] |= votes[i] >= 0.4 * votes[kept[j]]
                continue
        kept.append(i)
    return ok, twin


def row_tolerance(res: np.ndarray, lo: float, hi: float) -> float:
    """TOL_SIGMAS robust deviations of the strong plants' distances ``res`` from
    their rows, between ``lo`` and ``hi``."""
    return float(np.clip(TOL_SIGMAS * robust_sigma(res), lo, hi))


def robust_sigma(res: np.ndarray) -> float:
    """The standard deviation a half-normal's median distance ``res`` gives."""
    return 1.4826 * float(np.median(res)) if len(res) else 0.0


def lateral_sigma(res: np.ndarray, span: float, iterations: int = 200) -> float:
    """The planter's lateral scatter in distances ``res`` from the rows' lines,
    each at most ``span``: the half-normal part (truncated at ``span``) of a
    mixture with a uniform part. A seed lands off its row by a normal error,
    while a leaf's peak (a tip drooped to the soil, a blade across the row) lands
    anywhere across the band it was drawn from. Where such peaks are strong, a
    robust spread of all the distances reads the leaves' spread, not the
    planter's (a 5 cm band strewn evenly has a median of 2.5 cm: a 15 cm row
    check, whatever the seeds' own 1 cm scatter); the mixture's normal part
    does not."""
    r = np.asarray(res, float)
    r = r[(r >= 0) & (r <= span)]
    if len(r) < MIN_STRONG or span <= 0:
        return robust_sigma(res)
    sigma, w = max(robust_sigma(r), 1e-3 * span), 0.8
    for _ in range(iterations):
        mass = special.erf(span / (sigma * np.sqrt(2)))  # of the half-normal
        density = np.sqrt(2 / np.pi) / (sigma * mass) * np.exp(-0.5 * (r / sigma) ** 2)
        normal = w * density
        g = normal / (normal + (1 - w) / span)
        if g.sum() < 1e-9:
            break
        w_new = min(float(g.mean()), 1 - 1e-9)
        s_new = _truncated_sigma(float(np.sum(g * r * r) / g.sum()), span)
        done = abs(s_new - sigma) < 1e-6 * span and abs(w_new - w) < 1e-6
        sigma, w = s_new, w_new
        if done:
            break
    return sigma


def _planters_scatter(own: np.ndarray) -> float:
    """The planter's lateral scatter in the sure plants' distances ``own`` from
    their rows' own lines: the half-normal part of a mixture with a uniform part
    (`lateral_sigma`), or, where they are enough to fix two widths, the narrower of
    two normals if that is narrower still. Among a close-seeded field's sure peaks
    many are leaves a few centimetres off the line, too many and too close to read
    as strewn evenly across the band: they widen the half-normal to two to five
    times the planter's scatter, and make the wide normal."""
    sigma = lateral_sigma(own, float(np.max(own)))
    if len(own) >= MIN_STEMS:
        sigma = min(sigma, float(np.sqrt(two_widths(own)[0])))
    return sigma


def _truncated_sigma(m2: float, span: float) -> float:
    """The sigma whose half-normal, truncated at ``span``, has second moment
    ``m2``; capped where the moment is a uniform's (span^2 / 3) or over."""
    if m2 >= span * span / 3 * (1 - 1e-6):
        return 1e3 * span
    if m2 <= (1e-6 * span) ** 2:  # every distance nil: rows of one line each
        return 1e-6 * span

    def moment(sig):
        t = span / sig
        tail = 2 * t * np.exp(-0.5 * t * t) / np.sqrt(2 * np.pi)
        return sig * sig * (1 - tail / special.erf(t / np.sqrt(2))) - m2

    return float(optimize.brentq(moment, 1e-6 * span, 1e3 * span))


def near_row_lines(xy, votes, penalty, row_y, tol: float, cfg):
    """The stems within the row tolerance the field's strong plants need (a whole
    segment on the soil, density over STRONG of the 90th percentile):
    TOL_SIGMAS of their robust spread from the rows, between the configured
    tolerance and ``tol``. Leaves across wide rows make maxima whose clusters
    reach the soil a decimetre and more off the row. Returns the mask and the
    tolerance."""
    row_of = nearest_row(xy[:, 1], row_y)
    strong = (penalty == 0) & (votes >= STRONG * np.percentile(votes, 90))
    res = from_own_lines(
        xy, row_of, strong, np.abs(xy[:, 1] - np.asarray(row_y)[row_of])
    )
    if strong.sum() >= MIN_STRONG:
        tol = row_tolerance(res[strong], cfg.row_tolerance_m, tol)
    return res <= tol, tol


# the wide width must be twice the narrow one or more to read two kinds of peak: a
# sample of one normal splits by EM into two widths by chance, their ratio under
# two 19 times in 20 at 100 candidates (17 in 20 at the 30 MIN_STEMS asks for;
# the narrow width's floors below keep most such chance splits under it)
TWO_WIDTHS = 2.0


def lateral_evidence(xy, votes, ok, row_y, floor_m: float) -> np.ndarray:
    """Log-odds for each candidate from its distance to its row's own line. The
    candidates' distances (``ok`` ones) are read as two zero-mean normals by EM:
    the planter's narrow scatter (plants) and a wide one (leaves beside their
    plants, stems misplaced); each candidate gets the log-likelihood ratio of the
    two at its distance, within a rule's odds (rowdp.RULE_LOG_ODDS) either way.
    The narrow width is no narrower than the sure plants' own scatter
    (_planters_scatter) nor than ``floor_m`` (a stalk's width: no stem is placed
    closer than that); nothing where the two widths are not TWO_WIDTHS apart."""
    out = np.zeros(len(votes))
    if ok.sum() < MIN_STEMS:
        return out
    row_of = nearest_row(xy[:, 1], row_y)
    strong = ok & (votes >= STRONG * float(np.percentile(votes[ok], 90)))
    if strong.sum() < MIN_STRONG:
        return out
    lat = np.abs(xy[:, 1] - np.asarray(row_y)[row_of])
    own = from_own_lines(xy, row_of, strong, lat)
    s1, s2, _ = two_widths(own[ok])
    s1 = max(s1, _planters_scatter(own[strong]) ** 2, floor_m**2)
    if s2 < TWO_WIDTHS**2 * s1:
        return out
    llr = 0.5 * np.log(s2 / s1) - own**2 / 2 * (1 / s1 - 1 / s2)
    return np.clip(llr, -RULE_LOG_ODDS, RULE_LOG_ODDS)
