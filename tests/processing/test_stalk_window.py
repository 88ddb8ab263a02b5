"""The votes are cast where the field's stalks show: at the soil for most clouds,
higher up where an SfM cloud of tall maize lost its stalks under the canopy."""

from __future__ import annotations

import numpy as np

from processing.localization.voting import stalk_window
from tests.processing.test_localization_stages import (
    _family_cloud,
    _locate_with_planter,
    _score,
)

ROWS = np.array([0.0, 0.75, 1.5])


def _plants(hidden_below_m: float, seed: int = 3) -> np.ndarray:
    """Maize 1.6 m tall every 0.2 m on three rows: a 2 cm stalk and leaves
    reaching 0.4 m out, both seen from ``hidden_below_m`` up (leaves from 0.3 m at
    the lowest), and low clutter (lower leaves, weeds) strewn over the rows' strip
    below 0.5 m."""
    rng = np.random.default_rng(seed)
    parts = []
    for y in ROWS:
        for x in np.arange(0.1, 4.0, 0.2):
            z = rng.uniform(hidden_below_m, 1.6, int(400 * (1.6 - hidden_below_m)))
            a = rng.uniform(0, 2 * np.pi, len(z))
            parts.append(np.c_[x + 0.01 * np.cos(a), y + 0.01 * np.sin(a), z])
            r, a = rng.uniform(0.02, 0.4, 600), rng.uniform(0, 2 * np.pi, 600)
            z = rng.uniform(max(0.3, hidden_below_m), 1.6, 600)
            parts.append(np.c_[x + r * np.cos(a), y + r * np.sin(a), z])
    n = 60_000
    parts.append(
        np.c_[rng.uniform(0, 4, n), rng.uniform(-0.3, 1.8, n), rng.uniform(0, 0.5, n)]
    )
    return np.vstack(parts)


def _window(xyz: np.ndarray) -> float:
    return stalk_window(xyz, ROWS, 0.005, 0.026, 0.45, 0.2, 1.5)


def test_stalks_seen_at_the_soil_are_voted_there():
    assert _window(_plants(0.0)) == 0.0


def test_stalks_lost_low_down_are_voted_where_they_show():
    z0 = _window(_plants(0.5))
    assert 0.3 <= z0 <= 0.6, z0


def test_a_tall_sfm_field_with_its_stalks_lost_low_down_is_mapped():
    """Development SfM field 23 of the family: maize 1.3-1.8 m, 3 rows 1.28 m
    apart, a 129 k-point cloud whose stalks are lost below 45 cm. Voted at the
    soil, the map found 75 % at 77 % precision with a 29 cm height MAE (its votes
    were leaves'); voted from where the stalks show, 87.5 % at 93 %, 7.7 cm."""
    spec, sc = _family_cloud(23, "sfm", 2_000_000)
    assert spec.stalk_hidden_below_m > 0.4
    pm = _locate_with_planter(sc, spec)
    assert pm.stats["votes_from_m"] > 0.2
    s = _score(pm, sc, spec)
    assert s.found >= 0.85 and s.precision >= 0.9, s
    assert s.height_mae_cm < 12.0, s
