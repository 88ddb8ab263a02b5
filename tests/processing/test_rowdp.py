"""Plants of a row chosen by dynamic programming with the planter's spacing as a
renewal prior: a leaf's maximum between two plants must not become a plant, a weak
plant where the spacing expects one stays, and a hole in a row splits nothing."""

from __future__ import annotations

import numpy as np

from processing.localization.rowdp import (
    MISS_P,
    PRIOR_SLOTS,
    RowPrior,
    choose_plants,
    choose_row,
    miss_rate,
)


def _row(n=12, s=0.2):
    return np.arange(n) * s


def test_a_leaf_between_two_plants_is_dropped():
    x = _row()
    votes = np.ones(len(x))
    xs = np.r_[x, x[5] + 0.45 * 0.2]  # a leaf maximum, as strong as a plant
    vs = np.r_[votes, 1.0]
    keep = choose_plants(xs, np.zeros(len(xs), int), vs, 0.2)
    assert keep[: len(x)].all() and not keep[-1]


def test_a_weak_plant_on_the_spacing_is_kept():
    x = _row()
    votes = np.ones(len(x))
    votes[6] = 0.3  # a small plant, a third of the others' votes
    keep = choose_plants(x, np.zeros(len(x), int), votes, 0.2)
    assert keep.all()


def test_a_hole_in_the_row_keeps_both_sides():
    x = np.r_[_row(6), 3.0 + _row(6)]  # 1.8 m without a plant (a wet spot)
    keep = choose_plants(x, np.zeros(len(x), int), np.ones(len(x)), 0.2)
    assert keep.all()


def test_close_pairs_need_overwhelming_evidence():
    """A double 0.2 of the spacing apart is reported once unless the second plant's
    own evidence outweighs the rarity of doubles."""
    x = np.r_[_row(), 0.04 + 0.2 * 4]
    prior = RowPrior(0.2)
    ev = np.full(len(x), 2.0)
    assert len(choose_row(x, ev, prior)) == len(x) - 1
    ev[-1] = 12.0  # a stalk rising from the soil, beyond doubt
    assert len(choose_row(x, ev, prior)) >= len(x) - 1
    assert np.isin(len(x) - 1, choose_row(x, ev, prior))


def test_gap_prior_prefers_the_planted_spacing():
    p = RowPrior(0.2)
    g = p.gap_log_prior(np.array([0.2, 0.4, 0.6, 0.3, 0.05]))
    assert g[0] == 0.0 and g[0] > g[3] and g[1] > g[2] and g[4] == np.log(p.double_p)


def test_a_rule_failed_weighs_against_a_candidate():
    """A rule's verdict is evidence, not a veto: a candidate at the spacing that
    fails two rules (a leaf beside a stronger plant, no stem at the soil) and
    brings only a typical plant's votes is dropped; without them it stays."""
    x = _row()
    votes = np.ones(len(x))
    rows = np.zeros(len(x), int)
    pen = np.zeros(len(x))
    pen[6] = 2 * np.log(19.0)
    assert choose_plants(x, rows, votes, 0.2).all()
    keep = choose_plants(x, rows, votes, 0.2, penalty=pen)
    assert not keep[6] and keep[np.arange(len(x)) != 6].all()


def test_the_miss_rate_is_read_from_the_slots_whose_state_is_known():
    """Twelve slots a row: ten sure plants, one slot empty, one holding only a
    weak candidate. The weak one is what the prior judges, so it counts neither
    as a plant nor as a miss: 1 missed of 11 known slots, not 2 of 12 (each read
    against the agronomic prior, worth PRIOR_SLOTS slots). A weak leaf peak
    midway between two sure plants leaves no slot open."""
    x = _row()
    sure = np.ones(len(x), bool)
    sure[[3, 8]] = False
    x_c, ev = x[sure], np.ones(sure.sum())
    doubt = np.r_[x[3], x[5] + 0.1]  # in the empty slot 3; midway 5-6 (a leaf)
    xs, evs = np.r_[x_c, doubt], np.r_[ev, -1.0, -1.0]
    rows = np.zeros(len(xs), int)
    extent = (0.0, x[-1])
    prior = MISS_P * PRIOR_SLOTS
    read = miss_rate(xs, rows, evs, 0.2, extent)
    assert np.isclose(read, (1 + prior) / (11 + PRIOR_SLOTS))
    # read from the sure plants alone, both slots would count as misses
    alone = miss_rate(x_c, rows[: len(x_c)], ev, 0.2, extent)
    assert np.isclose(alone, (2 + prior) / (12 + PRIOR_SLOTS)) and alone > read


def test_weak_plants_in_a_gappy_stand_are_kept():
    """A row where a third of the plants give a third of the votes and fail a
    stalk rule (an SfM cloud that lost their stalks): read from the sure plants
    alone the field would seem to miss a third of its seeds, and misses would be
    cheap enough to drop them; read from the known slots they stay."""
    x = _row(18)
    votes = np.ones(len(x))
    weak = np.arange(len(x)) % 3 == 1
    votes[weak] = 0.4
    pen = np.where(weak, np.log(19.0), 0.0)
    keep = choose_plants(x, np.zeros(len(x), int), votes, 0.2, penalty=pen)
    assert keep.all()
