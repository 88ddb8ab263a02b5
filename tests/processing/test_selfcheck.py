"""The map's self-check against the planter: quiet on a good map, a warning in
plain words on a doubled or an off-row one; it never edits the map."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from processing.cloud import PointCloud
from processing.localization.config import PRESETS
from processing.localization.voting_method import locate
from processing.selfcheck import check


@pytest.fixture(scope="module")
def good_map(cloud1_small):
    fld, sc = cloud1_small
    s = fld.spec
    cfg = PRESETS["maize"].with_(
        row_spacing_m=s.row_spacing_m,
        seed_spacing_m=s.seed_spacing_m,
        stalk_diameter_m=s.stalk_diameter_m[1] * 1.3,
    )
    return locate(PointCloud(sc.xyz, sc.rgb), cfg), s


def _moved(pm, plants_aligned):
    """Plants at new aligned positions (x along the row, y across), in the map's
    input frame."""
    xyz = pm.frame.to_input(np.asarray(plants_aligned))
    return [
        replace(p, plant_id=k, x=float(a), y=float(b), z=float(c))
        for k, (p, (a, b, c)) in enumerate(zip(list(pm.plants) * 2, xyz))
    ]


def test_quiet_on_a_good_map(good_map):
    pm, s = good_map
    c = check(pm, s.seed_spacing_m, s.row_spacing_m)
    assert c["warnings"] == [], c
    assert c["close_neighbour_share"] < 0.15 and 0.5 < c["stand_per_seed"] < 1.2


def test_warns_on_a_doubled_map(good_map):
    """Every plant found twice, 0.3 of the seed spacing apart along its row."""
    pm, s = good_map
    al = pm.frame.to_aligned(np.array([[p.x, p.y, p.z] for p in pm.plants]))
    twin = al + [0.3 * s.seed_spacing_m, 0.0, 0.0]
    doubled = replace(pm, plants=tuple(_moved(pm, np.vstack([al, twin]))))
    before = [(p.x, p.y) for p in doubled.plants]
    c = check(doubled, s.seed_spacing_m, s.row_spacing_m)
    assert any("counted twice" in w for w in c["warnings"]), c
    assert any("neighbours stand closer than 0.4" in w for w in c["warnings"])
    assert [(p.x, p.y) for p in doubled.plants] == before  # warns, never edits


def test_warns_on_an_off_row_map(good_map):
    """A third of the plants moved 0.35 row spacings into the inter-row."""
    pm, s = good_map
    al = pm.frame.to_aligned(np.array([[p.x, p.y, p.z] for p in pm.plants]))
    al[::3, 1] += 0.35 * s.row_spacing_m
    off = replace(pm, plants=tuple(_moved(pm, al)[: len(al)]))
    c = check(off, s.seed_spacing_m, s.row_spacing_m)
    assert any("from their row line" in w for w in c["warnings"]), c
    assert c["off_row_share"] > 0.3
