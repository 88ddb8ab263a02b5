"""Plants of a row chosen by dynamic programming with the planter's spacing as a
renewal prior: a leaf's maximum between two plants must not become a plant, a weak
plant where the spacing expects one stays, and a hole in a row splits nothing."""

from __future__ import annotations

import numpy as np

from processing.localization.rowdp import RowPrior, choose_plants, choose_row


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
