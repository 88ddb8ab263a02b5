"""Each stage of the voting method on small generated data."""

import numpy as np
import pytest

from processing.evaluate import evaluate, score_map
from processing.localization import field_frame as ff
from processing.localization import ground, row_search, rows, soil, stems, voting

RNG = np.random.default_rng(1)


def test_ransac_plane_finds_tilted_soil_and_points_up():
    """A tilted soil with plants above it (and noise below): normal and sign."""
    n_true = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    e1 = np.cross(n_true, [1, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n_true, e1)
    uv = RNG.uniform(-2, 2, (20_000, 2))
    soil_pts = (
        uv[:, :1] * e1 + uv[:, 1:] * e2 + RNG.normal(0, 0.003, (20_000, 1)) * n_true
    )
    plants = (
        RNG.uniform(-2, 2, (6000, 1)) * e1
        + RNG.uniform(-2, 2, (6000, 1)) * e2
        + RNG.uniform(0.05, 0.8, (6000, 1)) * n_true
    )
    pl = ground.fit_ground_plane(np.vstack([soil_pts, plants]), 300, RNG)
    assert pl.normal @ n_true > 0.999
    assert pl.inlier_fraction > 0.7


def _basis(n):
    e1 = np.cross(n, [1, 0, 0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def test_up_is_where_seedlings_reach_above_ridged_soil():
    """Seedlings a few cm tall over ridges as high: as many soil points lie on
    each side of the plane, but only the seedlings reach past the ridges."""
    rng = np.random.default_rng(5)
    n_true = np.array([0.07, -0.07, 1.0]) / np.linalg.norm([0.07, -0.07, 1.0])
    e1, e2 = _basis(n_true)
    uv = rng.uniform(-1.5, 1.5, (40_000, 2))
    relief = 0.033 * np.cos(2 * np.pi * uv[:, 1] / 0.64) + rng.normal(0, 0.012, 40_000)
    soil_pts = uv[:, :1] * e1 + uv[:, 1:] * e2 + relief[:, None] * n_true
    # 27 seedlings, 8 cm tall, on the ridges' crests
    base = np.c_[rng.uniform(-1.4, 1.4, 27), 0.64 * rng.integers(-2, 3, 27)]
    per = np.repeat(base, 40, axis=0) + rng.normal(0, 0.01, (27 * 40, 2))
    hs = 0.033 + rng.uniform(0.0, 0.085, (27 * 40, 1))
    plants = per[:, :1] * e1 + per[:, 1:] * e2 + hs * n_true
    for seed in range(3):
        pl = ground.fit_ground_plane(
            np.vstack([soil_pts, plants]), 300, np.random.default_rng(seed)
        )
        assert pl.normal @ n_true > 0.99


def test_up_under_a_closed_canopy():
    """Most points in the canopy, a metre up, few on the soil: still up."""
    rng = np.random.default_rng(6)
    n_true = np.array([0.0, 0.05, 1.0]) / np.linalg.norm([0.0, 0.05, 1.0])
    e1, e2 = _basis(n_true)
    uv = rng.uniform(-2, 2, (30_000, 2))
    h = np.where(
        rng.random(30_000) < 0.3,
        rng.normal(0, 0.004, 30_000),
        rng.normal(1.0, 0.08, 30_000),
    )
    pts = uv[:, :1] * e1 + uv[:, 1:] * e2 + h[:, None] * n_true
    pl = ground.fit_ground_plane(pts, 300, np.random.default_rng(0))
    assert pl.normal @ n_true > 0.99
    assert (
        abs(np.median(pts @ pl.normal - pl.d)) > 0.5
    )  # the soil's plane, not the canopy's


def test_soil_surface_follows_ridges_and_fills_gaps():
    x, y = RNG.uniform(0, 3, 60_000), RNG.uniform(0, 3, 60_000)
    z = 0.03 * np.cos(2 * np.pi * y / 0.76) + 0.02 * x
    keep = ~(
        (x > 1.1) & (x < 1.3) & (y > 0.66) & (y < 0.86)
    )  # a patch without soil (under a plant)
    surf = ground.fit_soil_surface(np.column_stack([x, y, z])[keep], 0.05)
    q = np.array([[0.5, 0.76], [2.0, 0.38], [1.2, 0.76]])
    truth = 0.03 * np.cos(2 * np.pi * q[:, 1] / 0.76) + 0.02 * q[:, 0]
    assert np.allclose(surf.height_at(q[:, 0], q[:, 1]), truth, atol=0.01)


def _row_points(angle, spacing, n_rows=5, per_row=4000, width=0.06):
    k = RNG.integers(0, n_rows, n_rows * per_row)
    along = RNG.uniform(-2, 2, len(k))
    across = (k - 2) * spacing + RNG.normal(0, width, len(k))
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([across * c - along * s, across * s + along * c]) + [
        3.0,
        -1.0,
    ]


def test_hough_finds_angle_spacing_and_offsets_in_any_units():
    for scale in (1.0, 23.2):
        uv = _row_points(0.7, 0.762) * scale
        rs = rows.find_rows(uv, (0.1 * scale, 2.0 * scale))
        assert abs(((rs.angle_rad - 0.7 + np.pi / 2) % np.pi) - np.pi / 2) < np.radians(
            0.5
        )
        assert abs(rs.spacing / scale - 0.762) < 0.005
        assert len(rs.offsets) == 5


def test_hough_prefers_the_fundamental_not_a_harmonic():
    """Narrow rows make strong harmonics; the spacing is still the row spacing."""
    uv = _row_points(0.2, 0.75, width=0.01)
    rs = rows.find_rows(uv, (0.1, 2.0))
    assert abs(rs.spacing - 0.75) < 0.005


def _closed_canopy(spacing, fill_share, width):
    """Rows with leaves meeting between them: a share of the crop spread evenly
    across the rows' span, the rest on the rows."""
    uv = _row_points(0.3, spacing, width=width)
    n = int(len(uv) * fill_share / (1 - fill_share))
    c, s = np.cos(0.3), np.sin(0.3)
    across = RNG.uniform(-2.5 * spacing, 2.5 * spacing, n)
    along = RNG.uniform(-2, 2, n)
    fill = np.column_stack([across * c - along * s, across * s + along * c]) + [3, -1]
    return np.vstack([uv, fill])


@pytest.mark.parametrize("fill_share, width", [(0.8, 0.06), (0.6, 0.15)])
def test_a_closed_canopy_keeps_its_row_spacing(fill_share, width):
    """Leaves meeting between the rows fill the midlines as much as the rows'
    edges; the midlines are no rows (before, the comb was halved twice, to a
    quarter of the spacing, 0.195, and the map's scale with it)."""
    uv = _closed_canopy(0.762, fill_share, width)
    rs = rows.find_rows(uv, (0.1, 2.0))
    assert abs(rs.spacing - 0.762) < 0.015
    assert len(rs.offsets) == 5


def test_rows_of_alternating_density_are_still_halved():
    """A planter's passes can leave every other row sparser: the comb is clearest at
    twice the spacing, and its midlines, rows that stand out from the soil beside
    them, make it half that."""
    dense = _row_points(0.3, 1.5, n_rows=4, per_row=4000, width=0.03)
    sparse = _row_points(0.3, 1.5, n_rows=4, per_row=2000, width=0.03)
    c, s = np.cos(0.3), np.sin(0.3)
    sparse = sparse + 0.75 * np.array([c, s])  # halfway between the dense rows
    rs = rows.find_rows(np.vstack([dense, sparse]), (0.4, 2.0))
    assert abs(rs.spacing - 0.75) < 0.01


def test_kmeans_soil_clusters_are_the_big_low_ones():
    rng = np.random.default_rng(1)  # its own draws, whatever ran before
    z = np.concatenate(
        [
            rng.normal(0, 0.005, 80_000),
            rng.uniform(0.05, 0.8, 20_000),
            rng.normal(-0.12, 0.01, 40),
        ]
    )
    hc, labels = soil.cluster_heights(z, 9, rng)
    assert len(labels) == len(z) and labels.max() < 9
    assert hc.soil[0] and not hc.soil[-1]
    # the soil's top is midway to the lowest crop cluster, whose mean k-means puts
    # about 0.12 into crop that starts at 0.05 (so 0.06-0.065, as the draw goes)
    assert 0.005 <= hc.soil_top_m < 0.08


def _stalk(x, y, n=400, h=0.5, lean=(0.0, 0.0)):
    z = RNG.uniform(0.02, h, n)
    th = RNG.uniform(0, 2 * np.pi, n)
    return np.column_stack(
        [x + lean[0] * z + 0.01 * np.cos(th), y + lean[1] * z + 0.01 * np.sin(th), z]
    )


def _leaf(x, y, n=8000):
    s = RNG.uniform(0, 1, n)
    return np.column_stack(
        [x + 0.25 * s, y + RNG.uniform(-0.03, 0.03, n), 0.3 + 0.05 * s]
    )


def test_occupancy_votes_rank_a_stalk_over_a_dense_leaf():
    pts = np.vstack([_stalk(1.0, 1.0), _leaf(1.5, 1.0)])
    for occ, stalk_wins in ((True, True), (False, False)):
        g = voting.cast_votes(pts, 0.005, 0.04, 0.45, occupancy=occ)
        best = voting.candidates(g, 0.04)[0]
        assert (abs(best.x_m - 1.0) < 0.02) == stalk_wins


def test_the_combs_shortcuts_match_their_plain_forms():
    """The comb's DFT by turning phasors and its extent read off the histogram
    give what the matrix of exponentials and the sorted points give."""
    r = np.concatenate([RNG.normal(0, 3, 20_000), RNG.uniform(-5, 8, 20_000)])
    span = 2.2 * np.percentile(np.abs(r), 99.5)
    width = span / rows.N_BINS
    h = rows._histogram(r, -span / 2, width)
    assert abs(rows._binned_extent(r, h, -span / 2, width) - rows._extent(r)) <= width
    centres = -span / 2 + (np.arange(rows.N_BINS) + 0.5) * width
    hd = h - h.mean()
    for freqs in (np.linspace(0.2, 3.0, 600), np.linspace(0.97, 1.03, 301)):
        p, z = rows._dft_power(centres, hd, h.sum(), freqs)
        ref = np.exp(-2j * np.pi * np.outer(freqs, centres)) @ hd
        assert np.allclose(z, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
        assert np.allclose(p, np.abs(ref) ** 2 / h.sum() ** 2)


def test_plant_points_near_gives_every_point_of_the_disc():
    """The grid index returns exactly the points within r, at any radius and
    at the plot's edges and beyond, as a search over all points does."""
    pts = RNG.uniform(0, 4, (50_000, 3)).astype(np.float32)
    pp = stems.PlantPoints(pts, cell_m=0.05)
    for x, y, r in RNG.uniform([-0.5, -0.5, 0.005], [4.5, 4.5, 0.9], (200, 3)):
        got = pp.near(x, y, r)
        want = pts[(pts[:, 0] - x) ** 2 + (pts[:, 1] - y) ** 2 <= r * r]
        assert len(got) == len(want)
        assert set(map(tuple, got)) == set(map(tuple, want))
    assert len(stems.PlantPoints(pts[:0]).near(1.0, 1.0, 0.5)) == 0


def test_extraction_row_check_and_suppression():
    c = [
        voting.Candidate(1.0, 1.0, 10),
        voting.Candidate(1.05, 1.0, 9),
        voting.Candidate(1.3, 1.0, 8),
        voting.Candidate(1.6, 1.2, 7),
    ]
    kept, supp = voting.extract(c, np.array([1.0]), 0.05, 0.09)
    assert [(k.x_m, k.y_m) for k in kept] == [(1.0, 1.0), (1.3, 1.0)]
    assert supp[0] == [c[1]]


@pytest.mark.parametrize("sigma", [0.005, 0.01, 0.02])
def test_the_planters_scatter_is_read_through_peaks_strewn_across_the_band(sigma):
    from processing.localization.validate import lateral_sigma

    rng = np.random.default_rng(11)
    seeds = np.abs(rng.normal(0, sigma, 400))
    seeds = seeds[seeds <= 0.05]
    strewn = rng.uniform(0, 0.05, 200)
    assert lateral_sigma(seeds, 0.05) == pytest.approx(sigma, rel=0.15)
    mixed = lateral_sigma(np.r_[seeds, strewn], 0.05)
    assert mixed == pytest.approx(sigma, rel=0.25)
    # a robust spread of both reads the strewn peaks' spread into the seeds'
    assert 1.4826 * np.median(np.r_[seeds, strewn]) > 1.2 * mixed


def test_a_base_off_its_rows_own_line_is_weighed_against():
    """Rows sown a little off parallel (each planter's pass follows its own
    line) with seeds 1 cm off it, and beside each plant a drooped leaf's tip
    nearly as strong, up to 14 cm across the row. Against the rows' evenly
    spaced lines and the strong peaks' robust spread, tips and plants together,
    few tips are off the row; against each row's own line and the planter's
    scatter (the tips read apart), every tip over 10 cm off is weighed against
    and no plant is."""
    from processing.localization import validate

    rng = np.random.default_rng(5)
    row_y = np.arange(4) * 0.9
    drift = np.array([0.012, -0.01, 0.014, -0.012])  # m across per m along
    stems_, is_plant = [], []
    for r in range(4):
        for x in np.arange(-2.4, 2.41, 0.3):
            line = row_y[r] + drift[r] * x
            for y, plant in (
                (line + rng.normal(0, 0.01), True),
                (line + rng.choice([-1, 1]) * rng.uniform(0, 0.14), False),
            ):
                stems_.append(
                    stems.Stem(
                        float(x + (0 if plant else 0.1)),
                        float(y),
                        (0.0, 0.0),
                        0.5,
                        40,
                        60,
                        0.9,
                    )
                )
                is_plant.append(plant)
    is_plant = np.array(is_plant)
    votes = np.where(is_plant, 10.0, 8.0) + rng.uniform(0, 1, len(is_plant))
    xy = np.array([[s.x_m, s.y_m] for s in stems_])
    row = np.round(xy[:, 1] / 0.9).astype(int).clip(0, 3)
    own_off = np.abs(xy[:, 1] - (row_y[row] + drift[row] * xy[:, 0]))
    ok, reasons, failed = validate.validate_stems(
        stems_, votes, row_y, 0.3, 0.05, ("off_own_line",)
    )
    assert ok[is_plant].all() and not failed[is_plant].any()
    far = ~is_plant & (own_off > 0.1)
    assert far.sum() >= 15 and (failed[far] > 0).all()
    assert reasons["off_row"] <= 0.2 * far.sum()  # the evenly spaced lines' check


def test_stem_base_from_a_leaning_stalk():
    """The base is where the axis meets the soil, not where the votes peak."""
    pts = _stalk(2.0, 1.0, n=800, h=0.6, lean=(0.15, 0.05))
    pp = stems.PlantPoints(pts)
    s = stems.measure_stem(pp, 2.03, 1.01, 0.03, 0.35, (0.02, 0.1), True, 0.04, 0.08)
    assert np.hypot(s.x_m - 2.0, s.y_m - 1.0) < 0.006
    assert abs(s.height_m - 0.6) < 0.02 or s.height_m <= 0.6


def test_a_stalk_leaning_far_in_close_seeds_keeps_its_base():
    """Seeds 10 cm apart, a stalk leaning 14 degrees seen from 15 to 45 cm (an SfM
    cloud loses it near the soil): its votes peak 7.5 cm from its base, past the
    2.4 cm within which a fitted base was trusted, and the peak itself stood as the
    base (development SfM 67: stems 1.9 cm off, 77 % found). The axis passes
    through the peak, so the base stands; a neighbour 10 cm along the row, seen
    upright, is not taken for it."""
    lean = (0.21, 0.14)  # 14 degrees
    pts = _stalk(2.0, 1.0, n=600, h=0.45, lean=lean)
    pts = pts[pts[:, 2] > 0.15]
    neighbour = _stalk(2.1, 1.0, n=300, h=0.45)
    pp = stems.PlantPoints(np.vstack([pts, neighbour]))
    peak = (2.0 + 0.3 * lean[0], 1.0 + 0.3 * lean[1])
    s = stems.measure_stem(pp, *peak, 0.02, 0.45, (0.02, 0.1), True, 0.04, 0.04)
    # the axis is fitted in an upright cylinder about the peak, which the stalk's
    # ends leave: the lean is read a little short, the base 1.5 cm off, not 7.6
    assert np.hypot(s.x_m - 2.0, s.y_m - 1.0) < 0.02
    assert s.lean_xy[0] > 0.5 * lean[0] and s.lean_xy[1] > 0.5 * lean[1]


def test_seedlings_whose_leaves_rise_along_the_row_keep_their_bases():
    """12-18 cm seedlings, leaves rising steeply along the row, their stalks a few
    points each (development family seed 39, SfM-like): a line fitted through a
    seedling's points follows a leaf and leans 15-30 degrees, more than a standing
    stalk does. Such a base far from its votes' peak is not trusted (with every
    axis that passes through its peak trusted, stems 2.4 cm off, 82 % found)."""
    spec, sc = _family_cloud(39, "sfm", 600_000)
    assert spec.height_m[1] < 0.2 and spec.leaf_azimuth == "along"
    score = _score(_locate_with_planter(sc, spec), sc, spec)
    assert score.stem_error_mean_cm < 1.5 and score.found >= 0.85


def test_a_sparse_tall_stalk_is_followed_to_its_top():
    """A 1.8 m stalk seen as a few points a decimetre (a sparse cloud of tall
    maize), with gaps of 25 cm where leaves hide it and a whorl at its top: the
    track crosses the gaps (a fixed 12 cm allowance stopped it at the first, half a
    metre up) and ends at the whorl, not on a neighbour's leaf 40 cm higher."""
    rng = np.random.default_rng(4)
    z = rng.uniform(0.02, 1.8, 60)
    z = z[~(((z > 0.45) & (z < 0.7)) | ((z > 1.1) & (z < 1.35)))]
    th = rng.uniform(0, 2 * np.pi, len(z))
    stalk = np.c_[1.0 + 0.01 * np.cos(th), 1.0 + 0.01 * np.sin(th), z]
    whorl = np.c_[1.0 + rng.normal(0, 0.02, (30, 2)), rng.uniform(1.7, 1.8, 30)]
    neighbour = np.c_[
        1.3 + rng.uniform(-0.3, 0.0, 40),
        1.0 + rng.normal(0, 0.01, 40),
        np.full(40, 2.2),
    ]
    pp = stems.PlantPoints(np.vstack([stalk, whorl, neighbour]))
    s = stems.measure_stem(pp, 1.0, 1.0, 0.03, 0.45, (0.02, 0.1), True, 0.04, 0.08, 1.9)
    assert 1.65 < s.height_m <= 1.81


def test_supported_top_ignores_a_floating_outlier():
    z = np.concatenate([RNG.uniform(0, 0.5, 500), [1.4]])
    assert abs(stems.supported_top(z) - 0.5) < 0.01


def test_evaluate_counts_a_double_once_and_matches_one_to_one():
    truth = np.array([[0.0, 0], [0.04, 0], [0.5, 0], [1.0, 0]])
    ids, dbl = np.arange(4), np.array([-1, 0, -1, -1])
    det = np.array([[0.01, 0], [0.03, 0.0], [0.52, 0.01], [3.0, 0]])
    sc = evaluate(det, None, truth, None, ids, dbl, gate=0.09)
    assert sc.expected == 3 and sc.matched == 2 and sc.detections == 4
    assert sc.found == round(2 / 3, 4) and sc.precision == 0.5
    assert abs(sc.stem_error_mean_cm - (1 + np.hypot(2, 1)) / 2) < 1e-2


def _locate_with_planter(sc, spec):
    """The voting method on a sampled cloud, with the planter's values as a user
    gives them (the plot's spacings, 1.3 x the upper stalk diameter)."""
    from processing.cloud import PointCloud
    from processing.localization.config import PRESETS as METHOD
    from processing.localization.voting_method import locate

    cfg = METHOD["maize"].with_(
        row_spacing_m=spec.row_spacing_m,
        seed_spacing_m=spec.seed_spacing_m,
        stalk_diameter_m=round(spec.stalk_diameter_m[1] * 1.3, 4),
    )
    return locate(PointCloud(sc.xyz, sc.rgb), cfg)


def _score(pm, sc, spec):
    gate = 0.5 * spec.seed_spacing_m * spec.units_per_m  # half the seed spacing
    return score_map(pm.plants, sc.truth, gate, spec.units_per_m)


def _family_cloud(seed: int, sensing: str | None, points: int, **changes):
    """A development field of the family (its spec with ``changes``), and its
    sampled cloud."""
    from sitl.field import make_field
    from sitl.field_cloud import sample_cloud
    from sitl.field_family import family_spec

    spec = family_spec(seed, sensing, points).with_(**changes)
    return spec, sample_cloud(make_field(spec))


def _assert_rows_scale_and_map(pm, sc, spec, floor: float) -> None:
    """Every row, the scale within 5 % (each leaning top blurs the comb a
    little), and found and precision over ``floor``."""
    assert len(pm.rows) == spec.n_rows
    assert abs(pm.frame.units_per_m / spec.units_per_m - 1) < 0.05
    score = _score(pm, sc, spec)
    assert score.found >= floor and score.precision >= floor


def test_three_rows_of_seedlings_keep_their_spacing():
    """Three rows of 7 cm seedlings on tillage ridges, dimensionless: the comb is
    clearest at half the row spacing, its lines between the rows carry no crop, so
    the rows stand two comb steps apart and the scale follows the rows (it was
    half before)."""
    spec, sc = _family_cloud(0, "sfm", 600_000)
    assert spec.n_rows == 3 and spec.height_m[1] < 0.1
    pm = _locate_with_planter(sc, spec)
    assert len(pm.rows) == 3
    # the scale from the tops' comb: each leaning top blurs it a little
    assert abs(pm.frame.units_per_m / spec.units_per_m - 1) < 0.05
    assert np.isfinite(pm.measured_row_spacing)


def test_a_closed_v10_canopy_of_unknown_units_gives_its_map():
    """Maize at V10 (1.0 m, to 1.6 m) in 76 cm rows, leaves meeting between the
    rows, a 250 k-point cloud of unknown units: neither all the crop's points nor
    its lower half show the rows (the comb of all is at twice the spacing, 0.06
    clear); the plants' tops do. The map was refused before ("no crop rows")."""
    from sitl.field import PRESETS, make_field
    from sitl.field_cloud import sample_cloud
    from sitl.season import grow, season_spec

    spec = PRESETS["cloud1"].with_(seed=16, n_points=250_000)
    fld = grow(make_field(season_spec(spec)), 50)
    sc = sample_cloud(fld)
    pm = _locate_with_planter(sc, spec)
    _assert_rows_scale_and_map(pm, sc, spec, 0.9)  # the scale from the tops' comb


def test_a_grid_of_plants_takes_its_rows_not_its_seed_lines():
    """Seeds 0.71 m apart in rows 0.91 m apart (development family seed 40, ToF-like,
    units unknown): the plants make a grid, and its lines along the seeds combed
    clearer than the rows (the map came out turned by 90°, 88 % found). The planter's
    ratio of seed to row spacing tells them apart."""
    import math

    spec, sc = _family_cloud(40, None, 1_000_000)
    assert 0.7 < spec.seed_spacing_m / spec.row_spacing_m < 0.9
    pm = _locate_with_planter(sc, spec)
    d = sc.plot_to_cloud[:3, :3] @ np.array([1.0, 0.0, 0.0])  # the rows' direction
    true_deg = math.degrees(math.atan2(d[1], d[0]))
    assert abs((pm.row_angle_input_deg - true_deg + 90) % 180 - 90) < 2.0
    assert len(pm.rows) == spec.n_rows
    score = _score(pm, sc, spec)
    assert score.found >= 0.95 and score.precision >= 0.95


def test_a_chance_comb_across_the_rows_is_not_taken_for_them():
    """Seeds 0.37 m apart in rows 0.67 m apart (development family seed 54, ToF-like,
    units unknown). The rows comb clearly (contrast 0.48); across them one row's
    plants comb at 1.37 m by chance (0.07), and the grid rule took that for the
    rows: the map came out at half scale, 34 % found. A grid's two combs are drawn
    by the same plants and are alike."""
    spec, sc = _family_cloud(54, "tof", 2_000_000)
    assert 0.5 < spec.seed_spacing_m / spec.row_spacing_m < 0.6
    pm = _locate_with_planter(sc, spec)
    _assert_rows_scale_and_map(pm, sc, spec, 0.8)


def test_seedlings_within_the_soils_relief_stand_over_the_local_soil():
    """5 cm seedlings on 3.5 cm tillage ridges: over one plane the soil's own relief
    reaches as high as the plants, and a cut over the plane keeps either the ridges'
    crests or nothing. Over the floor of the soil's local relief the seedlings stand
    clear and the soil stays under the cut."""
    rng = np.random.default_rng(3)
    spacing, n_soil = 1.34, 120_000
    xy = rng.uniform(0, 9.0, (n_soil, 2))
    ridge = 0.035 * np.cos(2 * np.pi * xy[:, 1] / spacing)
    soil_z = ridge + rng.normal(0, 0.005, n_soil)
    # 6 rows of seedlings on the crests, 0.16 m apart, each a 5 cm cone of points
    px, py = np.meshgrid(np.arange(0.2, 8.8, 0.16), spacing * np.arange(1, 7))
    base = np.column_stack([px.ravel(), py.ravel()])
    k = rng.integers(0, len(base), 30_000)
    hz = rng.uniform(0, 0.05, len(k))
    plant_xy = base[k] + rng.normal(0, 1, (len(k), 2)) * (0.05 - hz)[:, None] * 0.5
    plant_z = 0.035 + hz
    uv = np.vstack([xy, plant_xy])
    h = np.concatenate([soil_z, plant_z])
    is_plant = np.arange(len(h)) >= n_soil
    keep = row_search._over_local_soil(uv, h, (9.0 / 40, 9.0 / 2.2))
    upper = np.zeros(len(h), bool)
    upper[n_soil:] = hz > 0.025  # a seedling's upper half
    assert keep[upper].mean() > 0.7
    assert keep[~is_plant].mean() < 0.02
    # over the fitted plane, the crop cuts (a share of the plot's size, or
    # CROP_SIGMAS of the soil's spread, the ridges within it) stand over them
    plane = ground.fit_ground_plane(
        np.column_stack([uv, h]), 400, np.random.default_rng(0)
    )
    cut = min(3 * plane.threshold, row_search.CROP_SIGMAS * plane.soil_sigma)
    over = plane.heights(np.column_stack([uv, h])) > cut
    assert over[is_plant].mean() < 0.2


def test_seedlings_on_ridges_and_a_slope_give_their_rows():
    """4-6 cm seedlings on 3.5 cm tillage ridges and a 3.6 degree slope (development
    family seed 58, SfM-like, metres, units unknown). The crop cut over the fitted
    plane (four of its soil spreads, the ridges within them: 10 cm) stood over the
    plants; the 1 % of points over it (strays, blobs) combed at a third of the row
    spacing, and the map came out at a third of the scale (20 % found). Over the
    soil's local relief the seedlings comb at the rows' spacing."""
    spec, sc = _family_cloud(58, "sfm", 2_000_000)
    assert spec.height_m[1] < 2 * spec.ridge_amplitude_m
    pm = _locate_with_planter(sc, spec)
    _assert_rows_scale_and_map(pm, sc, spec, 0.9)


def test_short_plants_with_stalks_lost_low_are_weighed_by_the_row_prior():
    """17-24 cm plants 0.26 m apart in the row, an SfM-like cloud that loses stalks
    low down (development family seed 62). A plant whose stalk does not stand
    continuously from the soil was rejected as a leaf (81.5 % found); no leaf of
    plants this short reaches the next seed's place, so there such a peak is weighed
    by the row prior with the rest of its evidence. Tall plants keep the rule."""
    from types import SimpleNamespace

    from processing.localization import voting_method as vm
    from processing.localization.config import PRESETS as METHOD

    spec, sc = _family_cloud(62, "sfm", 2_000_000)
    assert spec.height_m[1] * vm.LEAF_REACH < spec.seed_spacing_m
    pm = _locate_with_planter(sc, spec)
    score = _score(pm, sc, spec)
    assert score.found >= 0.9 and score.precision >= 0.95
    cfg = METHOD["maize"].with_(seed_spacing_m=0.26)
    assert "broken" in vm._soft_rules(SimpleNamespace(canopy_m=0.24), cfg)
    assert "broken" not in vm._soft_rules(SimpleNamespace(canopy_m=1.2), cfg)
    # without the row prior only the base off its row's own line stays soft
    # (nothing weighs it, and a lean carries a plant off its line)
    no_prior = cfg.with_(row_prior=False)
    assert vm._soft_rules(SimpleNamespace(canopy_m=0.24), no_prior) == ("off_own_line",)


def test_the_soils_spread_is_read_from_below_it():
    """Soil with 4 mm of noise on a 7 m plot, seedlings above: the plane's soil
    spread is the noise's (the RANSAC threshold, 0.4 % of the plot, is 2.8 cm)."""
    rng = np.random.default_rng(3)
    uv = rng.uniform(-3.5, 3.5, (40_000, 2))
    soil_pts = np.c_[uv, rng.normal(0, 0.004, 40_000)]
    plants = np.c_[rng.uniform(-3.5, 3.5, (4000, 2)), rng.uniform(0, 0.07, 4000)]
    pl = ground.fit_ground_plane(np.vstack([soil_pts, plants]), 300, rng)
    assert pl.threshold > 0.02
    assert 0.0034 < pl.soil_sigma < 0.0046


def test_seedlings_shorter_than_the_plots_cut_keep_their_rows():
    """7 cm seedlings in five rows 1.32 m apart (development family seed 13,
    SfM-like, units unknown): three RANSAC thresholds, 8.5 cm on this 7 m plot,
    left only blobs and outliers over the soil, whose comb put rows a quarter
    spacing apart (9.5 % found). Cut at four of the soil's own spreads, the
    seedlings give the rows."""
    spec, sc = _family_cloud(13, "sfm", 600_000)
    assert spec.height_m[1] < 0.1 and spec.n_rows == 5
    _assert_rows_scale_and_map(_locate_with_planter(sc, spec), sc, spec, 0.95)


def test_a_base_without_soil_is_read_on_the_rows():
    """Tall maize with its soil cut away, on a slope: stalks stand on three rows,
    leaves fill the space between them from 0.8 m up, one plant is missing. The
    base runs through the stalks' lowest points along each row and straight
    between rows; cells between the rows hold leaves only and do not lift it."""
    rng = np.random.default_rng(4)

    def base(x, y):
        return 0.08 * x + 0.05 * y

    rows_y = np.array([0.5, 1.5, 2.5])
    pts = []
    for ry in rows_y:
        for x in np.arange(0.1, 4.0, 0.25):
            if ry == 1.5 and abs(x - 2.1) < 0.01:
                continue  # a missing plant: its neighbours' leaves only
            z = rng.uniform(0.0, 2.0, 600)
            xy = np.c_[x + rng.normal(0, 0.008, 600), ry + rng.normal(0, 0.008, 600)]
            pts.append(np.c_[xy, base(xy[:, 0], xy[:, 1]) + z])
    leaves = np.c_[rng.uniform(0, 4, 60_000), rng.uniform(0.3, 2.7, 60_000)]
    pts.append(
        np.c_[leaves, base(leaves[:, 0], leaves[:, 1]) + rng.uniform(0.8, 2.0, 60_000)]
    )
    xyz = np.vstack(pts)
    gx, gy = np.meshgrid(np.linspace(0.3, 3.7, 12), np.linspace(0.5, 2.5, 9))
    truth = base(gx.ravel(), gy.ravel())
    surf = ground.fit_row_base(xyz, rows_y, 1.0, 0.5)
    # each cell's lowest supported point is its stalks' bottom (its 2nd
    # percentile, counted with the leaves over it, stood 10 cm up them); the
    # slope and the missing plant are followed
    assert np.abs(surf.height_at(gx.ravel(), gy.ravel()) - truth).max() < 0.03
    # too few points on every row: no base from them
    assert ground.fit_row_base(xyz[:3], rows_y, 1.0, 0.5) is None
    # the cell-grid base is lifted between the rows by the leaves
    grid = ground.fit_base_surface(xyz, 0.5)
    assert np.abs(grid.height_at(gx.ravel(), gy.ravel()) - truth).max() > 0.3


def test_seedlings_on_a_slope_with_their_soil_cut_give_their_map():
    """5 cm seedlings in eight rows on a 5.4 degree slope, the soil cut 8 mm over
    the ground (development family seed 19, TLS-like), read without soil. Along
    the fitted plane's axis (the slope's) its rows did not comb and the map was
    refused; along the levelled sensor's +z they do. The base through each
    cell's lowest points, smoothed across the empty cells between the rows,
    stood off the slope (65 % found); read on the rows and drawn straight
    between them it holds."""
    spec, sc = _family_cloud(19, "tls", 600_000)
    assert spec.soil_cut_m and spec.height_m[1] < 0.06 and spec.slope_deg > 5
    pm = _locate_with_planter(sc, spec)
    assert pm.stats["height_base"] == "stalk bases"
    score = _score(pm, sc, spec)
    assert score.found >= 0.95 and score.precision >= 0.95


def test_a_tall_canopys_height_slices_agree_on_its_rows():
    """1.9-2.6 m maize in rows 0.49 m apart (development family seed 14, ToF-like,
    every plant's first leaf on the same side, as the family drew it when this was
    found): the leaves cross the rows at every height and no comb is clear (all the
    crop 0.03, each fifth of its heights 0.05-0.06). Three of the five slices comb
    at one angle and spacing, so the rows are read on them (it was refused: no crop
    rows). With its first leaves on either side the crop combs at 0.09 itself."""
    spec, sc = _family_cloud(14, "tof", 600_000, first_leaf_side="one")
    assert spec.height_m[0] > 1.8 and spec.row_spacing_m < 0.5
    pm = _locate_with_planter(sc, spec)
    assert pm.stats["hough_slices_agreeing"] >= 3
    assert pm.stats["hough_contrast"] < row_search.MIN_COMB
    assert len(pm.rows) == spec.n_rows
    assert abs(pm.frame.units_per_m / spec.units_per_m - 1) < 0.05
    assert _score(pm, sc, spec).precision >= 0.9


def test_seedlings_with_their_soil_cut_away_are_read_without_soil():
    """7-10 cm seedlings in 4 rows 1.45 m apart, the soil cut away 2.9 cm up
    (development family seed 69, TLS-like). Read over a soil (a plane through the
    plants' own lower parts) only their tips stand above the crop cut and no rows
    show; the whole cloud combs at 0.98, so it is read without soil: a map, its
    heights over the stalks' bases (it was refused: no crop rows). Its rows stand
    10 cm apart in height across the field; combed only over a cut 7 cm above the
    base plane, the lowest row's seedlings fell under it, and that row was lost
    (71 % found). Without soil every point over the plane is combed too."""
    spec, sc = _family_cloud(69, "tls", 2_000_000)
    assert spec.soil_cut_m is not None and spec.height_m[1] < 0.12
    pm = _locate_with_planter(sc, spec)
    assert pm.stats["height_base"] != "soil"
    assert len(pm.rows) == spec.n_rows
    assert abs(pm.frame.units_per_m / spec.units_per_m - 1) < 0.05
    score = _score(pm, sc, spec)
    assert score.found >= 0.95 and score.precision >= 0.95
    assert score.height_mae_cm < 3.0


def test_a_hidden_canopy_over_its_soil_is_not_read_without_soil():
    """2.3 m maize over a soil, rows hidden under crossing leaves (development family
    seed 21, SfM-like): no rows over the soil. Read without soil, every point (the
    soil too) combs at only 0.27, and that reading gave a wrong map (4 % found at a
    wrong scale): it stays refused."""
    from processing.errors import LocateError

    spec, sc = _family_cloud(21, "sfm", 2_000_000)
    assert spec.soil_cut_m is None and spec.height_m[0] > 1.5
    with pytest.raises(LocateError, match="no crop rows found"):
        _locate_with_planter(sc, spec)


def test_plants_strewn_at_random_have_no_agreeing_slices():
    """Tall plants with leaves, strewn at random: the same plants stand in every
    slice, yet their chance combs differ in angle or spacing from slice to slice,
    or have too few lines; no rows are read from their agreement."""
    from processing.localization.config import LocateConfig

    rng = np.random.default_rng(5)
    parts = []
    for x, y in rng.uniform(0, 4, (150, 2)):
        z = rng.uniform(0, 1.5, 300)
        a = rng.uniform(0, 2 * np.pi, 300)
        parts.append(np.c_[x + 0.008 * np.cos(a), y + 0.008 * np.sin(a), z])
        for _ in range(6):
            az, z0, length = rng.uniform(0, 2 * np.pi), rng.uniform(0.45, 1.5), 0.5
            t = rng.uniform(0, 1, 150)
            lift = z0 + 0.3 * length * t - 0.6 * length * t**2
            parts.append(
                np.c_[x + t * length * np.cos(az), y + t * length * np.sin(az), lift]
            )
    crop = np.vstack(parts)
    uv, hk = crop[:, :2], crop[:, 2]
    s_range = row_search.spacing_range(uv, LocateConfig())
    assert rows.agreeing_slices(uv, hk, s_range) is None


def test_a_cells_low_is_its_stalks_bottom_under_many_leaves():
    """A row cell of a cloud without soil: a stalk from 2.5 cm up to 0.7 m, ten
    times as many leaf points over 0.3 m, two stray points far below. The cell's
    low is the stalk's bottom (its 2nd percentile stood 10 cm up the stalk);
    a cell too sparse for a 2 cm window widens it."""
    rng = np.random.default_rng(8)
    stalk = rng.uniform(0.025, 0.7, 300)
    leaves = rng.uniform(0.3, 0.7, 3000)
    z = np.concatenate([stalk, leaves, [-0.25, -0.4]])
    cell = np.zeros(len(z), np.int64)
    pick = ground._supported_lows(z, cell)
    assert len(pick) == 1 and 0.02 < z[pick[0]] < 0.035
    assert np.percentile(z, 2) > 0.08
    sparse = np.concatenate([rng.uniform(0.03, 1.8, 40), [-0.3]])
    both = np.concatenate([z, sparse])
    cells = np.r_[cell, np.ones(len(sparse), np.int64)]
    pick = ground._supported_lows(both, cells)
    assert len(pick) == 2 and 0.02 < both[pick[1]] < 0.15


def test_weeds_between_rows_without_soil_do_not_make_a_base():
    """Stalks on three rows with their soil cut away, and weeds 4-16 cm tall
    between the rows: half the low points stand between the rows, as a soil's
    would, but a base through them spreads a decimetre, which no tilled soil does;
    the base is the rows' (it was the cells', 20 cm high under 1.5 m maize, in
    development TLS 23)."""
    from processing.localization import soil as soil_mod
    from processing.localization.config import LocateConfig

    rng = np.random.default_rng(6)
    rows_y = np.array([0.6, 1.8, 3.0])
    pts = []
    for ry in rows_y:
        for x in np.arange(0.1, 4.0, 0.2):
            z = rng.uniform(0.02, 1.5, 300)
            pts.append(
                np.c_[x + rng.normal(0, 0.008, 300), ry + rng.normal(0, 0.008, 300), z]
            )
    leaves = np.c_[rng.uniform(0, 4, 20_000), rng.uniform(0.3, 3.3, 20_000)]
    pts.append(np.c_[leaves, rng.uniform(0.5, 1.5, 20_000)])
    for _ in range(15):  # weeds between the rows, many cells without any
        cx, cy = rng.uniform(0, 4), rng.choice(rows_y[:-1]) + rng.uniform(0.3, 0.9)
        h = rng.uniform(0.04, 0.16)
        r = 0.8 * h * np.sqrt(rng.random(200))
        th = rng.uniform(0, 2 * np.pi, 200)
        pts.append(
            np.c_[cx + r * np.cos(th), cy + r * np.sin(th), rng.uniform(0.02, h, 200)]
        )
    al = np.vstack(pts)
    cfg = LocateConfig(row_spacing_m=1.2, seed_spacing_m=0.2, soil="absent")
    clusters, _ = soil_mod.cluster_heights(
        al[:, 2], cfg.height_clusters, np.random.default_rng(0)
    )
    sl = ff.base_without_soil(al.copy(), cfg, clusters, rows_y)
    gx, gy = np.meshgrid(np.linspace(0.3, 3.7, 8), rows_y)
    assert np.abs(sl.surface.height_at(gx.ravel(), gy.ravel())).max() < 0.05
    assert ground.fit_base_surface(al, 0.6).sigma_m > ff.LOW_M


def test_a_weak_plant_at_a_short_planters_gap_is_no_leaf():
    """Plants 18 cm apart in a row, one with 40 % of its strong neighbour's votes
    at 0.8 of the spacing from it (a planter's gap that short comes one time in
    six): no rule rejects it, the row prior weighs its gap. A weak peak at half
    the spacing of a strong plant is a leaf of it."""
    from processing.localization import validate
    from processing.localization.stems import Stem

    xs = [0.0, 0.18, 0.36, 0.504, 0.72, 0.90, 1.08, 0.99]
    votes = np.array([100, 95, 105, 40, 98, 102, 97, 30], float)
    st = [Stem(x, 0.0, (0.0, 0.0), 0.5, 40, 10, 1.0) for x in xs]
    ok, reasons, failed = validate.validate_stems(
        st, votes, np.array([0.0]), 0.18, 0.05, soft=("leaf_of_neighbour",)
    )
    assert ok.all()
    assert failed[3] == 0  # 0.8 spacing from the plant at 0.36
    assert failed[7] == 1  # half a spacing from the plants at 0.90 and 1.08


def test_a_stalk_seen_in_patches_is_judged_against_the_fields_leaves():
    """Plants 0.5 m apart in a row, strong ones standing continuously (0.9), weaker
    ones whose stalk a ToF-like cloud shows in patches (0.35 of its levels). Where
    the field's leaf peaks between them show no stalk at all, a patchy stalk is
    more than any leaf shows and is kept; where they show half their levels (an
    SfM cloud's blobs and leaves drawn to the soil), it is no better than a leaf
    and is rejected as broken."""
    from processing.localization import validate
    from processing.localization.stems import Stem

    def judge(leaf_cont: float):
        stems, votes = [], []
        for i in range(20):  # the plants: every third a patchy stalk
            patchy = i % 3 == 0
            stems.append(
                Stem(0.5 * i, 0.0, (0.0, 0.0), 1.5, 40, 20, 0.35 if patchy else 0.9)
            )
            votes.append(45.0 if patchy else 100.0)
        for i in range(12):  # leaf peaks a quarter spacing beside the plants
            stems.append(Stem(0.5 * i + 0.25, 0.0, (0.0, 0.0), 1.2, 5, 3, leaf_cont))
            votes.append(10.0)
        ok, reasons, _ = validate.validate_stems(
            stems, np.array(votes), np.array([0.0]), 0.5, 0.05
        )
        return ok[:20:3], ok[20:]

    patchy, leaves = judge(leaf_cont=0.0)
    assert patchy.all() and not leaves.any()
    patchy, leaves = judge(leaf_cont=0.5)
    assert not patchy.any() and not leaves.any()


def test_a_column_that_rises_a_level_or_two_beside_a_tall_crop_is_no_plant():
    """Plants 1 m tall 0.15 m apart, and in a gap a strong peak whose column holds
    nothing over 3 cm (a leaf's tip on the soil, votes as a hidden stalk's base):
    rejected as short. A plant whose stalk the track lost at 2 cm, with its stalk
    standing in its column beyond the gap, is kept; so is the same short column
    where the votes were read from 0.6 m up (it stands that high at least)."""
    from processing.localization import validate
    from processing.localization.stems import Stem

    def judge(column_top_m: float, height_from_m: float = 0.0):
        st = [Stem(0.15 * i, 0.0, (0.0, 0.0), 1.0, 20, 10, 0.6, 1.0) for i in range(12)]
        st.append(
            Stem(0.15 * 12 + 0.02, 0.0, (0.0, 0.0), 0.02, 20, 10, 1.0, column_top_m)
        )
        votes = np.array([100.0] * 12 + [80.0])
        ok, reasons, _ = validate.validate_stems(
            st, votes, np.array([0.0]), 0.15, 0.05, height_from_m=height_from_m
        )
        return ok, reasons

    ok, reasons = judge(column_top_m=0.03)
    assert ok[:12].all() and not ok[12] and reasons["short"] == 1
    ok, reasons = judge(column_top_m=0.8)
    assert ok.all() and reasons["short"] == 0
    ok, reasons = judge(column_top_m=0.03, height_from_m=0.6)
    assert ok.all()


def test_a_stalk_tracked_short_under_a_leaf_is_weighed_by_the_planters_spacing():
    """Plants 1 m tall 0.15 m apart; a peak whose own stalk, followed up from the
    soil, ends at 2 cm while a leaf arches over its column at 0.8 m. That fails the
    soft "short_top" rule (a stalk the track lost stands in its column too), so the
    row prior decides: in an empty seed slot between plants it is kept, four
    slots past the row's end (a neighbour's leaf draped beyond it) it is dropped."""
    from processing.localization import rowdp, validate
    from processing.localization.stems import Stem

    def keep(x_short: float):
        xs = [0.15 * i for i in range(12) if i != 6]
        st = [Stem(x, 0.0, (0.0, 0.0), 1.0, 20, 10, 0.6, 1.0) for x in xs]
        st.append(Stem(x_short, 0.0, (0.0, 0.0), 0.02, 20, 10, 1.0, 0.8))
        votes = np.array([100.0] * len(xs) + [80.0])
        ok, reasons, failed = validate.validate_stems(
            st, votes, np.array([0.0]), 0.15, 0.05
        )
        assert ok.all() and "short_top" not in reasons and failed[-1] == 1
        assert not failed[:-1].any()
        xy = np.array([[s.x_m, s.y_m] for s in st])
        kept, _ = rowdp.keep_on_rows(
            xy,
            votes,
            ok,
            np.array([0.0]),
            0.15,
            rowdp.RULE_LOG_ODDS * np.minimum(failed, 1.0),
        )
        assert kept[:-1].all()
        return bool(kept[-1])

    assert keep(0.15 * 6)  # in its seed slot
    assert not keep(0.15 * 15)  # past the row's end


def test_leaf_tips_on_the_soil_in_a_tall_crops_gaps_are_no_plants():
    """Development SfM 57: 1.1 m maize in 0.78 m rows, its stalks a tenth of the
    cloud, leaves 0.8 m long whose drooped tips rest on the next row's soil. In its
    gaps those tips make peaks as strong as the hidden stalks' (a column 2-4 cm high
    is full, and low levels weigh most): 11 of 50 plants were such peaks."""
    spec, sc = _family_cloud(57, "sfm", 600_000)
    pm = _locate_with_planter(sc, spec)
    score = _score(pm, sc, spec)
    assert pm.stats["rejected"]["short"] >= 5
    assert score.precision >= 0.92 and score.found >= 0.85
