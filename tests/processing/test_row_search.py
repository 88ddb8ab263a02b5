"""The row search's harder readings: rows read from the stalks alone where a tall
closed canopy combs too faintly (the points standing upright in lines, and the
guard against a chance comb), and soil curving up at the plot's edges that lines
up with the rows' comb."""

from __future__ import annotations

import numpy as np

from processing.localization import field_frame as ff
from processing.localization import ground, row_search, rows
from processing.localization.config import LocateConfig
from tests.processing.test_localization_stages import (
    _family_cloud,
    _locate_with_planter,
    _score,
)

SPACING = 0.6


def _canopy(seed: int = 4, rows_at=None):
    """Maize 1.8 m tall every 0.3 m on seven rows 0.6 m apart (or on ``rows_at``'s
    positions, strewn): a 2 cm stalk seen in 15 cm patches on the side the
    cameras saw (a quarter of its round), and a dozen leaves
    each, 0.7 m long and arching every way, so that the leaves cover the
    inter-rows at every height. Returns the crop's points and their stalk mask."""
    rng = np.random.default_rng(seed)
    if rows_at is None:
        rows_at = [(x, y) for y in np.arange(7) * SPACING for x in np.arange(0, 5, 0.3)]
    parts, stalk = [], []
    for x, y in rows_at:
        x += rng.normal(0, 0.02)
        side = rng.uniform(0, 2 * np.pi)
        for z0 in rng.uniform(0.05, 1.65, 4):  # patches of the stalk
            z = z0 + rng.uniform(0, 0.15, 40)
            a = side + rng.uniform(-np.pi / 4, np.pi / 4, len(z))
            parts.append(np.c_[x + 0.01 * np.cos(a), y + 0.01 * np.sin(a), z])
            stalk.append(np.ones(len(z), bool))
        for _ in range(12):
            az, z0 = rng.uniform(0, 2 * np.pi), rng.uniform(0.3, 1.7)
            t = rng.uniform(0, 1, 150)
            w = rng.uniform(-0.04, 0.04, 150)  # the blade's width
            lx = x + t * 0.7 * np.cos(az) - w * np.sin(az)
            ly = y + t * 0.7 * np.sin(az) + w * np.cos(az)
            parts.append(np.c_[lx, ly, z0 + 0.35 * t - 0.5 * t**2])
            stalk.append(np.zeros(len(t), bool))
    return np.vstack(parts), np.concatenate(stalk)


def test_a_stalks_points_stand_upright_in_lines_and_leaves_do_not():
    crop, is_stalk = _canopy()
    up = rows.stalk_points(crop)
    assert up[is_stalk].mean() > 0.5
    assert up[~is_stalk].mean() < 0.1
    # scale-free: the same cloud in other units reads the same
    assert np.array_equal(rows.stalk_points(crop * 37.0), up)


def test_a_closed_canopy_combs_faintly_and_its_stalks_clearly():
    crop, _ = _canopy()
    uv, hk = crop[:, :2], crop[:, 2]
    s_range = row_search.spacing_range(uv, LocateConfig())
    seen = [rows.find_rows(uv, s_range)]
    assert seen[0].hough_contrast < row_search.MIN_COMB  # the leaves' fill
    rs = row_search._stalks_comb(uv, hk, s_range, seen)
    assert rs is not None
    assert abs(rs.spacing / SPACING - 1) < 0.03
    assert len(rs.offsets) == 7
    # what the crop's own points comb is what bears the stalks' comb out: with
    # no faint comb of the crop at that angle and spacing, nothing is read
    assert row_search._stalks_comb(uv, hk, s_range, []) is None


def test_plants_strewn_at_random_give_no_stalk_rows():
    rng = np.random.default_rng(6)
    crop, _ = _canopy(rows_at=rng.uniform(0, 4.2, (119, 2)))
    uv, hk = crop[:, :2], crop[:, 2]
    s_range = row_search.spacing_range(uv, LocateConfig())
    seen = [rows.find_rows(uv, s_range)] + [
        c for c, _ in rows.slice_combs(uv, hk, s_range)
    ]
    assert row_search._stalks_comb(uv, hk, s_range, seen) is None


def test_tall_maize_in_narrow_rows_whose_canopy_hides_them_is_mapped():
    """Development SfM field 63 of the family: maize 1.3-1.9 m with leaves fanned
    every way over 0.58 m rows, a 2 M-point cloud of unknown units with a tenth of
    its stalks seen. Every comb of its crop (all of it, low, tops, slices) came
    under 0.08 and the map was refused ("no crop rows found"); its stalks comb at
    0.18, and the map finds 94.6 % at 88.0 % precision. (96.8 % at 85.7 % before a
    candidate's place across its row was weighed: the two plants lost then were
    found only by peaks on their leaves, 10-15 cm from their stalks and 9-13 cm off
    their rows' lines, within the half-seed gate of 18 cm.)"""
    spec, sc = _family_cloud(63, "sfm", 2_000_000)
    assert spec.height_m[0] > 1.2 and spec.row_spacing_m < 0.6
    pm = _locate_with_planter(sc, spec)
    assert len(pm.rows) == spec.n_rows
    assert abs(pm.frame.units_per_m / spec.units_per_m - 1) < 0.05
    score = _score(pm, sc, spec)
    assert score.found >= 0.93 and score.precision >= 0.85


def test_soil_curving_up_at_the_plots_edges_is_no_row():
    """Five rows of 25 cm plants 0.75 m apart over a soil that rises 7 cm toward
    both edges across the rows, past 1.95 m from the middle: over one plane that
    soil stands above the crop's cut, and one spacing past each outer row it lines
    up with the comb as a row would. It is no row, and the spacing is the rows'."""
    rng = np.random.default_rng(2)
    n = 150_000
    x, y = rng.uniform(0, 6, n), rng.uniform(-2.6, 2.6, n)
    z = 0.07 * np.clip((np.abs(y) - 1.95) / 0.4, 0, 1) + rng.normal(0, 0.006, n)
    parts = [np.c_[x, y, z]]
    for ry in np.arange(-2, 3) * 0.75:
        for px in np.arange(0.1, 6, 0.2):
            k = 200
            parts.append(
                np.c_[
                    px + rng.normal(0, 0.03, k),
                    ry + rng.normal(0, 0.03, k),
                    rng.uniform(0, 0.25, k),
                ]
            )
    xyz = np.vstack(parts)
    cfg = LocateConfig().with_(row_spacing_m=0.75, units="m")
    plane = ground.fit_ground_plane(xyz, 400, np.random.default_rng(0))
    rs, _ = row_search.rows_over(plane, xyz, cfg)
    assert len(rs.offsets) == 5
    assert abs(rs.spacing - 0.75) < 0.01
    assert np.allclose(
        np.sort(np.abs(rs.offsets)), [0, 0.75, 0.75, 1.5, 1.5], atol=0.02
    )


def _seedlings_in_strays(seed: int) -> np.ndarray:
    """Five rows 0.5 m apart of 8 cm seedlings on flat soil, and 1.5 % of the
    points strays 30 cm either side of it, as an SfM cloud scatters them."""
    rng = np.random.default_rng(seed)
    soil = np.c_[rng.uniform(0, 3, (40_000, 2)), rng.normal(0, 0.005, 40_000)]
    base = np.array(
        [(x, y) for y in np.arange(5) * 0.5 + 0.5 for x in np.arange(15) * 0.2 + 0.1]
    )
    per = np.repeat(base, 60, axis=0) + rng.normal(0, 0.008, (len(base) * 60, 2))
    plants = np.c_[per, rng.uniform(0.0, 0.08, len(per))]
    n = int(0.015 * (len(soil) + len(plants)))
    strays = np.c_[rng.uniform(0, 3, (n, 2)), rng.uniform(-0.3, 0.3, n)]
    return np.vstack([soil, plants, strays])


def test_where_the_reaches_cannot_tell_up_the_rows_do():
    """Strays more than REACH_PCT of the points, reaching further than the
    seedlings stand, make the reaches of the two sides a coin toss (a held-out
    SfM field of 8 cm seedlings, 1.2 % strays, was refused at 1.5 M points and
    mapped at 0.75 M). Where the reaches are within UP_CLEAR of each other and
    the side they chose shows no crop in rows, the other side is read."""
    cfg = LocateConfig(
        row_spacing_m=0.5, seed_spacing_m=0.2, stalk_diameter_m=0.01, units="m"
    )
    wrong = 0
    for seed in range(8):
        xyz = _seedlings_in_strays(seed)
        rng = np.random.default_rng(cfg.seed)  # as find_frame samples and fits
        sample = xyz[rng.integers(0, len(xyz), min(len(xyz), cfg.fit_sample))]
        pl = ground.fit_ground_plane(sample, cfg.ransac_iterations, rng)
        if not pl.up_doubtful:
            continue
        wrong += pl.normal[2] < 0
        plane, rs, _, _ = ff.find_frame(
            xyz, cfg, np.random.default_rng(cfg.seed), ff.StageTimer()
        )
        assert plane.normal[2] > 0.99
        assert abs(rs.spacing - 0.5) < 0.01 and len(rs.offsets) == 5
    assert wrong >= 1  # the reaches alone turned some of these upside down


def _seedling_rows_with_weeds(rng, weeds_side_of_row1: int):
    """Four rows 1.2 m apart of 26 seedlings each (20 points within 1 cm of their
    row), and 800 weed points between 5 and 28 cm to one side of row 1."""
    row_y = np.array([0.0, 1.2, 2.4, 3.6])
    pts = []
    for y in row_y:
        x = np.repeat(np.linspace(0.0, 4.0, 26), 20)
        pts.append(np.column_stack([x, y + rng.normal(0, 0.01, x.size)]))
    w = rng.uniform(0.05, 0.28, 800) * weeds_side_of_row1
    pts.append(np.column_stack([rng.uniform(0, 4, w.size), row_y[1] + w]))
    return np.concatenate(pts), row_y


def test_a_rows_line_is_its_plants_strip_not_the_weeds_beside_it():
    """Weeds between the rows outweigh a row of seedlings (800 points beside 520):
    the middle of all the points near the row lay 7 cm off it, toward the weeds
    (development ToF 59: 22 cm, and a whole row of 5 cm seedlings lost). Its
    densest strip is its plants', and the line is placed there."""
    rng = np.random.default_rng(5)
    for side in (-1, 1):
        uv, row_y = _seedling_rows_with_weeds(rng, side)
        rs = rows.find_rows(uv, (1.0, 1.4))
        assert rs is not None and len(rs.offsets) == 4
        n = np.array([np.cos(rs.angle_rad), np.sin(rs.angle_rad)])
        assert abs(abs(n[1]) - 1) < 1e-3
        lines = np.sort(rs.offsets * np.sign(n[1]))
        assert np.all(np.abs(lines - row_y) < 0.015)


def test_a_comb_found_on_one_cut_places_its_rows_on_all_the_cuts():
    """A cut over a sloped plane keeps few of a low row's seedlings: the comb found
    on that cut is placed on all the cuts that comb alike, where the row's plants
    stand."""
    rng = np.random.default_rng(6)
    uv, row_y = _seedling_rows_with_weeds(rng, -1)
    on_row1 = np.abs(uv[:, 1] - row_y[1]) < 0.04
    part = ~on_row1 | (rng.random(len(uv)) < 0.04)  # the cut kept 4 % of row 1
    rs = rows.find_rows(uv[part], (1.0, 1.4), uv_count=uv, place_on_count=True)
    assert rs is not None and len(rs.offsets) == 4
    n = np.array([np.cos(rs.angle_rad), np.sin(rs.angle_rad)])
    lines = np.sort(rs.offsets * np.sign(n[1]))
    assert np.all(np.abs(lines - row_y) < 0.015)
