"""The stems' places across their rows (processing/localization/lateral.py)."""

import numpy as np
import pytest

from processing.localization import lateral

ROW_Y = np.arange(4) * 0.76


def _rows(rng, n_per_row=30, planter_sd_m=0.012, slope=0.0):
    rows = np.repeat(np.arange(4), n_per_row)
    x = np.tile(np.arange(n_per_row) * 0.15, 4)
    true_y = ROW_Y[rows] + slope * x + rng.normal(0, planter_sd_m, len(x))
    return rows, x, true_y


@pytest.mark.parametrize("seed", range(6))
def test_misplaced_stems_come_back_toward_their_row_line(seed):
    """40 % of the stems measured 5 cm off at random (their stalks unseen): the
    stems end closer to the truth than measured, by over half on average, and the
    ones whose stalk column was seen whole stay where they were measured."""
    rng = np.random.default_rng(seed)
    rows, x, true_y = _rows(rng, slope=0.02)  # rows a little off the comb's angle
    bad = rng.random(len(x)) < 0.4
    measured = true_y + np.where(bad, rng.normal(0, 0.05, len(x)), 0.0)
    whole = ~bad & (rng.random(len(x)) < 0.5)
    cont = np.where(whole, 1.0, np.where(bad, 0.5, 0.7))
    new, info = lateral.onto_rows(np.column_stack([x, measured]), rows, ROW_Y, cont)
    before = np.abs(measured - true_y).mean()
    after = np.abs(new[:, 1] - true_y).mean()
    assert after < 0.5 * before, (before, after, info)
    assert np.array_equal(new[whole, 1], measured[whole])
    assert np.array_equal(new[:, 0], x)  # along the rows nothing moves
    assert info["wide_sd_cm"] > 3 * info["core_sd_cm"]


@pytest.mark.parametrize("seed", range(6))
def test_a_field_of_one_width_is_left_alone(seed):
    """Stems measured where they stand, scattered only by the planter (2 cm): one
    width explains them, and no stem moves."""
    rng = np.random.default_rng(100 + seed)
    rows, x, true_y = _rows(rng, planter_sd_m=0.02)
    xy = np.column_stack([x, true_y])
    new, info = lateral.onto_rows(xy, rows, ROW_Y, np.full(len(x), 0.5))
    assert info["moved"] == 0
    assert np.array_equal(new, xy)


@pytest.mark.parametrize("seed", range(4))
def test_stems_thrown_wide_by_the_planter_stay_where_measured(seed):
    """A third of the seeds fell 4 cm about the line (a sloppy planter), their
    stalks seen as well as the others': two widths, but the wide stems are no
    worse measured, so none moves."""
    rng = np.random.default_rng(200 + seed)
    rows, x, true_y = _rows(rng, planter_sd_m=0.008)
    thrown = rng.random(len(x)) < 0.33
    true_y = true_y + np.where(thrown, rng.normal(0, 0.04, len(x)), 0.0)
    cont = rng.choice([0.6, 0.7, 0.8, 0.9], len(x))
    xy = np.column_stack([x, true_y])
    new, info = lateral.onto_rows(xy, rows, ROW_Y, cont)
    assert info["moved"] == 0, info
    assert np.array_equal(new, xy)


def test_too_few_stems_fix_no_widths():
    rng = np.random.default_rng(7)
    rows, x, true_y = _rows(rng, n_per_row=5)
    measured = true_y + rng.normal(0, 0.05, len(x)) * (rng.random(len(x)) < 0.5)
    xy = np.column_stack([x, measured])
    new, info = lateral.onto_rows(xy, rows, ROW_Y, np.zeros(len(x)))
    assert len(x) < lateral.MIN_STEMS and info["moved"] == 0
    assert np.array_equal(new, xy)


def test_the_planters_scatter_is_read_under_the_leaves_among_the_sure_plants():
    """Close seeds: 40 % of the sure peaks are leaves a few centimetres off the
    line (development SfM 135 and 118 read 3-4 cm for a planter's 0.7-1.4 cm).
    The narrow width is the planter's; the half-normal-and-uniform read is wider."""
    from processing.localization import validate

    rng = np.random.default_rng(3)
    own = np.abs(np.concatenate([rng.normal(0, 0.01, 120), rng.normal(0, 0.05, 80)]))
    assert validate.lateral_sigma(own, float(own.max())) > 0.015
    assert abs(validate._planters_scatter(own) - 0.01) < 0.003
    # too few to fix two widths: the half-normal read stands
    few = own[::10]
    assert validate._planters_scatter(few) == validate.lateral_sigma(few, few.max())


def _plants_and_leaves(rng, leaf_share=0.15, s=0.15):
    """Four rows of plants on their planter's line (1 cm scatter) and, in a share
    of its slots, a leaf's peak a quarter of a spacing on, 4-8 cm off the line."""
    rows, x, y = _rows(rng, planter_sd_m=0.01)
    gap = rng.random(len(x)) < leaf_share
    off = rng.choice([-1, 1], gap.sum()) * rng.uniform(0.04, 0.08, gap.sum())
    xy = np.r_[np.c_[x, y], np.c_[x[gap] + 0.25 * s, ROW_Y[rows[gap]] + off]]
    leaf = np.r_[np.zeros(len(x), bool), np.ones(gap.sum(), bool)]
    plant_votes = rng.uniform(0.5, 2.5, len(x))
    return xy, leaf, np.r_[plant_votes, 1.6 * plant_votes[gap]]


@pytest.mark.parametrize("seed", range(4))
def test_a_leaf_off_the_line_loses_its_slot_to_the_plant_on_it(seed):
    """Peaks on the planter's line gain, peaks as far off as leaves reach lose,
    each by the two widths' likelihood ratio within a rule's odds; so where a leaf
    gathers 1.6 times the votes of the plant in its slot, the row prior keeps the
    plant and drops the leaf, which it kept on votes alone."""
    from processing.localization import rowdp, validate

    rng = np.random.default_rng(seed)
    xy, leaf, votes = _plants_and_leaves(rng)
    ok = np.ones(len(leaf), bool)
    ev = validate.lateral_evidence(xy, votes, ok, ROW_Y, 0.005)
    assert np.median(ev[~leaf]) > 0 and (ev[leaf] <= -2.0).mean() > 0.9
    plain, _ = rowdp.keep_on_rows(xy, votes, ok, ROW_Y, 0.15)
    kept, _ = rowdp.keep_on_rows(xy, votes, ok, ROW_Y, 0.15, -ev)
    assert plain[leaf].mean() > 0.5
    assert kept[leaf].mean() < 0.1 and kept[~leaf].mean() > 0.95


def test_peaks_of_one_width_read_no_lateral_evidence():
    """Plants alone (their own scatter, no leaves): no two widths, no evidence; nor
    where a floor wider than the scatter (the stalk's width) takes the narrow one."""
    from processing.localization import validate

    rng = np.random.default_rng(0)
    xy, _, votes = _plants_and_leaves(rng, leaf_share=0.0)
    ok = np.ones(len(xy), bool)
    assert not validate.lateral_evidence(xy, votes, ok, ROW_Y, 0.005).any()
    xy, _, votes = _plants_and_leaves(rng)
    ok = np.ones(len(xy), bool)
    assert validate.lateral_evidence(xy, votes, ok, ROW_Y, 0.005).any()
    assert not validate.lateral_evidence(xy, votes, ok, ROW_Y, 0.05).any()
