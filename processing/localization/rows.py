"""Rows: a Hough transform for evenly spaced parallel lines over (angle, spacing, offset).

Works in the ground plane's own 2-D coordinates and in the cloud's units, so it finds
the spacing before the scale is known; the scale then follows from the known row
spacing (the paper's Step 3). Pure functions over numpy arrays.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from processing.localization import harmonics
from processing.localization.config import thread_pool

log = logging.getLogger("processing")
N_BINS = 4096
MIN_PERIODS = 2.5  # a comb needs three rows; its outline's leakage has fewer periods
# a row stands out from the ground beside it: a midline is a row only when it
# carries this much more crop than the quarter lines on either side of it (a
# uniform fill between rows gives 1; a row a quarter spacing wide at its base, 2)
QUARTER_CONTRAST = 1.5
# a canopy's height slices: five, so that three agreeing are a majority of slices
# each still a fifth of the crop (thousands of points in a sampled cloud)
N_SLICES = 5
MIN_AGREEING = 3
AGREE_DEG = 2.0  # rows are straight to a degree or two over a plot (a planter's pass)
AGREE_SPACING = 0.04  # and evenly spaced within a few percent (the planter's bar)
AGREE_ROWS = 4  # an outline or a clump combs at three lines or fewer
ROW_SHARE = 0.35  # a row carries this share of the typical row's crop (carries_crop)


def _extent(r: np.ndarray) -> float:
    lo, hi = np.percentile(r, [1, 99])
    return max(float(hi - lo), 1e-12)


@dataclass(frozen=True)
class RowSet:
    """Rows as lines  u cos(angle) + v sin(angle) = offsets[k]  in plane coordinates.

    offsets are sorted; spacing is their common step (cloud units);
    angle_rad is the direction of the rows' normal; hough_contrast is the peak's
    power relative to the crop's total (1 = perfect comb).
    """

    angle_rad: float
    spacing: float
    offsets: np.ndarray
    hough_contrast: float
    row_weights: np.ndarray  # crop density of each row, relative to the strongest
    comb_spacing: float = 0.0  # the spacing of the comb alone, before the rows' fit
    slices_agreeing: int = 1  # height slices of the crop that comb alike (field_frame)


def _binned_extent(r: np.ndarray, h: np.ndarray, lo: float, width: float) -> float:
    """``_extent(r)`` read off ``r``'s histogram ``h`` (bins of ``width`` from
    ``lo``), to a bin: a 4096th of the crop's width, where sorting every angle's
    points took most of the comb's time."""
    cdf = np.count_nonzero(r < lo) + np.cumsum(h)
    q1, q99 = np.searchsorted(cdf, [0.01 * len(r), 0.99 * len(r)])
    return max(float(q99 - q1) * width, 1e-12)


def _histogram(r: np.ndarray, lo: float, width: float) -> np.ndarray:
    idx = ((r - lo) / width).astype(np.int64)
    idx = idx[(idx >= 0) & (idx < N_BINS)]
    return np.bincount(idx, minlength=N_BINS).astype(float)


def _envelope_weight(freqs: np.ndarray, f_lo: float) -> np.ndarray:
    """Power weight that removes the plot's envelope: the transfer function of
    subtracting a Gaussian smoothing wider than the longest row spacing."""
    sigma = 0.5 / f_lo
    return (1 - np.exp(-2 * (np.pi * sigma * freqs) ** 2)) ** 2


def _band_power(
    uv: np.ndarray, angles: np.ndarray, f_lo: float, f_hi: float, span: float
):
    """Per angle: the strongest periodicity (power, frequency) in the allowed band."""
    width = span / N_BINS
    pad = 2 * N_BINS
    freqs = np.fft.rfftfreq(pad, d=width)
    band = (freqs >= f_lo) & (freqs <= f_hi)
    env = _envelope_weight(freqs, f_lo)
    idx = np.flatnonzero(band)
    if not len(idx):  # a crop too narrow for one spacing of the band
        return np.zeros((len(angles), 2))

    def one(a: float) -> tuple[float, float]:
        r = uv[:, 0] * np.cos(a) + uv[:, 1] * np.sin(a)
        h = _histogram(r, -span / 2, width)
        p = np.abs(np.fft.rfft(h - h.mean(), n=pad)) ** 2 / max(h.sum(), 1) ** 2 * env
        # a comb of narrow rows has a harmonic at 2f too; the plot's outline does not
        score = p[idx] + p[np.minimum(2 * idx, len(p) - 1)]
        # and rows repeat at least MIN_PERIODS times across the crop at this angle
        extent = _binned_extent(r, h, -span / 2, width)
        score = np.where(freqs[idx] >= MIN_PERIODS / extent, score, 0.0)
        k = int(np.argmax(score))
        return score[k], freqs[idx[k]]

    with thread_pool() as pool:
        return np.array(list(pool.map(one, angles)))


def _dft_power(centres: np.ndarray, hist: np.ndarray, total: float, freqs: np.ndarray):
    """|sum_r h(r) exp(-2 pi i f r)|^2 / n^2 per frequency (``freqs`` evenly
    spaced): the comb's Hough vote, its phase giving the rows' offset."""
    # freqs are evenly spaced: each one's phasors are the last one's turned by
    # exp(-2 pi i df r), a product where a matrix of exponentials took 0.1 s
    df = freqs[1] - freqs[0] if len(freqs) > 1 else 0.0
    v = hist * np.exp(-2j * np.pi * freqs[0] * centres)
    turn = np.exp(-2j * np.pi * df * centres)
    z = np.empty(len(freqs), dtype=complex)
    for j in range(len(freqs)):
        z[j] = v.sum()
        v *= turn
    return np.abs(z) ** 2 / total**2, z


def _peak_near(freqs: np.ndarray, p: np.ndarray, f: float, tol: float = 0.03):
    """(power, frequency) of the strongest sample within ``tol`` of ``f``."""
    win = np.flatnonzero(np.abs(freqs - f) <= tol * f)
    if not len(win):
        return 0.0, f
    j = win[int(np.argmax(p[win]))]
    return float(p[j]), float(freqs[j])


def _midlines_full(r: np.ndarray, phase: float, spacing: float) -> bool:
    """Are the lines halfway between the comb's lines rows too: carrying crop like
    the lines do, and standing out from the ground on either side of them?

    A row is a line of plants with less crop beside it, so a midline that is a row
    carries more than the quarter lines between it and the comb's lines. A closed
    canopy, whose leaves meet between the rows, fills the midlines as well, but
    evenly: its midlines are no peaks, and halving there would put a row on leaves.
    """
    u = (r / spacing - phase) % 1.0  # 0 on a line, 0.5 midway
    on = np.count_nonzero((u < 0.08) | (u > 0.92))
    mid = np.count_nonzero(np.abs(u - 0.5) < 0.08)
    quarter = np.count_nonzero(np.abs(np.abs(u - 0.5) - 0.25) < 0.04)  # as wide
    return mid >= 0.4 * on and mid >= QUARTER_CONTRAST * quarter


def comb_power(uv: np.ndarray, rs: RowSet) -> float:
    """How much of the points ``uv`` the comb of ``rs`` explains: their Hough vote
    at its angle and spacing (1 = every point on a row line), so that combs found
    on different points can be weighed on the same ones."""
    r = uv[:, 0] * np.cos(rs.angle_rad) + uv[:, 1] * np.sin(rs.angle_rad)
    z = np.exp(2j * np.pi * r / rs.spacing).sum()
    return float(abs(z) ** 2) / max(len(r), 1) ** 2


def find_rows(
    uv: np.ndarray,
    spacing_range: tuple[float, float],
    uv_count: np.ndarray | None = None,
    angle: float | None = None,
    place_on_count: bool = False,
) -> RowSet | None:
    """Find evenly spaced parallel rows in crop points ``uv`` (plane coordinates).

    spacing_range bounds the row spacing in cloud units; ``angle`` (of the rows'
    normal), when given, is searched about only. The lines are kept where
    ``uv_count`` (all the crop, when ``uv`` is a part of it) carries crop, and
    placed on ``uv``, or on ``uv_count`` with ``place_on_count``. Returns None when
    the points show no row structure.
    """
    centre = np.median(uv, axis=0)
    uv = uv - centre
    span = 2.2 * np.percentile(np.linalg.norm(uv, axis=1), 99.5)
    s_lo, s_hi = spacing_range
    f_lo, f_hi = 1.0 / s_hi, 1.0 / s_lo
    if angle is None:
        coarse = np.radians(np.arange(0.0, 180.0, 1.0))
        pw = _band_power(uv, coarse, f_lo, f_hi, span)
        a0 = coarse[int(np.argmax(pw[:, 0]))]
    else:
        a0 = angle
    fine = a0 + np.radians(np.arange(-1.5, 1.5001, 0.05))
    pw_f = _band_power(uv, fine, f_lo, f_hi, span)
    angle = float(fine[int(np.argmax(pw_f[:, 0]))])
    r = uv[:, 0] * np.cos(angle) + uv[:, 1] * np.sin(angle)
    width = span / N_BINS
    hist = _histogram(r, -span / 2, width)
    centres = -span / 2 + (np.arange(N_BINS) + 0.5) * width
    hd = hist - hist.mean()
    # pitch: the strongest peak may be a harmonic of the rows' frequency, never a
    # sub-harmonic; take its lowest sub-multiple that is still strong
    f_lo = max(f_lo, MIN_PERIODS / _extent(r))
    freqs = np.linspace(f_lo, f_hi, 600)
    p, _ = _dft_power(centres, hd, hist.sum(), freqs)
    p *= _envelope_weight(freqs, f_lo)
    f0 = freqs[int(np.argmax(p))]
    for k in (4, 3, 2):  # harmonic sieve: f0/k is the rows' frequency only if every
        g = f0 / k  # multiple of it up to f0 is strong too (the plot's outline is not)
        if g < f_lo:
            continue
        peaks = [_peak_near(freqs, p, m * g) for m in range(1, k)]
        if all(v >= 0.45 * p.max() for v, _ in peaks):
            f0 = peaks[0][1]
            break
    local = np.linspace(f0 * 0.97, f0 * 1.03, 301)
    pl, z = _dft_power(centres, hd, hist.sum(), local)
    pl *= _envelope_weight(local, f_lo)
    k = int(np.argmax(pl))
    f0, contrast = float(local[k]), float(pl[k])
    spacing = 1.0 / f0
    phase = -np.angle(z[k]) / (2 * np.pi)  # rows at r = (phase + m) * spacing
    # a comb at a harmonic of the rows: only every k-th of its lines combs
    every, c = harmonics.rows_every(r, phase, spacing, s_hi, ROW_SHARE)
    spacing, phase = spacing * every, (phase + c) / every
    # rows of alternating density (a planter's passes) make a comb at twice the
    # spacing: where the midlines carry crop like the lines, the rows are twice as dense
    while spacing / 2 >= 1.0 / f_hi and _midlines_full(r, phase, spacing):
        spacing /= 2
        phase *= 2
    m = np.arange(np.floor(r.min() / spacing) - 1, np.ceil(r.max() / spacing) + 2)
    lines = (phase + m) * spacing
    # keep lines with real crop along them (judged on all the crop, when the comb
    # was found on a part of it) and refine each one's offset: on the part that
    # combs more clearly (low down, where the stalks stand apart, or the tops), or
    # on all of a crop whose cuts comb alike (a cut over a sloped plane holds few
    # of a low row's seedlings, and weeds beside them place its line)
    r_fit = r
    if uv_count is not None:
        uc = uv_count - centre
        r = uc[:, 0] * np.cos(angle) + uc[:, 1] * np.sin(angle)
    d = r[:, None] - lines[None, :]
    near = np.abs(d) < spacing / 4
    counts = near.sum(axis=0).astype(float)
    # one distance table where the lines are placed on the points they are judged on
    same = uv_count is None or place_on_count
    d_fit = d if same else r_fit[:, None] - lines[None, :]
    if counts.max() <= 0:
        return None
    keep = carries_crop(counts)
    comb = spacing
    offsets, weights = [], []
    for j in np.flatnonzero(keep):
        # the row's own line: the middle of the comb's points close to its densest
        # strip (weeds between the rows outweigh a seedling row's few points, and
        # the middle of them all can lie off the row)
        dj = d_fit[np.abs(d_fit[:, j]) < spacing / 4, j]
        c = _densest_strip(dj, spacing) if len(dj) else 0.0
        dj = dj[np.abs(dj - c) < spacing / 8]
        offsets.append(lines[j] + (float(np.median(dj)) if len(dj) else c))
        weights.append(counts[j] / counts.max())
    offsets = np.array(offsets)
    if len(offsets) >= 2:  # evenly spaced: the common step by least squares
        k_idx = np.round((offsets - offsets[0]) / spacing)
        # every row a multiple of g comb steps from the first: the comb's lines
        # between them carried no crop, and the rows stand g steps apart
        g = int(np.gcd.reduce(np.abs(k_idx).astype(np.int64)))
        if g > 1 and spacing * g <= s_hi:
            spacing *= g
        spacing = common_step(offsets, spacing)
    shift = centre[0] * np.cos(angle) + centre[1] * np.sin(angle)
    return RowSet(
        angle, spacing, np.sort(offsets) + shift, contrast, np.array(weights), comb
    )


# A row's plants stand on its line within their planter's scatter (1-3 cm), where
# weeds between the rows are spread over the inter-row: across a row, the strip of
# a 32nd of the spacing (2.4 cm at 76 cm rows) holding most points is its line
STRIPS_PER_SPACING = 32


def _densest_strip(d: np.ndarray, spacing: float) -> float:
    """The middle of the strip holding most of ``d`` (within a quarter spacing of
    0), each strip counted with its two neighbours' halves."""
    width = spacing / STRIPS_PER_SPACING
    n = STRIPS_PER_SPACING // 2
    counts = np.bincount(
        np.clip(((d + spacing / 4) / width).astype(np.int64), 0, n - 1), minlength=n
    ).astype(float)
    smooth = np.convolve(counts, [0.5, 1.0, 0.5], mode="same")
    return float(-spacing / 4 + (np.argmax(smooth) + 0.5) * width)


def carries_crop(counts: np.ndarray) -> np.ndarray:
    """Which lines (their crop ``counts``) are rows: those carrying ROW_SHARE of
    the typical row's crop or more, the typical row the median of the lines with
    half the fullest one's or more. Weeds along the plot's edge or between the
    rows make weaker lines, which are not rows."""
    typical = float(np.median(counts[counts >= 0.5 * counts.max()]))
    return counts >= ROW_SHARE * typical


def common_step(offsets: np.ndarray, spacing: float) -> float:
    """The rows' common step by least squares, each row a whole number of
    ``spacing`` from the first."""
    k = np.round((offsets - offsets[0]) / spacing)
    return float(np.polyfit(k, offsets, 1)[0]) if np.ptp(k) > 0 else spacing


def slice_combs(uv: np.ndarray, hk: np.ndarray, s_range) -> list:
    """The combs of the crop's N_SLICES height slices that hold AGREE_ROWS rows
    or more, each with its slice's mask."""
    edges = np.percentile(hk, np.linspace(0, 100, N_SLICES + 1))
    combs = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        part = (hk >= lo) & (hk <= hi)
        if part.sum() < 300:
            continue
        rs = find_rows(uv[part], s_range, uv_count=uv)
        if rs is not None and len(rs.offsets) >= AGREE_ROWS:
            combs.append((rs, part))
    return combs


def agreeing_slices(uv: np.ndarray, hk: np.ndarray, s_range, combs=None):
    """The rows that most of the crop's height slices comb alike, or None.

    A tall canopy whose leaves cross the rows combs faintly at every height, each
    slice too faint to count alone. But the rows are the same at every height, and what
    else combs a slice (a clump, the plot's outline at a few lines, leaves that
    arch one way) is not: where MIN_AGREEING of N_SLICES slices comb at one
    angle and spacing, with rows enough to be no outline, the rows are read on
    the agreeing slices together. ``combs``: the slices' combs, where already
    read (``slice_combs``)."""
    if combs is None:
        combs = slice_combs(uv, hk, s_range)
    best, ref = [], None
    for r0, _ in combs:
        group = [
            (rs, part) for rs, part in combs if same_rows(rs, r0.angle_rad, r0.spacing)
        ]
        if len(group) > len(best):
            best, ref = group, r0
    if len(best) < MIN_AGREEING:
        return None
    # angles agree modulo half a turn: each is taken on the side of the first's
    angle = ref.angle_rad + float(
        np.median([_angle_diff(rs.angle_rad, ref.angle_rad) for rs, _ in best])
    )
    spacing = float(np.median([rs.spacing for rs, _ in best]))
    part = np.logical_or.reduce([p for _, p in best])
    rs = find_rows(uv[part], s_range, uv_count=uv, angle=angle)
    if rs is None or not same_rows(rs, angle, spacing):
        return None
    log.info(
        "rows: %d of %d height slices comb at %.4g", len(best), N_SLICES, rs.spacing
    )
    return dataclasses.replace(rs, slices_agreeing=len(best))


# A stalk is a line of points standing upright; a leaf or the soil spreads them
# in a plane. Read from each point's STALK_NEIGHBOURS nearest: few enough to stay
# on a stalk's visible stretch (an SfM cloud shows stalks in patches a few cm
# long), enough to fix a direction through the sensor's noise; a scale-free
# count, since the cloud's units are not known yet
STALK_NEIGHBOURS = 8
STALK_LINEAR = 0.5  # the neighbours' second axis under half their first: a line
# upright within 26 degrees (cos 0.9): a maize stalk leans 15 degrees at most
# before it lodges, and a leaf's blade rises at that slope only near its base
STALK_UPRIGHT = 0.9


def stalk_points(uvh: np.ndarray) -> np.ndarray:
    """Which of the crop points ``uvh`` (plane coordinates and height) lie on an
    upright line of points: a stalk."""
    from scipy.spatial import cKDTree

    if len(uvh) <= STALK_NEIGHBOURS:
        return np.zeros(len(uvh), dtype=bool)
    _, idx = cKDTree(uvh).query(uvh, STALK_NEIGHBOURS)
    nb = uvh[idx]
    nb -= nb.mean(axis=1, keepdims=True)
    w, v = np.linalg.eigh(np.einsum("nki,nkj->nij", nb, nb))
    return (w[:, 1] < STALK_LINEAR * w[:, 2]) & (np.abs(v[:, 2, 2]) > STALK_UPRIGHT)


def _angle_diff(a: float, b: float) -> float:
    """a - b for the rows' normals, which are the same lines half a turn apart."""
    return (a - b + np.pi / 2) % np.pi - np.pi / 2


def same_rows(
    rs,
    angle: float,
    spacing: float,
    deg: float = AGREE_DEG,
    rel: float = AGREE_SPACING,
) -> bool:
    """Whether ``rs`` are the rows at ``angle`` and ``spacing``: within ``deg``
    degrees and a share ``rel`` of the spacing."""
    da = abs(_angle_diff(rs.angle_rad, angle))
    return da <= np.radians(deg) and abs(rs.spacing / spacing - 1) <= rel
