"""Which of a comb's lines are rows (processing/localization/harmonics.py)."""

from __future__ import annotations

import numpy as np

from processing.localization import harmonics, rows

ANGLE = 0.4  # of the rows' normal in the plane


def _rows_in_weeds(seed: int, spacing=1.15, n_rows=8, band=0.15, weeds=220):
    """Seedling rows (points within a centimetre of their lines) with weeds, each a
    clump of points, spread over the inter-row but for a clean band of ``band``
    on either side of each row (a herbicide band, the cultivator's reach). The
    band cancels the profile's low harmonics. Returns the points in the plane,
    the rows' normal at ANGLE."""
    rng = np.random.default_rng(seed)
    k = rng.integers(0, n_rows, n_rows * 500)
    across = k * spacing + rng.normal(0, 0.01, len(k))
    along = rng.uniform(0, 3, len(k))
    wy = []
    while len(wy) < weeds:
        y = rng.uniform(-0.5 * spacing, (n_rows - 0.5) * spacing)
        if np.min(np.abs(np.arange(n_rows) * spacing - y)) >= band:
            wy.append(y)
    wy = np.array(wy)
    wx = rng.uniform(0, 3, weeds)
    pts = rng.integers(40, 80, weeds)
    across = np.concatenate(
        [across, np.repeat(wy, pts) + rng.normal(0, 0.03, pts.sum())]
    )
    along = np.concatenate([along, np.repeat(wx, pts) + rng.normal(0, 0.03, pts.sum())])
    c, s = np.cos(ANGLE), np.sin(ANGLE)
    return np.column_stack([across * c - along * s, across * s + along * c])


def test_rows_in_a_weedy_inter_row_are_not_read_at_a_harmonic():
    for seed in range(3):
        rs = rows.find_rows(_rows_in_weeds(seed), (0.2, 4.0))
        assert abs(rs.spacing - 1.15) < 0.03, (seed, rs.spacing)
        assert len(rs.offsets) == 8


def _across(uv):
    return uv @ np.array([np.cos(ANGLE), np.sin(ANGLE)])


def test_only_the_lines_on_the_rows_of_a_harmonic_comb_are_rows():
    r = _across(_rows_in_weeds(0))
    # the comb at the rows' 5th harmonic, its line 0 on the first row
    assert harmonics.rows_every(r, 0.0, 1.15 / 5, 4.0, rows.ROW_SHARE) == (5, 0)
    # its lines numbered from another one: the rows are those 2 mod 5 then
    assert harmonics.rows_every(r, -2.0, 1.15 / 5, 4.0, rows.ROW_SHARE) == (5, 2)


def test_every_line_of_a_comb_on_the_rows_is_a_row():
    # weeds everywhere between the rows, up to the plants: the comb peaks at the
    # rows' own spacing, and every one of its lines is a row
    r = _across(_rows_in_weeds(1, band=0.0))
    assert harmonics.rows_every(r, 0.0, 1.15, 4.0, rows.ROW_SHARE) == (1, 0)
    assert (
        abs(rows.find_rows(_rows_in_weeds(1, band=0.0), (0.2, 4.0)).spacing - 1.15)
        < 0.03
    )
    # a planter's passes: every other row half as dense is still a row
    rng = np.random.default_rng(5)
    k = rng.integers(0, 12, 12_000)
    keep = (k % 2 == 0) | (rng.random(len(k)) < 0.5)
    r = k[keep] * 0.76 + rng.normal(0, 0.02, keep.sum())
    assert harmonics.rows_every(r, 0.0, 0.76, 3.0, rows.ROW_SHARE) == (1, 0)
    # lines that carry no crop between the rows are not judged here (the rows'
    # count tells them, rows.find_rows)
    r = np.arange(4)[rng.integers(0, 4, 4000)] * 3 * 0.76 + rng.normal(0, 0.02, 4000)
    assert harmonics.rows_every(r, 0.0, 0.76, 3.0, rows.ROW_SHARE) == (1, 0)


def test_seedlings_in_a_weedy_inter_row_give_their_map():
    """7-9 cm seedlings in 8 rows 1.16 m apart, weeds taller than them between
    the rows but none within 15 cm of one (development family seed 121, SfM-like).
    The crop combed clearest at the rows' 5th harmonic (0.232), which set the
    scale five times too small: 230 plants for 86, 26.5 % precision."""
    from tests.processing.test_localization_stages import (
        _family_cloud,
        _locate_with_planter,
        _score,
    )

    spec, sc = _family_cloud(121, "sfm", 2_000_000)
    assert spec.weeds_per_m2 > 5 and spec.height_m[1] < 0.1
    pm = _locate_with_planter(sc, spec)
    assert len(pm.rows) == spec.n_rows
    assert abs(pm.frame.units_per_m / spec.units_per_m - 1) < 0.05
    score = _score(pm, sc, spec)
    assert score.found >= 0.9 and score.precision >= 0.95
