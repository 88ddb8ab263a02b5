"""Which of a comb's lines are rows: all of them, or only every k-th one.

A row of plants is a line of crop with less crop beside it. Narrow rows in a band
kept clear of weeds (a herbicide band, the cultivator's reach) with weeds spread over
the rest of the inter-row make a profile across the rows whose low harmonics the
weeds' band cancels, so that the Hough comb can peak at a harmonic of the rows: its
lines stand every spacing / k, and only every k-th one lies on a row. The others lie
on the weeds, which fill them but do not comb: a weed's points are spread over the
line's whole width. Pure functions over numpy arrays.
"""

from __future__ import annotations

import numpy as np

# the lines between the rows gather their points under this share as closely as
# the rows' lines do: they are no rows (the same plants draw a grid's two sets of
# lines; one a fifth as clear is chance, rows.py's `_rows_not_seeds`)
OTHER_LINES = 0.2
# a class of lines is judged on three lines or more: a comb needs three rows
CLASS_LINES = 3
# a comb peaks at a harmonic of the rows only where the rows are narrow beside its
# spacing: their lines gather their points at over half (a row's points within
# about a fifth of the harmonic's spacing of its line, as a normal spread). Rows
# whose leaves cross the inter-row gather less at their own spacing, and lines
# that gather little differ by chance
ROW_GATHER = 0.5


def rows_every(
    r: np.ndarray, phase: float, spacing: float, s_hi: float, row_share: float
):
    """(k, c) where the comb's lines at r = (phase + m) * spacing are rows only for
    m = c mod k: the other lines carry ``row_share`` of their crop or more (the
    lines' median count) but gather it under OTHER_LINES as closely as those lines
    do (the lines' median); (1, 0) where no such k up to ``s_hi`` / spacing holds.
    ``r``: the crop's offsets across the rows."""
    u = r / spacing - phase  # in lines from line 0
    m = np.round(u).astype(np.int64)
    lo = int(m.min())
    m -= lo
    # how much each line's points gather on it: their phasors' mean along the
    # comb's phase (about 1 for a row's points close about its line; about 0 for
    # weeds spread over the line's width, whatever their clumps)
    along = np.cos(2 * np.pi * u)
    count = np.bincount(m).astype(float)
    gather = np.bincount(m, weights=along) / np.maximum(count, 1.0)
    comb = float(along.mean())
    for k in range(2, int(s_hi / spacing) + 1):
        if len(count) < k * CLASS_LINES:
            break
        med = np.array([np.median(gather[c::k]) for c in range(k)])
        c = int(np.argmax(med))
        rest = np.arange(len(count)) % k != c
        # the lines between carry crop (lines that carry none are told by the
        # rows' own count, rows.find_rows), but do not gather it; the rows'
        # lines gather more than the comb as a whole does (they carry it)
        full = np.median(count[rest]) >= row_share * np.median(count[c::k])
        ok = med[c] >= max(ROW_GATHER, comb)
        if full and ok and np.median(gather[rest]) < OTHER_LINES * med[c]:
            return k, (c + lo) % k
    return 1, 0
